"""Obstacles: level-set values at known points (the paper's scripts' convention
sum(((x - x0)/r)^n) - 1 >= 0 outside; n.x - offset >= 0 on the positive side of a wall),
exact derivatives, and the KD-tree union of beads."""

import numpy as np
import pytest
from conftest import cube_mesh, square_mesh

import shapeopt as so
from shapeopt.testing import random_perturbation
from shapeopt_hydrogel import Beads, Ellipsoid, Plane, ScalarPotential, Sphere, Superellipsoid


@pytest.fixture(params=[2, 3], ids=["2D", "3D"])
def mesh(request):
    make = {2: lambda: square_mesh(3), 3: lambda: cube_mesh(2)}[request.param]
    return random_perturbation(make(), scale=0.2, seed=request.param)


def obstacles(dim):
    c = np.array([0.3, -0.2, 0.1])[:dim]
    return [
        Sphere(c, 0.7),
        Ellipsoid(c, np.array([0.5, 0.8, 1.1])[:dim]),
        Superellipsoid(c, np.array([0.5, 0.8, 1.1])[:dim], n=4),
        Superellipsoid(c, 0.6, n=3.5),
        Plane(np.array([0.2, -1.0, 0.5])[:dim], offset=-0.3),
        Beads(np.array([[0.0, 0, 0], [1.0, 0.2, 0.1], [0.4, 1.1, 0.9], [0.9, 0.9, 0.0]])[:, :dim], 0.35),
    ]


def test_level_set_values_by_hand():
    s = Sphere((0, 0, 1.5), 0.5)
    # on the surface, at the centre, and 2 radii away
    np.testing.assert_allclose(s.values_at([[0, 0, 1.0], [0, 0, 1.5], [0, 1.0, 1.5]]), [0.0, -1.0, 3.0])
    e = Ellipsoid((0, 0, 0), (1, 2, 4))
    np.testing.assert_allclose(e.values_at([[1, 0, 0], [0, 2, 0], [0, 0, 4], [1, 2, 4]]), [0, 0, 0, 2])
    q = Superellipsoid((0, 0, 0), (0.5, 0.5, 0.5), n=4)
    # (0.5, 0.5, 0)/0.5 = (1, 1, 0): 1 + 1 - 1 = 1; a corner of the n=4 "rounded cube" is outside
    np.testing.assert_allclose(q.values_at([[0.5, 0.5, 0.0], [0.0, 0.0, 0.5], [-0.25, 0, 0]]), [1.0, 0.0, 0.0625 - 1])
    # the paper's wall z + 1 >= 0
    w = Plane((0, 0, 1), -1.0)
    np.testing.assert_allclose(w.values_at([[3, 4, -1.0], [0, 0, 0], [0, 0, -2]]), [0.0, 1.0, -1.0])
    assert list(w.contains([[0, 0, -2], [0, 0, 5]])) == [True, False]


@pytest.mark.parametrize("index", range(6), ids=["sphere", "ellipsoid", "super4", "super3.5", "plane", "beads"])
def test_obstacle_derivatives_are_exact(mesh, index):
    obstacle = obstacles(mesh.dim)[index]
    assert isinstance(obstacle, ScalarPotential)
    assert so.check_gradient(obstacle, mesh) < 1e-8
    assert so.check_hessian(obstacle, mesh) < 1e-6
    # the same numbers as a ScalarPotential built from the formula through sympy
    np.testing.assert_allclose(obstacle.integrand(mesh), obstacle.values_at(mesh.vertices))


def test_analytic_obstacles_agree_with_traced_potentials():
    P = np.random.default_rng(0).uniform(-1, 1, (50, 3))
    pairs = [
        (Sphere((0.1, 0.2, 0.3), 0.4), lambda x, y, z: ((x - 0.1) ** 2 + (y - 0.2) ** 2 + (z - 0.3) ** 2) / 0.16 - 1),
        (Superellipsoid((0, 0, 0), (0.5, 0.6, 0.7), 4), lambda x, y, z: (x / 0.5) ** 4 + (y / 0.6) ** 4 + (z / 0.7) ** 4 - 1),
        (Plane((1, 2, 3), 0.5), lambda x, y, z: x + 2 * y + 3 * z - 0.5),
    ]
    for obstacle, formula in pairs:
        traced = ScalarPotential(formula)
        np.testing.assert_allclose(obstacle.values_at(P), traced.values_at(P), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(obstacle.gradient_at(P), traced.gradient_at(P), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(obstacle.hessian_at(P), traced.hessian_at(P), rtol=1e-12, atol=1e-12)


def test_beads_are_the_union_of_spheres():
    rng = np.random.default_rng(1)
    centers = rng.normal(size=(30, 3))
    centers = 1.6 * centers / np.linalg.norm(centers, axis=1)[:, None]
    beads = Beads(centers, 0.5)
    P = rng.uniform(-2, 2, (2000, 3))
    each = np.stack([s.values_at(P) for s in beads.spheres()])
    np.testing.assert_allclose(beads.values_at(P), each.min(axis=0), rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(beads.contains(P), (each < 0).any(axis=0))


def test_obstacle_errors():
    with pytest.raises(so.ParameterError, match="radius"):
        Sphere((0, 0, 0), -1)
    with pytest.raises(so.ParameterError, match="radius"):
        Sphere((0, 0, 0), float("nan"))
    with pytest.raises(so.ParameterError, match="n must be"):
        Superellipsoid((0, 0, 0), 1, n=1)
    with pytest.raises(so.ParameterError, match="zero vector"):
        Plane((0, 0, 0), 1)
    with pytest.raises(so.ParameterError, match="one per coordinate"):
        Ellipsoid((0, 0, 0), (1, 2))
    with pytest.raises(so.ParameterError, match="one common radius"):
        Beads([[0, 0, 0], [1, 1, 1]], [0.1, 0.2])
    with pytest.raises(so.FunctionalError, match="3-dimensional"):
        Sphere((0, 0, 0), 1).total(square_mesh(2))


@pytest.mark.parametrize("index", range(6), ids=["sphere", "ellipsoid", "super4", "super3.5", "plane", "beads"])
def test_obstacles_are_scalar_potentials_of_their_analytic_functions(monkeypatch, index):
    # nothing is traced: the point functions are the obstacle's own, evaluated by the
    # ScalarPotential machinery it inherits (no public method is overridden)
    monkeypatch.setattr("shapeopt.symbolic.trace", lambda *a, **k: pytest.fail("an obstacle was traced"))
    obstacle = obstacles(3)[index]
    for name in ("values_at", "gradient_at", "hessian_at", "element_values", "element_gradients"):
        assert getattr(type(obstacle), name) is getattr(ScalarPotential, name)
    P = np.random.default_rng(index).uniform(-1, 1, (40, 3))
    assert np.array_equal(obstacle.values_at(P), obstacle._level(P))
    assert np.array_equal(obstacle.gradient_at(P), obstacle._level_gradient(P))
    assert np.array_equal(obstacle.hessian_at(P), obstacle._level_hessian(P))
    assert obstacle._functions(3)["kind"] == "given"


def test_obstacles_survive_pickling_after_use(mesh):
    import pickle

    for obstacle in obstacles(mesh.dim):
        before = obstacle.gradient(mesh)
        clone = pickle.loads(pickle.dumps(obstacle))
        assert np.array_equal(clone.gradient(mesh), before)
        assert repr(clone) == repr(obstacle)
