"""The curved surface of quadratic tetrahedra against spheres: least distances of curved
corners, edges and faces (against dense sampling), their exact derivatives, and the
constraint that holds the whole curved surface (its protocol, and a gel held by it)."""

import numpy as np
import pytest

import shapeopt as so
from shapeopt.constraints.quadratic_surface import QuadraticSurfaceContact
from shapeopt.geometry.quadratic_distance import feature_derivatives, feature_distances, feature_shape
from shapeopt.mesh.quadratic import QuadraticTetrahedra, quadratic_boundary
from shapeopt.mesh.refine import refine
from shapeopt.testing import check_constraint, random_perturbation

_FACE = np.array([[0, 0, 0], [0.5, 0, 0], [0, 0.5, 0], [0.25, 0, 0], [0.25, 0.25, 0], [0, 0.25, 0]], dtype=float)


def curved_faces(m=120, seed=0):
    rng = np.random.default_rng(seed)
    return _FACE[None] + np.array([-0.2, -0.2, 1.1]) + 0.05 * rng.standard_normal((m, 6, 3))


def sampled_minimum(kind, X, centers, radius, n=60):
    if kind == 1:
        points = np.linspace(0.0, 1.0, 20 * n + 1)[:, None]
    else:
        points = np.array([(i / n, j / n) for i in range(n + 1) for j in range(n + 1 - i)])
    N, _, _ = feature_shape(kind, points)
    S = np.einsum("sa,mai->msi", N, X)
    return (np.linalg.norm(S - centers[:, None], axis=2) - radius).min(axis=1)


def test_the_least_distance_of_curved_faces_and_edges_matches_dense_sampling():
    X = curved_faces()
    c, R = np.zeros((X.shape[0], 3)), np.ones(X.shape[0])
    d, _, inside = feature_distances(2, X, c, R)
    sampled = sampled_minimum(2, X, c, 1.0)
    # where the minimum is inside the face it is the face's least distance (sampling errs high)
    assert np.all(d[inside] <= sampled[inside] + 1e-12)
    assert np.all(d[inside] >= sampled[inside] - 1e-4)
    closed = [np.where(inside, d, np.inf)]
    for edge in ((0, 1, 3), (1, 2, 4), (0, 2, 5)):
        de, _, inside_edge = feature_distances(1, X[:, list(edge)], c, R)
        assert np.all(de <= sampled_minimum(1, X[:, list(edge)], c, 1.0) + 1e-12)
        closed.append(de)
    closed += [np.linalg.norm(X[:, a], axis=1) - 1.0 for a in range(3)]
    assert np.allclose(np.min(closed, axis=0), sampled, atol=1e-4)  # the closed face: interior, edges or corners


@pytest.mark.parametrize("kind, nodes", [(0, [0]), (1, [0, 1, 3]), (2, [0, 1, 2, 3, 4, 5])])
def test_interior_minima_have_exact_gradients_and_hessians(kind, nodes):
    X = curved_faces(80, seed=1)[:, nodes]
    c, R = np.zeros((X.shape[0], 3)), np.ones(X.shape[0])
    d, xi, inside = feature_distances(kind, X, c, R)
    sel = np.flatnonzero(inside)[:6]
    assert sel.size >= 3
    g, H = feature_derivatives(kind, X[sel], c[sel], xi[sel])
    h = 1e-6
    for a in range(len(nodes)):
        for i in range(3):
            plus, minus = X[sel].copy(), X[sel].copy()
            plus[:, a, i] += h
            minus[:, a, i] -= h
            dp, xp, _ = feature_distances(kind, plus, c[sel], R[sel])
            dm, xm, _ = feature_distances(kind, minus, c[sel], R[sel])
            assert np.allclose((dp - dm) / (2 * h), g[:, a, i], atol=1e-7)
            gp, _ = feature_derivatives(kind, plus, c[sel], xp)
            gm, _ = feature_derivatives(kind, minus, c[sel], xm)
            assert np.allclose((gp - gm) / (2 * h), H[:, :, :, a, i], atol=1e-6)
    assert np.allclose(H, H.transpose(0, 3, 4, 1, 2), atol=1e-12)


def small_gel(h=0.6):
    ball = so.meshgen.ball(1.0, h, surface_h=h)
    r = refine(ball, project=so.meshgen.onto_sphere(1.0), details=True)
    return r, QuadraticTetrahedra.of_refinement(r)


def test_the_curved_boundary_is_closed():
    r, q = small_gel()
    corners, edges, faces = quadratic_boundary(q)
    # a closed surface: every edge on two faces, Euler characteristic 2
    assert corners.size - edges.shape[0] + faces.shape[0] == 2
    assert 2 * edges.shape[0] == 3 * faces.shape[0]
    assert np.all(np.abs(np.linalg.norm(r.mesh.vertices[faces], axis=2) - 1.0) < 1e-12)  # every node on the sphere


def test_the_constraint_keeps_the_protocol():
    r, q = small_gel(0.8)
    mesh = random_perturbation(r.mesh.with_vertices(1.3 * r.mesh.vertices), 0.02, seed=3)
    centers = np.array([[1.7, 0.1, 0.05], [-0.1, -1.75, 0.2]])
    contact = QuadraticSurfaceContact(q, centers, 0.4)
    _, edges, faces = (group.rows.size for group in contact.measure(mesh.vertices))
    assert edges > 0 and faces > 0  # curved edges and faces within reach of the beads: rows to check
    report = check_constraint(contact, mesh, picklable=False, n_coords=24)
    assert report.ok, report


def test_a_face_in_contact_takes_the_place_of_its_edges_and_corners():
    r, q = small_gel()
    contact = QuadraticSurfaceContact(q, np.array([[2.0, 0.0, 0.0]]), 0.5)
    corners, edges, faces = contact.features
    offsets = contact._offsets()
    near = np.ones(contact.m, dtype=bool)
    out = contact.snappable(near)
    assert out[offsets[2]:].all()  # every face stays
    assert not out[:offsets[2]].any()  # every edge and corner is some face's
    near = np.zeros(contact.m, dtype=bool)
    near[offsets[1]] = True  # one edge near: its two corners give way
    out = contact.snappable(near)
    ends = contact._corner_row[edges[0, :2]]
    assert out[offsets[1]] and not out[ends].any() and out.sum() == 1
