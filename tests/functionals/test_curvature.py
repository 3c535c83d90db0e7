"""LineCurvatureSq and MeanCurvatureSq: Morpho's per-vertex curvature energies.

Expected values:
* LineCurvatureSq on a regular n-gon of radius R: each vertex turns by 2 pi/n and owns one edge
  length 2 R sin(pi/n), so the total is exactly (2 pi)^2 / (n 2 R sin(pi/n)), which tends to
  the circle's integral of curvature squared, 2 pi / R.
* MeanCurvatureSq approximates the integral of H^2 dA with H = (k1 + k2)/2 (Morpho's
  normalization |grad_v A|^2 / (4 A_v), grad_v A ~ 2 H A_v n): 4 pi for a sphere.  On a regular
  icosahedron the total is exactly its area: by symmetry every area gradient is radial, and
  sum_v grad_v A . x_v = 2 A (area is homogeneous of degree 2), so |grad_v A| = 2A/12 for
  circumradius 1 and each vertex gives (A/6)^2 / (4 A/12) = A/12.
"""

import numpy as np
import pytest
from scipy.spatial import Delaunay

import shapeopt as so
from shapeopt.functionals.curvature import LineCurvatureSq, MeanCurvatureSq
from shapeopt.testing import random_perturbation

# -- meshes ---------------------------------------------------------------------------------
GOLDEN = (1 + 5**0.5) / 2
ICOSAHEDRON_VERTICES = np.array(
    [[-1, GOLDEN, 0], [1, GOLDEN, 0], [-1, -GOLDEN, 0], [1, -GOLDEN, 0],
     [0, -1, GOLDEN], [0, 1, GOLDEN], [0, -1, -GOLDEN], [0, 1, -GOLDEN],
     [GOLDEN, 0, -1], [GOLDEN, 0, 1], [-GOLDEN, 0, -1], [-GOLDEN, 0, 1]],
    dtype=float,
)  # fmt: skip
ICOSAHEDRON_FACES = np.array(
    [[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4],
     [11, 10, 2], [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8],
     [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]]
)  # fmt: skip


def icosphere(level, radius=1.0):
    """Icosahedron subdivided ``level`` times (each triangle into 4), projected on the sphere."""
    V, F = ICOSAHEDRON_VERTICES.copy(), ICOSAHEDRON_FACES.copy()
    for _ in range(level):
        edges = np.sort(np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]]), axis=1)
        unique, inverse = np.unique(edges, axis=0, return_inverse=True)
        ab, bc, ca = (V.shape[0] + inverse.reshape(3, -1))
        V = np.vstack([V, 0.5 * (V[unique[:, 0]] + V[unique[:, 1]])])
        a, b, c = F.T
        F = np.concatenate([np.column_stack(t) for t in ((a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca))])
    V = radius * V / np.linalg.norm(V, axis=1)[:, None]
    return so.Mesh(V, F)


def polygon(n, radius=1.0, dim=2):
    t = 2 * np.pi * np.arange(n) / n
    V = np.zeros((n, dim))
    V[:, 0], V[:, 1] = radius * np.cos(t), radius * np.sin(t)
    return so.Mesh(V, np.column_stack([np.arange(n), (np.arange(n) + 1) % n]))


def open_curve(n=9, dim=3, seed=0):
    V = np.cumsum(np.random.default_rng(seed).uniform(0.2, 1.0, size=(n, dim)) * [1, -1, 1][:dim], axis=0)
    return so.Mesh(V, np.column_stack([np.arange(n - 1), np.arange(1, n)]))


def bumpy_patch(seed=0, n=25):
    """A non-symmetric open surface: a Delaunay patch on a height field."""
    P = np.random.default_rng(seed).uniform(size=(n, 2))
    z = 0.4 * np.sin(3 * P[:, 0] + 1) * np.cos(2 * P[:, 1])
    return so.Mesh(np.column_stack([P, z]), Delaunay(P).simplices)


def rotation(seed=0):
    Q, R = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))
    return Q * np.sign(np.diag(R))


def ngon_value(n, R):
    return (2 * np.pi) ** 2 / (n * 2 * R * np.sin(np.pi / n))


# -- LineCurvatureSq: values ----------------------------------------------------------------
@pytest.mark.parametrize("n", [5, 20, 100])
@pytest.mark.parametrize("R", [0.5, 2.0])
def test_regular_polygon_exact(n, R):
    assert LineCurvatureSq().total(polygon(n, R)) == pytest.approx(ngon_value(n, R), rel=1e-12)


def test_regular_polygon_converges_to_circle():
    R = 1.5
    errors = [abs(LineCurvatureSq().total(polygon(n, R)) - 2 * np.pi / R) for n in (10, 20, 40, 80)]
    assert np.all(np.diff(errors) < 0)
    # the error is (pi/n)^2/6 relative: second order in the edge length
    assert errors[-1] / (2 * np.pi / R) == pytest.approx((np.pi / 80) ** 2 / 6, rel=0.01)


def test_circle_in_3d_any_orientation():
    m = polygon(30, 0.7, dim=3)
    m.vertices = m.vertices @ rotation(2).T + [1.0, -2.0, 0.5]
    assert LineCurvatureSq().total(m) == pytest.approx(ngon_value(30, 0.7), rel=1e-12)


def test_right_angle_by_hand():
    # turning angle pi/2 between edges of lengths 1 and 3: (pi/2)^2 / 2; end points give 0
    m = so.Mesh(np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 3.0]]), np.array([[0, 1], [1, 2]]))
    np.testing.assert_allclose(LineCurvatureSq().integrand(m), [0, np.pi**2 / 8, 0], atol=1e-14)


def test_straight_line_is_free_with_zero_gradient():
    m = so.Mesh(np.linspace(0, 1, 6)[:, None] * [1.0, 2.0, -1.0], np.column_stack([np.arange(5), np.arange(1, 6)]))
    value, grad = LineCurvatureSq().value_and_gradient(m)
    assert value == 0 and np.all(grad == 0)


def test_edge_orientation_does_not_matter():
    m = random_perturbation(polygon(11), 0.3, seed=4)
    flipped = so.Mesh(m.vertices, m.cells(1)[:, ::-1][np.random.default_rng(0).permutation(11)])
    np.testing.assert_allclose(LineCurvatureSq().integrand(flipped), LineCurvatureSq().integrand(m), rtol=1e-13)


def test_junctions_contribute_nothing():
    # a vertex with three edges is not part of a simple curve; Morpho gives it zero
    V = np.array([[0, 0], [1, 0], [0, 1], [-1, -1]], dtype=float)
    m = so.Mesh(V, np.array([[0, 1], [0, 2], [0, 3]]))
    np.testing.assert_array_equal(LineCurvatureSq().integrand(m), 0)


# -- LineCurvatureSq: derivatives -----------------------------------------------------------
@pytest.mark.parametrize(
    "mesh",
    [random_perturbation(polygon(10), 0.3, seed=1), random_perturbation(polygon(10, dim=3), 0.3, seed=2),
     open_curve(dim=2), open_curve(dim=3)],
    ids=["loop-2d", "loop-3d", "open-2d", "open-3d"],
)  # fmt: skip
def test_line_curvature_gradient(mesh):
    f = LineCurvatureSq()
    assert f.total(mesh) > 0
    assert so.check_gradient(f, mesh) < 1e-7


def test_line_curvature_gradient_nearly_straight():
    # theta -> 0 uses theta/sin(theta) -> 1: the gradient stays accurate
    m = open_curve(dim=3)
    m.vertices = np.linspace(0, 1, m.nv)[:, None] * [1.0, 0.5, 0.2] + 1e-4 * m.vertices
    assert so.check_gradient(LineCurvatureSq(), m, h=1e-8) < 1e-5


def test_line_curvature_selection():
    m = random_perturbation(polygon(12, dim=3), 0.3, seed=5)
    f = LineCurvatureSq()
    sel = so.Selection(m, lambda x: x[:, 0] > 0)
    ids = sel.ids(0)
    assert f.total(m, sel) == pytest.approx(f.integrand(m)[ids].sum(), rel=1e-13)
    assert so.check_gradient(f, m, sel) < 1e-7


def test_line_curvature_needs_edges():
    with pytest.raises(so.FunctionalError, match="needs edges"):
        LineCurvatureSq().total(so.Mesh(np.zeros((3, 2)) + np.arange(3)[:, None]))


# -- MeanCurvatureSq: values ----------------------------------------------------------------
def test_icosahedron_gives_its_area():
    m = icosphere(0)
    a = 4 / np.sqrt(10 + 2 * np.sqrt(5))  # edge of the icosahedron with circumradius 1
    area = 5 * np.sqrt(3) * a**2
    assert so.Area().total(m) == pytest.approx(area, rel=1e-12)
    assert MeanCurvatureSq().total(m) == pytest.approx(area, rel=1e-12)
    np.testing.assert_allclose(MeanCurvatureSq().integrand(m), area / 12, rtol=1e-12)


def test_icosphere_converges_to_4_pi():
    errors = [abs(MeanCurvatureSq().total(icosphere(level)) - 4 * np.pi) for level in range(1, 5)]
    assert np.all(np.diff(errors) < 0)
    assert errors[-1] < 2e-3 * 4 * np.pi
    # second order: halving the edge length divides the error by about 4
    assert errors[-2] / errors[-1] == pytest.approx(4, rel=0.1)


def test_scale_invariant():
    # integral of H^2 dA is dimensionless: the same on a sphere of radius 3
    assert MeanCurvatureSq().total(icosphere(2, radius=3.0)) == pytest.approx(MeanCurvatureSq().total(icosphere(2)), rel=1e-12)


def test_flat_interior_is_free():
    m = bumpy_patch(1)
    m.vertices[:, 2] = 0.0  # planar
    interior = so.Selection.all(m) - so.Selection(m, boundary=True)
    assert interior.ids(0).size > 0
    value, grad = MeanCurvatureSq().value_and_gradient(m, interior)
    assert abs(value) < 1e-24
    assert np.max(np.abs(grad)) < 1e-12
    assert np.all(MeanCurvatureSq().integrand(m) >= 0)


# -- MeanCurvatureSq: derivatives -----------------------------------------------------------
@pytest.mark.parametrize(
    "mesh",
    [random_perturbation(icosphere(1), 0.2, seed=3), bumpy_patch(2),
     so.Mesh(bumpy_patch(3).vertices[:, :2], bumpy_patch(3).cells(2))],
    ids=["perturbed-sphere", "open-surface", "planar-2d"],
)  # fmt: skip
def test_mean_curvature_gradient(mesh):
    f = MeanCurvatureSq()
    assert f.total(mesh) > 0
    assert so.check_gradient(f, mesh) < 1e-7


def test_mean_curvature_selection():
    m = random_perturbation(icosphere(1), 0.2, seed=6)
    f = MeanCurvatureSq()
    sel = so.Selection(m, lambda x: x[:, 2] > 0.2)
    ids = sel.ids(0)
    assert 0 < ids.size < m.nv
    assert f.total(m, sel) == pytest.approx(f.integrand(m)[ids].sum(), rel=1e-13)
    assert np.all(np.delete(f.integrand(m, sel), ids) == 0)
    assert so.check_gradient(f, m, sel) < 1e-7


def test_mean_curvature_gradient_on_finer_sphere_sampled():
    m = random_perturbation(icosphere(3), 0.2, seed=7)
    assert so.check_gradient(MeanCurvatureSq(), m, n_coords=60) < 1e-6


def test_mean_curvature_needs_triangles():
    with pytest.raises(so.FunctionalError, match="needs triangles"):
        MeanCurvatureSq().total(polygon(5, dim=3))


def test_only_the_line_curvature_has_a_hessian():
    assert LineCurvatureSq().has_hessian
    assert not MeanCurvatureSq().has_hessian


# -- LineCurvatureSq: Hessian ---------------------------------------------------------------
@pytest.mark.parametrize(
    "mesh",
    [random_perturbation(polygon(10), 0.3, seed=1), random_perturbation(polygon(10, dim=3), 0.3, seed=2),
     open_curve(dim=2), open_curve(dim=3, seed=3)],
    ids=["loop-2d", "loop-3d", "open-2d", "open-3d"],
)  # fmt: skip
def test_line_curvature_hessian(mesh):
    f = LineCurvatureSq()
    H = f.hessian(mesh)
    assert H.shape == (mesh.nv * mesh.dim,) * 2
    assert abs(H - H.T).max() < 1e-12 * abs(H).max()
    assert so.check_hessian(f, mesh) < 1e-7


def test_line_curvature_hessian_nearly_straight():
    # below theta = 2e-2 the angle factors come from their series: both sides of the switch
    f = LineCurvatureSq()
    for bend in (1e-4, 1e-2, 3e-2):
        m = open_curve(dim=3)
        m.vertices = np.linspace(0, 1, m.nv)[:, None] * [1.0, 0.5, 0.2] + bend * m.vertices
        assert so.check_hessian(f, m, h=1e-8 if bend < 1e-3 else 1e-6) < 1e-6


def test_line_curvature_hessian_selection_and_psd():
    m = random_perturbation(polygon(12, dim=3), 0.3, seed=5)
    f = LineCurvatureSq()
    sel = so.Selection(m, lambda x: x[:, 0] > 0)
    assert so.check_hessian(f, m, sel) < 1e-7
    convex = f.hessian(m, psd=True).toarray()
    assert np.linalg.eigvalsh(convex).min() > -1e-10 * np.abs(convex).max()
    assert np.linalg.eigvalsh(f.hessian(m).toarray()).min() < 0  # the exact one is indefinite here


def test_newton_relaxes_a_closed_curve_of_fixed_length_in_few_steps():
    # bending energy at fixed length L.  With turning angles theta_v summing to 2 pi and
    # vertex lengths l_v summing to L, Cauchy-Schwarz gives sum theta_v^2 / l_v >= 4 pi^2 / L,
    # with equality when theta_v / l_v is the same everywhere (a discrete circle; the regular
    # n-gon is one of them): an ellipse must relax onto that bound
    n = 24
    t = 2 * np.pi * np.arange(n) / n
    mesh = so.Mesh(np.column_stack([np.cos(t), 0.6 * np.sin(t)]), np.column_stack([np.arange(n), (np.arange(n) + 1) % n]))
    length = so.Length().total(mesh)
    prob = so.OptimizationProblem(mesh)
    prob.add_energy(LineCurvatureSq())
    prob.add_constraint(so.Length())
    opt = so.ShapeOptimizer(prob, mesh)
    opt.quiet = True
    res = opt.newton(40, etol=0.0, gtol=1e-10)
    assert res.method == "newton" and res.converged and res.iterations <= 10
    # the last steps square the force, up to a modest constant
    f = res.force_history
    near = np.flatnonzero((f[:-1] < 1.0) & (f[:-1] > 1e-8))
    assert near.size >= 2 and np.all(f[near + 1] <= 100.0 * f[near] ** 2)
    assert so.Length().total(mesh) == pytest.approx(length, rel=1e-10)
    assert LineCurvatureSq().total(mesh) == pytest.approx(4 * np.pi**2 / length, rel=1e-10)
    d = np.diff(mesh.vertices[np.r_[n - 1, np.arange(n), 0]], axis=0)  # edge into and out of each vertex
    cross = d[:-1, 0] * d[1:, 1] - d[:-1, 1] * d[1:, 0]
    turns = np.arctan2(cross, np.einsum("ni,ni->n", d[:-1], d[1:]))
    vertex_length = 0.5 * (np.linalg.norm(d[:-1], axis=1) + np.linalg.norm(d[1:], axis=1))
    np.testing.assert_allclose(turns / vertex_length, 2 * np.pi / length, rtol=1e-6)
