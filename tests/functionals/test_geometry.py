"""Geometric functionals: values against analytic results, derivatives against differences."""

import numpy as np
import pytest

import shapeopt as so
from shapeopt.testing import random_perturbation


def cube_tets():
    """The unit cube split into 6 tetrahedra around the main diagonal."""
    V = np.array([[x, y, z] for z in (0, 1) for y in (0, 1) for x in (0, 1)], float)
    T = [[0, 1, 3, 7], [0, 1, 5, 7], [0, 2, 3, 7], [0, 2, 6, 7], [0, 4, 5, 7], [0, 4, 6, 7]]
    return so.Mesh(V, T)


def polygon(n, r=1.0):
    t = 2 * np.pi * np.arange(n) / n
    V = np.c_[r * np.cos(t), r * np.sin(t)]
    E = np.c_[np.arange(n), (np.arange(n) + 1) % n]
    return so.Mesh(V, E)


def octahedron():
    V = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)
    F = [[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]]
    return so.Mesh(V, F)


def test_cube_volume_area_length():
    m = cube_tets()
    assert so.Volume().total(m) == pytest.approx(1.0)
    assert so.SurfaceTension(1.0).total(m) == pytest.approx(6.0)
    # boundary edges: 12 cube edges + 6 face diagonals; all edges: + 1 body diagonal
    b = so.Selection(m, boundary=True)
    assert so.Length().total(m, b) == pytest.approx(12 + 6 * np.sqrt(2))
    assert so.Length().total(m) == pytest.approx(12 + 6 * np.sqrt(2) + np.sqrt(3))


def test_polygon_perimeter_and_enclosed_area():
    n = 64
    m = polygon(n)
    assert so.Length().total(m) == pytest.approx(2 * n * np.sin(np.pi / n))
    assert so.AreaEnclosed().total(m) == pytest.approx(0.5 * n * np.sin(2 * np.pi / n))
    # in 3D too (a loop in the plane z = 0)
    m3 = so.Mesh(np.c_[m.vertices, np.zeros(n)], m.cells(1))
    assert so.AreaEnclosed().total(m3) == pytest.approx(0.5 * n * np.sin(2 * np.pi / n))


def test_octahedron_enclosed_volume_and_area():
    m = octahedron()
    assert so.VolumeEnclosed().total(m) == pytest.approx(4 / 3)
    assert so.Area().total(m) == pytest.approx(8 * np.sqrt(3) / 2)


def test_disk_area_converges_to_pi():
    from scipy.spatial import Delaunay

    errors = []
    for n in (16, 64):
        t = 2 * np.pi * np.arange(n) / n
        rings = [np.c_[np.cos(t), np.sin(t)] * r for r in np.linspace(1, 0, n // 4, endpoint=False)]
        P = np.vstack(rings + [[[0.0, 0.0]]])
        m = so.Mesh(P, Delaunay(P).simplices)
        errors.append(abs(so.Area().total(m) - np.pi))
    assert errors[1] < errors[0] / 10


GEOMETRIC = [so.Length, so.Area, so.Volume, so.VolumeEnclosed]


@pytest.mark.parametrize("functional", GEOMETRIC, ids=lambda f: f.__name__)
def test_derivatives_on_random_mesh(functional):
    m = random_perturbation(cube_tets(), scale=0.2, seed=4)
    f = functional()
    if isinstance(f, so.VolumeEnclosed):
        m = random_perturbation(octahedron(), 0.2, seed=2)
    assert so.check_gradient(f, m) < 1e-7
    assert so.check_hessian(f, m) < 1e-6


@pytest.mark.parametrize("dim", [2, 3])
def test_area_enclosed_derivatives(dim):
    m = polygon(9)
    if dim == 3:
        m = so.Mesh(np.c_[m.vertices, 0.1 * np.arange(9)], m.cells(1))
    m = random_perturbation(m, 0.2, seed=dim)
    f = so.AreaEnclosed()
    assert so.check_gradient(f, m) < 1e-7
    assert so.check_hessian(f, m) < 1e-6


def test_2d_area_gradient_is_correct():
    """Morpho bug #227: its 2D AreaEnclosed gradient is wrong; ours is checked here."""
    m = random_perturbation(polygon(7), 0.3, seed=9)
    value, grad = so.AreaEnclosed().value_and_gradient(m)
    assert value > 0
    assert so.check_gradient(so.AreaEnclosed(), m) < 1e-7


def test_integrand_sums_to_total_and_mesh_untouched():
    m = random_perturbation(cube_tets(), 0.1)
    before = m.vertices.copy()
    for f in (so.Volume(), so.Area(), so.Length()):
        assert f.integrand(m).sum() == pytest.approx(f.total(m))
    assert np.array_equal(before, m.vertices)


def test_translation_and_rotation_invariance():
    m = random_perturbation(cube_tets(), 0.1)
    q, _ = np.linalg.qr(np.random.default_rng(0).normal(size=(3, 3)))
    moved = m.with_vertices(m.vertices @ q.T + [1.0, -2.0, 0.5])
    for f in (so.Volume(), so.Area(), so.Length()):
        assert f.total(moved) == pytest.approx(f.total(m))
