"""EquiElement: Morpho's per-vertex variance of the sizes of the surrounding elements.

Expected values: Morpho's own tests (test/functionals/equielement/equielement.morpho and
weight_values.morpho: a 3-vertex line mesh 0, 0.3, 1 gives 0.32, weighted [1, 3] gives 1.70),
by hand from the definition sum_i (1 - s_i/m)^2, and zero on meshes whose elements are all equal.
"""

from itertools import permutations

import numpy as np
import pytest
from scipy.spatial import Delaunay

import shapeopt as so
from shapeopt.functionals.regularization import EquiElement
from shapeopt.testing import random_perturbation


def line_mesh(x):
    x = np.asarray(x, dtype=float)
    V = np.column_stack([x, np.zeros_like(x), np.zeros_like(x)])
    return so.Mesh(V, np.column_stack([np.arange(len(x) - 1), np.arange(1, len(x))]))


def polygon(n, radius=1.0):
    t = 2 * np.pi * np.arange(n) / n
    V = radius * np.column_stack([np.cos(t), np.sin(t)])
    return so.Mesh(V, np.column_stack([np.arange(n), (np.arange(n) + 1) % n]))


def triangular_lattice(n):
    """Equilateral triangles on an n x n rhombic patch."""
    i, j = np.meshgrid(np.arange(n + 1), np.arange(n + 1), indexing="ij")
    V = np.column_stack([(i + 0.5 * j).ravel(), (np.sqrt(3) / 2 * j).ravel()])
    vid = lambda a, b: a * (n + 1) + b  # noqa: E731
    a, b = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    a, b = a.ravel(), b.ravel()
    up = np.column_stack([vid(a, b), vid(a + 1, b), vid(a, b + 1)])
    down = np.column_stack([vid(a + 1, b), vid(a + 1, b + 1), vid(a, b + 1)])
    return so.Mesh(V, np.concatenate([up, down]))


def cube_tets():
    """The unit cube as 6 tetrahedra of equal volume (Kuhn subdivision)."""
    V = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)], dtype=float)
    tets = []
    for perm in permutations(range(3)):
        corner = np.zeros(3, dtype=int)
        path = [0]
        for axis in perm:
            corner[axis] = 1
            path.append(corner[0] * 4 + corner[1] * 2 + corner[2])
        tets.append(path)
    return so.Mesh(V, np.array(tets))


def random_planar(seed=0, n=16):
    P = np.random.default_rng(seed).uniform(size=(n, 2))
    return so.Mesh(P, Delaunay(P).simplices)


def random_solid(seed=0, n=16):
    P = np.random.default_rng(seed).uniform(size=(n, 3))
    return so.Mesh(P, Delaunay(P).simplices)


# -- values ---------------------------------------------------------------------------------
def test_morpho_equielement_value():
    # equielement.morpho: LineMesh 0..1:0.5 with the middle vertex moved to 0.3
    m = line_mesh([0.0, 0.3, 1.0])
    eq = EquiElement()
    np.testing.assert_allclose(eq.integrand(m), [0.0, 0.32, 0.0], atol=1e-12)
    assert eq.total(m) == pytest.approx(0.32, abs=1e-12)


@pytest.mark.parametrize("as_field", [False, True])
def test_morpho_weighted_value(as_field):
    # weight_values.morpho: weights [1, 3] on the two edges give 1.70 at the middle vertex:
    # mean size 0.5, mean weight 2: (1 - 1*0.3/(0.5*2))^2 + (1 - 3*0.7/(0.5*2))^2 = 0.49 + 1.21
    m = line_mesh([0.0, 0.3, 1.0])
    weight = so.Field(m, np.array([1.0, 3.0]), grade=1) if as_field else np.array([[1.0, 3.0]])
    eq = EquiElement(grade=1, weight=weight)
    assert eq.integrand(m)[1] == pytest.approx(1.70, abs=1e-12)
    later = EquiElement(grade=1)
    later.weight = weight  # Morpho's le.weight = w
    assert later.integrand(m)[1] == pytest.approx(1.70, abs=1e-12)


def test_weight_with_zero_mean_is_ignored_as_in_morpho():
    m = line_mesh([0.0, 0.3, 1.0])
    assert EquiElement(weight=[1.0, -1.0]).total(m) == pytest.approx(0.32, abs=1e-12)


def test_hand_value_on_a_star():
    # a vertex with three edges of lengths 1, 2, 3 (mean 2): (1/2)^2 + 0 + (1/2)^2 = 0.5;
    # the leaves touch one edge each and contribute nothing
    V = np.array([[0, 0], [1, 0], [0, 2], [-3, 0]], dtype=float)
    m = so.Mesh(V, np.array([[0, 1], [0, 2], [0, 3]]))
    np.testing.assert_allclose(EquiElement().integrand(m), [0.5, 0, 0, 0], atol=1e-14)


@pytest.mark.parametrize(
    "mesh",
    [polygon(12), triangular_lattice(4), cube_tets(), line_mesh(np.linspace(0, 1, 7))],
    ids=["regular-polygon", "equilateral-lattice", "kuhn-cube", "uniform-line"],
)
def test_zero_with_zero_gradient_on_uniform_meshes(mesh):
    eq = EquiElement()
    value, grad = eq.value_and_gradient(mesh)
    assert abs(value) < 1e-24
    assert np.max(np.abs(grad)) < 1e-10


def test_positive_on_a_non_uniform_mesh():
    m = random_perturbation(triangular_lattice(4), scale=0.2, seed=1)
    values = EquiElement().integrand(m)
    assert values.shape == (m.nv,)
    assert np.all(values >= 0) and values.sum() > 1e-3


def test_edges_of_a_triangle_mesh():
    # grade=1 on a triangle mesh equalizes edge lengths: zero on the equilateral lattice even
    # though boundary vertices touch few edges
    m = triangular_lattice(3)
    assert abs(EquiElement(grade=1).total(m)) < 1e-24
    assert EquiElement(grade=1).total(random_perturbation(m, 0.2, seed=2)) > 0


def test_relaxation_equalizes_a_line_mesh():
    # like equielement.morpho's relax(20): gradient descent drives the energy to zero
    m = line_mesh([0.0, 0.3, 1.0])
    eq = EquiElement()
    for _ in range(60):
        m.vertices = m.vertices - 0.02 * eq.gradient(m)
    assert eq.total(m) < 1e-8


# -- derivatives ----------------------------------------------------------------------------
@pytest.mark.parametrize(
    "make, grade",
    [
        (random_planar, None),
        (random_planar, 1),
        (random_solid, None),
        (random_solid, 2),
        (lambda seed: random_perturbation(polygon(9), 0.3, seed), None),
    ],
    ids=["triangles", "edges-of-triangles", "tets", "faces-of-tets", "loop"],
)
def test_gradient(make, grade):
    m = make(3)
    eq = EquiElement(grade=grade)
    assert eq.total(m) > 0
    assert so.check_gradient(eq, m) < 1e-7


def test_weighted_gradient():
    m = random_planar(4)
    w = so.Field(m, np.random.default_rng(0).uniform(0.5, 2.0, size=m.count(2)), grade=2)
    assert so.check_gradient(EquiElement(weight=w), m) < 1e-7


def test_selection_selects_vertices():
    m = random_solid(5)
    eq = EquiElement()
    sel = so.Selection(m, lambda x: x[:, 1] < 0.5)
    ids = sel.ids(0)
    full = eq.integrand(m)
    part = eq.integrand(m, sel)
    np.testing.assert_allclose(part[ids], full[ids])
    assert np.all(np.delete(part, ids) == 0)
    assert eq.total(m, sel) == pytest.approx(full[ids].sum(), rel=1e-13)
    assert so.check_gradient(eq, m, sel) < 1e-7


# -- validation -----------------------------------------------------------------------------
@pytest.mark.parametrize("grade", [0, 4, 1.5, True, "edges"])
def test_bad_grade(grade):
    with pytest.raises(so.ParameterError, match="grade"):
        EquiElement(grade=grade)


def test_grade_above_the_mesh():
    with pytest.raises(so.FunctionalError, match="highest grade is 1"):
        EquiElement(grade=2).total(polygon(5))


def test_weight_of_wrong_length():
    m = polygon(5)
    with pytest.raises(so.FieldError, match="4 values, the mesh has 5"):
        EquiElement(weight=np.ones(4)).total(m)


def test_no_hessian():
    assert not EquiElement().has_hessian
    with pytest.raises(so.FunctionalError, match="no Hessian"):
        EquiElement().hessian(polygon(5))
