"""LinearElasticity: Morpho's discrete Green-Lagrange energy, with exact gradient and Hessian.

Expected values come from continuum elasticity: for an affine map x -> L x the functional's
strain is exactly C = (L^T L - I)/2 (see the module docstring), so the energy of a uniform
deformation is the density mu tr(C^2) + lambda/2 tr(C)^2 (unit Young's modulus,
mu = 1/(2(1+nu)), lambda = nu/((1+nu)(1-2nu)), Morpho's help page) times the reference measure.
"""

from itertools import permutations

import numpy as np
import pytest
from scipy.spatial import Delaunay

import shapeopt as so
from shapeopt.functionals.elasticity import LinearElasticity, lame_parameters
from shapeopt.testing import random_perturbation


def cube_tets(n):
    """Unit cube split into n^3 cubes of 6 tetrahedra each (Kuhn subdivision)."""
    g = np.arange(n + 1)
    X, Y, Z = np.meshgrid(g, g, g, indexing="ij")
    V = np.stack([X.ravel(), Y.ravel(), Z.ravel()], axis=1) / n

    def vid(i, j, k):
        return (i * (n + 1) + j) * (n + 1) + k

    corners = np.stack(np.meshgrid(np.arange(n), np.arange(n), np.arange(n), indexing="ij"), -1).reshape(-1, 3)
    tets = []
    for perm in permutations(range(3)):
        path = [np.zeros(3, dtype=int)]
        for axis in perm:
            step = path[-1].copy()
            step[axis] += 1
            path.append(step)
        tets.append(np.stack([vid(*(corners + p).T) for p in path], axis=1))
    return so.Mesh(V, np.concatenate(tets))


def density(L, nu, k):
    """Continuum energy density of the affine map x -> L x (k x k)."""
    mu, lam = lame_parameters(nu)
    C = 0.5 * (L.T @ L - np.eye(k))
    return mu * np.trace(C @ C) + 0.5 * lam * np.trace(C) ** 2


def random_planar(seed=0, n=14):
    rng = np.random.default_rng(seed)
    P = rng.uniform(size=(n, 2))
    return so.Mesh(P, Delaunay(P).simplices)


def random_solid(seed=0, n=14):
    rng = np.random.default_rng(seed)
    P = rng.uniform(size=(n, 3))
    return so.Mesh(P, Delaunay(P).simplices)


def random_surface(seed=0, n=14):
    """Triangles embedded in 3D: a Delaunay patch lifted onto a bumpy height field."""
    rng = np.random.default_rng(seed)
    P = rng.uniform(size=(n, 2))
    z = 0.3 * np.sin(3 * P[:, 0]) * np.cos(2 * P[:, 1])
    return so.Mesh(np.column_stack([P, z]), Delaunay(P).simplices)


def rotation(seed=0):
    rng = np.random.default_rng(seed)
    Q, R = np.linalg.qr(rng.normal(size=(3, 3)))
    Q = Q * np.sign(np.diag(R))
    return Q if np.linalg.det(Q) > 0 else -Q


# -- values ---------------------------------------------------------------------------------
def test_zero_energy_and_gradient_at_reference():
    ref = cube_tets(2)
    le = LinearElasticity(ref)
    value, grad = le.value_and_gradient(ref.copy())
    assert abs(value) < 1e-14
    assert np.max(np.abs(grad)) < 1e-13


@pytest.mark.parametrize("make", [cube_tets, lambda n: random_surface(1)])
def test_rigid_motion_costs_nothing(make):
    ref = make(2)
    le = LinearElasticity(ref, poisson_ratio=0.25)
    moved = ref.with_vertices(ref.vertices @ rotation(3).T + np.array([0.3, -1.0, 2.0]))
    value, grad = le.value_and_gradient(moved)
    assert abs(value) < 1e-13
    assert np.max(np.abs(grad)) < 1e-12


@pytest.mark.parametrize("strain", [0.01, 0.1, 0.5])
@pytest.mark.parametrize("nu", [0.0, 0.3, 0.45])
def test_uniform_stretch_of_unit_cube(strain, nu):
    # x -> (1+e) x: C = ((1+e)^2 - 1)/2 I, density (3 mu + 9 lambda/2) c^2, volume 1.
    ref = cube_tets(3)
    le = LinearElasticity(ref, poisson_ratio=nu)
    mu, lam = lame_parameters(nu)
    c = ((1 + strain) ** 2 - 1) / 2
    expected = (3 * mu + 4.5 * lam) * c**2
    assert le.total(ref.with_vertices((1 + strain) * ref.vertices)) == pytest.approx(expected, rel=1e-12)


def test_general_affine_map_matches_continuum_density():
    ref = cube_tets(2)
    L = np.array([[1.1, 0.2, 0.0], [-0.1, 0.95, 0.3], [0.05, 0.0, 1.2]])
    le = LinearElasticity(ref, poisson_ratio=0.3)
    deformed = ref.with_vertices(ref.vertices @ L.T + 0.7)
    assert le.total(deformed) == pytest.approx(density(L, 0.3, 3), rel=1e-12)
    # every element carries the same density: the integrand is density x element volume
    np.testing.assert_allclose(le.integrand(deformed), density(L, 0.3, 3) * ref.measures(3), rtol=1e-12)


def test_planar_stretch():
    ref = random_planar(2)
    L = np.diag([1.3, 0.8])
    le = LinearElasticity(ref, poisson_ratio=0.2)
    area = float(np.sum(ref.measures(2)))
    assert le.total(ref.with_vertices(ref.vertices @ L.T)) == pytest.approx(density(L, 0.2, 2) * area, rel=1e-12)


def test_one_dimensional_bar():
    # a bar of length 2 in 10 segments stretched by s: C = (s^2 - 1)/2, density (mu + lambda/2) C^2
    x = np.linspace(0.0, 2.0, 11) ** 1.3  # uneven segments: the answer must not care
    x = 2.0 * x / x[-1]
    ref = so.Mesh(x[:, None], np.column_stack([np.arange(10), np.arange(1, 11)]))
    le = LinearElasticity(ref, poisson_ratio=0.3)
    mu, lam = lame_parameters(0.3)
    s = 1.25
    c = (s**2 - 1) / 2
    assert le.total(ref.with_vertices(s * ref.vertices)) == pytest.approx(2.0 * (mu + 0.5 * lam) * c**2, rel=1e-12)


def test_edges_of_a_bar_embedded_in_3d():
    t = np.linspace(0, 1, 6)
    direction = np.array([1.0, 2.0, -2.0]) / 3.0
    ref = so.Mesh(t[:, None] * direction, np.column_stack([np.arange(5), np.arange(1, 6)]))
    le = LinearElasticity(ref)
    mu, lam = lame_parameters(0.3)
    c = (0.9**2 - 1) / 2
    assert le.total(ref.with_vertices(0.9 * ref.vertices)) == pytest.approx((mu + 0.5 * lam) * c**2, rel=1e-12)


def test_hessian_at_reference_is_small_strain_stiffness():
    # At the reference, E(u) ~ 1/2 u^T H u, which for an affine displacement u = B x is the
    # linear (small-strain) energy  [mu tr(eps^2) + lambda/2 tr(eps)^2] V, eps = sym(B).
    ref = cube_tets(2)
    le = LinearElasticity(ref, poisson_ratio=0.3)
    B = np.array([[0.1, 0.3, -0.2], [0.0, -0.4, 0.1], [0.2, 0.5, 0.3]])
    u = (ref.vertices @ B.T).ravel()
    mu, lam = lame_parameters(0.3)
    eps = 0.5 * (B + B.T)
    expected = mu * np.trace(eps @ eps) + 0.5 * lam * np.trace(eps) ** 2
    assert 0.5 * u @ (le.hessian(ref) @ u) == pytest.approx(expected, rel=1e-12)


# -- derivatives ----------------------------------------------------------------------------
@pytest.mark.parametrize(
    "make",
    [random_planar, random_solid, random_surface],
    ids=["triangles-2d", "tets-3d", "triangles-in-3d"],
)
def test_gradient_and_hessian(make):
    ref = make(5)
    le = LinearElasticity(ref, poisson_ratio=0.35)
    deformed = random_perturbation(ref, scale=0.3, seed=7)
    assert le.total(deformed) > 0
    assert so.check_gradient(le, deformed) < 1e-7
    assert so.check_hessian(le, deformed) < 1e-6


@pytest.mark.parametrize("dim", [1, 2, 3])
def test_gradient_and_hessian_of_edges(dim):
    rng = np.random.default_rng(dim)
    P = np.cumsum(rng.uniform(0.5, 1.0, size=(8, dim)), axis=0)
    ref = so.Mesh(P, np.column_stack([np.arange(7), np.arange(1, 8)]))
    le = LinearElasticity(ref)
    deformed = random_perturbation(ref, scale=0.3, seed=2)
    assert so.check_gradient(le, deformed) < 1e-7
    assert so.check_hessian(le, deformed) < 1e-6


def test_hessian_is_symmetric_and_integrand_sums_to_total():
    ref = random_solid(3)
    le = LinearElasticity(ref)
    deformed = random_perturbation(ref, scale=0.3, seed=1)
    H = le.hessian(deformed)
    assert abs(H - H.T).max() < 1e-12 * abs(H).max()
    assert np.sum(le.integrand(deformed)) == pytest.approx(le.total(deformed), rel=1e-13)


def test_selection_restricts_elements():
    ref = random_solid(4)
    le = LinearElasticity(ref)
    deformed = random_perturbation(ref, scale=0.3, seed=1)
    sel = so.Selection(deformed, lambda x: x[:, 0] > 0.3)
    ids = sel.ids(3)
    assert 0 < ids.size < deformed.count(3)
    assert le.total(deformed, sel) == pytest.approx(np.sum(le.integrand(deformed)[ids]), rel=1e-13)
    assert so.check_gradient(le, deformed, sel) < 1e-7
    assert so.check_hessian(le, deformed, sel) < 1e-6


def test_lower_grade_on_a_solid():
    # grade=2 on a tetrahedral mesh: the elastic energy of its triangles (Morpho's
    # LinearElasticity(mref, 2)); a uniform stretch costs (2 mu + 2 lambda) c^2 per unit area.
    ref = cube_tets(1)
    le = LinearElasticity(ref, grade=2)
    mu, lam = lame_parameters(0.3)
    c = (1.1**2 - 1) / 2
    area = float(np.sum(ref.measures(2)))
    assert le.total(ref.with_vertices(1.1 * ref.vertices)) == pytest.approx((2 * mu + 2 * lam) * c**2 * area, rel=1e-12)


def test_poisson_ratio_can_be_changed():
    ref = cube_tets(1)
    le = LinearElasticity(ref, poisson_ratio=0.3)
    stretched = ref.with_vertices(1.2 * ref.vertices)
    le.poisson_ratio = 0.1
    mu, lam = lame_parameters(0.1)
    c = (1.2**2 - 1) / 2
    assert le.total(stretched) == pytest.approx((3 * mu + 4.5 * lam) * c**2, rel=1e-12)


def test_update_replaces_the_reference():
    ref = cube_tets(1)
    le = LinearElasticity(ref)
    stretched = ref.with_vertices(1.2 * ref.vertices)
    le.update(stretched)
    assert abs(le.total(stretched)) < 1e-14


# -- validation -----------------------------------------------------------------------------
def test_degenerate_reference_element_is_named():
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 0]], dtype=float)
    tets = np.array([[0, 1, 2, 3], [0, 1, 2, 4]])  # the second is flat (all in z = 0)
    with pytest.raises(so.MeshError, match=r"element 1 \[0, 1, 2, 4\] is degenerate"):
        LinearElasticity(so.Mesh(V, tets))


def test_coincident_reference_vertices_are_degenerate():
    V = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 0.0]])
    with pytest.raises(so.ShapeOptError, match="element 1"):
        LinearElasticity(so.Mesh(V, np.array([[0, 1], [1, 2]])))


@pytest.mark.parametrize("nu", [0.5, -1.0, 0.7, float("nan"), "soft"])
def test_bad_poisson_ratio(nu):
    with pytest.raises(so.ParameterError, match="poisson_ratio"):
        LinearElasticity(cube_tets(1), poisson_ratio=nu)


@pytest.mark.parametrize("grade", [0, 4, 1.5, "tets", True])
def test_bad_grade(grade):
    with pytest.raises(so.ParameterError, match="grade"):
        LinearElasticity(cube_tets(1), grade=grade)


def test_mesh_with_other_topology_is_rejected():
    le = LinearElasticity(cube_tets(1))
    with pytest.raises(so.FunctionalError, match="differ from the reference"):
        le.total(cube_tets(2))


def test_reference_is_not_modified_and_lives_in_the_functional():
    ref = cube_tets(1)
    before = ref.vertices.copy()
    le = LinearElasticity(ref)
    le.gradient(ref.with_vertices(1.3 * ref.vertices))
    np.testing.assert_array_equal(ref.vertices, before)
    assert le.reference is ref


# -- Morpho's own test cases (test/functionals/linearelasticity/*.morpho and their meshes) ---
MORPHO_SQUARE = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], dtype=float)
MORPHO_FACES = np.array([[0, 1, 2], [1, 2, 3]])


def morpho_square(vertices):
    return so.Mesh(np.asarray(vertices, dtype=float), MORPHO_FACES)


def test_morpho_linearelasticity_values():
    # linearelasticity.morpho: poissonratio 0.2; stretchsquare.mesh, shearsquare.mesh, scalesquare.mesh
    le = LinearElasticity(morpho_square(MORPHO_SQUARE))
    le.poisson_ratio = 0.2
    assert le.grade == 2
    stretch = morpho_square([[0, 0, 0], [2, 0, 0], [0, 1, 0], [2, 1, 0]])
    np.testing.assert_allclose(le.integrand(stretch), 0.625, atol=1e-5)
    assert le.total(stretch) == pytest.approx(1.25, abs=1e-12)
    shear = morpho_square([[0, 0, 0], [1, 0, 0], [0.5, 1, 0], [1.5, 1, 0]])
    np.testing.assert_allclose(le.integrand(shear), 0.0303819, atol=1e-6)
    scale = morpho_square([[0, 0, 0], [2, 0, 0], [0, 2, 0], [2, 2, 0]])
    np.testing.assert_allclose(le.integrand(scale), 1.5625, atol=1e-12)
    # Morpho prints the gradient as columns per vertex: x row, y row, z row
    expected = np.array([[-2.08333, -2.08333, 0], [2.08333, -2.08333, 0], [-2.08333, 2.08333, 0], [2.08333, 2.08333, 0]])
    np.testing.assert_allclose(le.gradient(scale), expected, atol=1e-5)


def test_morpho_linearelasticity_grade1_values():
    # grade1.morpho: LinearElasticity(mref, 1), poissonratio 0.2, on stretchsquare.mesh
    le = LinearElasticity(morpho_square(MORPHO_SQUARE), poisson_ratio=0.2, grade=1)
    stretch = morpho_square([[0, 0, 0], [2, 0, 0], [0, 1, 0], [2, 1, 0]])
    assert le.total(stretch) == pytest.approx(2.94194, abs=1e-5)
    # Morpho orders these edges (0,1), (0,2), (1,2), (1,3), (2,3) as well
    np.testing.assert_allclose(le.integrand(stretch), [1.25, 0, 0.441942, 0, 1.25], atol=1e-6)
