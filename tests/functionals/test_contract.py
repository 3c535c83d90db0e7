"""The contract every registered functional keeps (built-ins and the hydrogel plugin).

For each name in ``so.functionals.available()`` a factory builds an instance on a small
random, non-symmetric mesh; every functional must then have an integrand that sums to its
total, a gradient that matches central differences, an exact Hessian where it claims one,
values invariant under rigid motions (all of these are), a selection that restricts it, and
leave its input mesh untouched.  A newly registered functional without a factory fails
``test_every_registered_functional_has_a_contract_case``.
"""

import numpy as np
import pytest

import shapeopt as so
from shapeopt.testing import random_perturbation

_CUBE_TETS = np.array([[0, 1, 3, 7], [0, 1, 5, 7], [0, 2, 3, 7], [0, 2, 6, 7], [0, 4, 5, 7], [0, 4, 6, 7]])


def cube_mesh(n=2, seed=0):
    g = np.arange(n + 1)
    X, Y, Z = np.meshgrid(g, g, g, indexing="ij")
    V = np.c_[X.ravel(), Y.ravel(), Z.ravel()].astype(float) / n - 0.5
    vid = lambda i, j, k: (i * (n + 1) + j) * (n + 1) + k  # noqa: E731
    i, j, k = (a.ravel() for a in np.meshgrid(np.arange(n), np.arange(n), np.arange(n), indexing="ij"))
    corners = np.stack([vid(i + (c & 1), j + ((c >> 1) & 1), k + ((c >> 2) & 1)) for c in range(8)], axis=1)
    return random_perturbation(so.Mesh(V, corners[:, _CUBE_TETS].reshape(-1, 4)), 0.15, seed)


def surface_mesh(seed=1):
    m = cube_mesh(2, seed)
    return so.Mesh(m.vertices, m.cells(2)[m.boundary(2)])


def loop_mesh(n=11, seed=2):
    t = 2 * np.pi * np.arange(n) / n
    m = so.Mesh(np.c_[np.cos(t), 0.7 * np.sin(t), 0.2 * np.sin(2 * t)], np.c_[np.arange(n), (np.arange(n) + 1) % n])
    return random_perturbation(m, 0.1, seed)


def _hydrogel(m):
    from shapeopt_hydrogel import Hydrogel

    return Hydrogel(m.copy(), a=0.0, b=1.0, c=0.499, d=-1.0, phiref=0.0359465, phi0=0.3)


def _deformed(m, seed=7):
    return random_perturbation(m, 0.05, seed)


def _field(m, seed=3):
    rng = np.random.default_rng(seed)
    return so.Field(m, rng.normal(size=m.nv))


def _cases():
    """name -> (factory(mesh) -> functional, mesh builder, translation/rotation invariant)"""
    from shapeopt_hydrogel import PairwisePotential, ScalarPotential

    def integral(cls):
        import sympy

        x, y, z = sympy.symbols("x y z")
        return lambda m: cls(x * y + z**2 + 1)

    return {
        "Length": (lambda m: so.Length(), loop_mesh, True),
        "Area": (lambda m: so.Area(), surface_mesh, True),
        "Volume": (lambda m: so.Volume(), cube_mesh, True),
        "AreaEnclosed": (lambda m: so.AreaEnclosed(), loop_mesh, False),
        "VolumeEnclosed": (lambda m: so.VolumeEnclosed(), surface_mesh, False),
        "SurfaceTension": (lambda m: so.SurfaceTension(0.3), cube_mesh, True),
        "Gravity": (lambda m: so.Gravity(2.0, 9.81), cube_mesh, False),
        "LineIntegral": (integral(so.LineIntegral), loop_mesh, False),
        "AreaIntegral": (integral(so.AreaIntegral), surface_mesh, False),
        "VolumeIntegral": (integral(so.VolumeIntegral), cube_mesh, False),
        "EquiElement": (lambda m: so.EquiElement(), surface_mesh, True),
        "LinearElasticity": (lambda m: so.LinearElasticity(_deformed(m)), cube_mesh, True),
        "GradSq": (lambda m: so.GradSq(_field(m)), cube_mesh, True),
        "NormSq": (lambda m: so.NormSq(_field(m)), cube_mesh, True),
        "LineCurvatureSq": (lambda m: so.LineCurvatureSq(), loop_mesh, True),
        "MeanCurvatureSq": (lambda m: so.MeanCurvatureSq(), surface_mesh, True),
        "Hydrogel": (_hydrogel, cube_mesh, True),
        "ScalarPotential": (lambda m: ScalarPotential(lambda x, y, z: x * x + y * z), cube_mesh, False),
        "PairwisePotential": (lambda m: PairwisePotential(lambda r: 1.0 / r), cube_mesh, True),
        "NetworkShear": (lambda m: __import__("shapeopt_hydrogel").NetworkShear(_deformed(m), 1.3), cube_mesh, True),
    }


CASES = _cases()


def test_every_registered_functional_has_a_contract_case():
    missing = sorted(set(so.functionals.available()) - set(CASES))
    assert not missing, f"add contract cases for {missing}"


@pytest.fixture(params=sorted(CASES))
def case(request):
    name = request.param
    factory, mesh_builder, invariant = CASES[name]
    mesh = mesh_builder()
    assert so.functionals.get(name) is type(factory(mesh)) or isinstance(factory(mesh), so.functionals.get(name))
    return name, factory(mesh), mesh, invariant


def test_integrand_sums_to_total(case):
    _, f, m, _ = case
    assert np.sum(f.integrand(m)) == pytest.approx(f.total(m), rel=1e-12, abs=1e-14)


def test_gradient_matches_central_differences(case):
    _, f, m, _ = case
    assert so.check_gradient(f, m, n_coords=40) < 1e-6


def test_hessian_where_claimed(case):
    name, f, m, _ = case
    if not f.has_hessian:
        assert name in {"EquiElement", "LineCurvatureSq", "MeanCurvatureSq"}
        return
    assert so.check_hessian(f, m, n_coords=12) < 1e-5


def test_rigid_motion_invariance(case):
    _, f, m, invariant = case
    q, _ = np.linalg.qr(np.random.default_rng(5).normal(size=(3, 3)))
    moved = m.with_vertices(m.vertices @ q.T + [0.3, -0.2, 0.1])
    if invariant:
        assert f.total(moved) == pytest.approx(f.total(m), rel=1e-10, abs=1e-12)
    else:  # depends on position by design (potentials, gravity, enclosed measures from the origin)
        assert np.isfinite(f.total(moved))


def test_selection_restricts_and_input_is_untouched(case):
    _, f, m, _ = case
    before = m.vertices.copy()
    sel = so.Selection(m, lambda x: x[:, 0] < 0.1)
    g_all = f.gradient(m)
    g_sel = f.gradient(m, sel)
    assert np.all(np.isfinite(g_sel))
    # a selection never adds anything outside it: vertices far from it feel nothing
    outside = m.vertices[:, 0] > 0.6
    far = outside & ~np.isin(np.arange(m.nv), m.cells(m.max_grade)[
        np.any(sel.mask(0)[m.cells(m.max_grade)], axis=1)].ravel())
    if far.any():
        assert np.allclose(g_sel[far], 0.0)
    assert g_all.shape == m.vertices.shape
    assert np.array_equal(before, m.vertices)


def test_convex_model_is_positive_semidefinite(case):
    """``hessian(psd=True)`` is what Newton falls back on where the exact one is indefinite."""
    _, f, m, _ = case
    if not f.has_hessian:
        return
    H = f.hessian(m, psd=True).toarray()
    assert np.allclose(H, H.T, atol=1e-10 * max(1.0, np.abs(H).max()))
    w = np.linalg.eigvalsh(0.5 * (H + H.T))
    assert w.min() >= -1e-9 * max(1.0, np.abs(w).max())


def test_convex_model_of_convex_blocks_is_exact():
    """Blocks that are already positive semidefinite pass through the projection unchanged."""
    from shapeopt.functionals.base import psd_blocks

    rng = np.random.default_rng(0)
    A = rng.normal(size=(5, 12, 12))
    spd = (A @ A.transpose(0, 2, 1)).reshape(5, 4, 3, 4, 3)
    assert np.allclose(psd_blocks(spd), spd)
    indefinite = (A + A.transpose(0, 2, 1)).reshape(5, 4, 3, 4, 3)
    w = np.linalg.eigvalsh(psd_blocks(indefinite).reshape(5, 12, 12))
    assert w.min() > -1e-12
