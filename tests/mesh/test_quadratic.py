"""Quadratic (10-node) tetrahedra on a once-refined mesh: the isoparametric map, its volume
and the exact derivatives of functionals summed over its quadrature points."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import shapeopt as so
from shapeopt.errors import FunctionalError, MeshError
from shapeopt.functionals.quadratic import QuadraticVolume
from shapeopt.mesh.quadratic import QuadraticTetrahedra, cofactor3, det3, det3_hessian, quadratic_shape_gradients
from shapeopt.mesh.refine import refine
from shapeopt.quadrature import simplex_rule
from shapeopt.testing import check_gradient, check_hessian, random_perturbation

TET = so.Mesh(np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]]), np.array([[0, 1, 2, 3]]))


def curved_ball(h, radius=1.0):
    ball = so.meshgen.ball(radius, h, surface_h=h)
    return refine(ball, project=so.meshgen.onto_sphere(radius), details=True)


def test_the_shape_functions_are_a_partition_of_unity_and_reproduce_linear_maps():
    points, _ = simplex_rule(3, 4)
    dN = quadratic_shape_gradients(points)
    assert np.allclose(dN.sum(axis=1), 0.0)  # the gradient of sum N_a = 1
    r = refine(TET, details=True)
    X = r.mesh.vertices[r.nodes[3][0]]  # the ten nodes of the unit tetrahedron
    A = np.array([[1.0, 0.2, -0.3], [0.1, 0.9, 0.4], [0.0, -0.5, 1.2]])
    G = np.einsum("ai,qaj->qij", X @ A.T, dN)
    assert np.allclose(G, A)  # a linear map's Jacobian, at every point


def test_the_determinant_helpers_match_numpy():
    rng = np.random.default_rng(0)
    G = rng.normal(size=(7, 3, 3))
    assert np.allclose(det3(G), np.linalg.det(G))
    assert np.allclose(cofactor3(G), np.linalg.det(G)[:, None, None] * np.linalg.inv(G).transpose(0, 2, 1))
    h = 1e-6
    numeric = np.empty((7, 3, 3, 3, 3))
    for k in range(3):
        for l in range(3):
            E = np.zeros((3, 3))
            E[k, l] = h
            numeric[:, :, :, k, l] = (cofactor3(G + E) - cofactor3(G - E)) / (2 * h)
    assert np.allclose(det3_hessian(G), numeric, atol=1e-8)


def test_straight_quadratic_elements_have_the_linear_volume():
    ball = so.meshgen.ball(1.0, 0.5, surface_h=0.5)
    r = refine(ball, details=True)  # midpoints on the straight edges: the polyhedron
    q = QuadraticTetrahedra.of_refinement(r)
    assert QuadraticVolume(q).total(r.mesh) == pytest.approx(so.Volume().total(ball), rel=1e-13)


def test_the_curved_ball_volume_converges_at_fourth_order_where_the_polyhedron_converges_at_second():
    exact = 4.0 * np.pi / 3.0
    p2, p1, sizes = [], [], []
    for h in (0.8, 0.4):
        r = curved_ball(h)
        q = QuadraticTetrahedra.of_refinement(r)
        p2.append(abs(QuadraticVolume(q).total(r.mesh) - exact))
        p1.append(abs(so.Volume().total(r.mesh) - exact))
        sizes.append(np.count_nonzero(r.mesh.boundary(2)))
    halving = np.log2(sizes[1] / sizes[0]) / 2.0  # how many times the surface's h halved
    assert np.log2(p2[0] / p2[1]) / halving > 3.5
    assert np.log2(p1[0] / p1[1]) / halving == pytest.approx(2.0, abs=0.4)
    assert p2[1] < 0.05 * p1[1]


def test_the_reference_measures_sum_to_the_volume_and_the_rule_is_exact_for_a_dilation():
    r = curved_ball(0.6)
    q = QuadraticTetrahedra.of_refinement(r)
    V0 = q.volume(r.mesh.vertices)
    assert q.reference_measures.sum() == pytest.approx(V0, rel=1e-13)
    assert q.volume(1.7 * r.mesh.vertices) == pytest.approx(1.7**3 * V0, rel=1e-13)


def test_quadratic_volume_has_exact_derivatives_on_a_random_mesh():
    r = curved_ball(0.6)
    q = QuadraticTetrahedra.of_refinement(r)
    mesh = random_perturbation(r.mesh, 0.05, seed=4)
    f = QuadraticVolume(q)
    assert check_gradient(f, mesh, n_coords=60) < 1e-6
    assert check_hessian(f, mesh, n_coords=20) < 1e-6
    H = f.hessian(mesh)
    assert abs(H - H.T).max() < 1e-12
    assert np.linalg.eigvalsh(f.hessian(mesh, psd=True).toarray()).min() > -1e-10


def test_quadratic_volume_is_invariant_under_rigid_motions_and_renumbering():
    r = curved_ball(0.6)
    q = QuadraticTetrahedra.of_refinement(r)
    mesh = random_perturbation(r.mesh, 0.05, seed=5)
    f = QuadraticVolume(q)
    R = Rotation.from_rotvec([0.3, -0.7, 0.2]).as_matrix()
    moved = mesh.with_vertices(mesh.vertices @ R.T + [4.0, -2.0, 7.0])
    assert f.total(moved) == pytest.approx(f.total(mesh), rel=1e-12)
    assert np.allclose(f.gradient(moved), f.gradient(mesh) @ R.T, atol=1e-12)
    order = np.random.default_rng(1).permutation(q.n)
    shuffled = QuadraticTetrahedra(q.nodes[order], r.mesh.vertices)
    assert QuadraticVolume(shuffled).total(mesh) == pytest.approx(f.total(mesh), rel=1e-13)


def test_bad_inputs_say_what_is_wrong():
    r = curved_ball(0.8)
    with pytest.raises(MeshError, match="10 node ids"):
        QuadraticTetrahedra(r.nodes[3][:, :4], r.mesh.vertices)
    with pytest.raises(MeshError, match="node ids must lie"):
        QuadraticTetrahedra(r.nodes[3] + r.mesh.nv, r.mesh.vertices)
    bent = r.mesh.vertices.copy()
    edge_node = r.nodes[3][0, 4]
    bent[edge_node] = bent[r.nodes[3][0, 2]] * 3.0  # an edge node dragged far past the element
    with pytest.raises(MeshError, match="inverted or degenerate"):
        QuadraticTetrahedra(r.nodes[3], bent)
    q = QuadraticTetrahedra.of_refinement(r)
    with pytest.raises(FunctionalError, match="no selection"):
        QuadraticVolume(q).total(r.mesh, so.Selection(r.mesh, boundary=True))
    with pytest.raises(MeshError, match="live on"):
        QuadraticVolume(q).total(so.meshgen.ball(1.0, 0.8))


def test_a_quadratic_functional_without_its_kernels_cannot_be_made():
    from shapeopt.functionals.quadratic import QuadraticFunctional

    class OnlyValues(QuadraticFunctional):
        def point_values(self, G):
            return np.zeros(G.shape[:2])

    with pytest.raises(TypeError, match="point_gradients"):
        OnlyValues(QuadraticTetrahedra.of_refinement(curved_ball(0.8)))
