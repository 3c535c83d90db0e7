"""The obstacle protocol from the outside: an obstacle that implements ``point_proximity``
alone (a torus, as a plugin would write it) gets simplex proximity, first contacts, a
constraint, the geometric checks and the contact analysis, each checked against brute force."""

import numpy as np
import pytest

import shapeopt as so
from shapeopt.constraints import ObstacleConstraint
from shapeopt.geometry import Obstacle, Proximity, barycentric_lattice


class Torus(Obstacle):
    """The solid torus of major radius ``R`` and minor radius ``r`` about the z axis."""

    kind = "torus"

    def __init__(self, R=1.0, r=0.35):
        self.R, self.r = R, r

    @property
    def curvature_radius(self):
        return self.r

    @property
    def scale(self):
        return self.r

    def point_proximity(self, points, part=None, hint=None):
        P = np.atleast_2d(np.asarray(points, dtype=float))
        rho = np.hypot(P[:, 0], P[:, 1])
        around = np.where(rho[:, None] > 0, P[:, :2] / np.where(rho > 0, rho, 1.0)[:, None], [1.0, 0.0])
        ring = np.c_[self.R * around, np.zeros(len(P))]  # the nearest point of the core circle
        offset = P - ring
        length = np.linalg.norm(offset, axis=1)
        normal = np.where(length[:, None] > 0, offset / np.where(length > 0, length, 1.0)[:, None], [0.0, 0.0, 1.0])
        return Proximity.at_points(P, length - self.r, ring + self.r * normal, normal)

    def interior_points(self):
        return np.array([[self.R, 0.0, 0.0]]), np.zeros(1, dtype=np.int64)

    def distance_hessian(self, points, part=None):
        # the distance to the core circle in cylindrical coordinates (rho, phi, z): its
        # (rho, z) block, and the azimuthal term (1 / rho) dD/drho
        P = np.atleast_2d(np.asarray(points, dtype=float))
        rho = np.hypot(P[:, 0], P[:, 1])
        e_rho = np.c_[P[:, :2] / rho[:, None], np.zeros(len(P))]
        e_phi = np.c_[-e_rho[:, 1], e_rho[:, 0], np.zeros(len(P))]
        e_z = np.broadcast_to([0.0, 0.0, 1.0], P.shape)
        a, z = rho - self.R, P[:, 2]
        D = np.hypot(a, z)

        def outer(u, v):
            return u[:, :, None] * v[:, None, :]

        planar = (z * z)[:, None, None] * outer(e_rho, e_rho) + (a * a)[:, None, None] * outer(e_z, e_z) \
            - (a * z)[:, None, None] * (outer(e_rho, e_z) + outer(e_z, e_rho))
        return planar / (D ** 3)[:, None, None] + (a / (D * rho))[:, None, None] * outer(e_phi, e_phi)


def torus_surface(t, n=500):
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, n), np.linspace(0, 2 * np.pi, n))
    u, v = u.ravel(), v.ravel()
    return np.c_[(t.R + t.r * np.cos(v)) * np.cos(u), (t.R + t.r * np.cos(v)) * np.sin(u), t.r * np.sin(v)]


def test_the_torus_measures_points_as_dense_surface_sampling_does():
    from scipy.spatial import cKDTree

    t = Torus()
    rng = np.random.default_rng(0)
    P = rng.uniform(-1.6, 1.6, size=(2000, 3)) * [1, 1, 0.4]
    d = t.signed_distance(P)
    brute = cKDTree(torus_surface(t)).query(P)[0]
    assert np.all(np.abs(d) <= brute + 1e-12) and np.all(brute - np.abs(d) < 1e-2)
    # the normal is the gradient of the signed distance
    h = 1e-6
    fd = np.stack([(t.signed_distance(P + h * e) - t.signed_distance(P - h * e)) / (2 * h) for e in np.eye(3)], axis=1)
    away = np.hypot(P[:, 0], P[:, 1]) > 0.05  # off the axis, where the core's nearest point is unique
    assert np.abs(fd[away] - t.normal_at(P[away])).max() < 1e-6


@pytest.mark.parametrize("k", [1, 2])
def test_simplex_proximity_of_an_obstacle_that_knows_only_points(k):
    t = Torus()
    rng = np.random.default_rng(k)
    X = rng.normal(size=(40, 1, 3)) * [1.0, 1.0, 0.2] + rng.normal(size=(40, k + 1, 3)) * 0.25
    near = t.proximity(X)
    assert near.distance.shape == (40,) and near.barycentric.shape == (40, k + 1)
    assert np.allclose(np.einsum("nk,nkd->nd", near.barycentric, X), near.on_simplex)
    assert np.allclose(t.signed_distance(near.on_simplex), near.distance)
    L = barycentric_lattice(k + 1, 60)
    S = np.einsum("sk,nkd->nsd", L, X)
    brute = t.signed_distance(S.reshape(-1, 3)).reshape(40, -1).min(axis=1)
    size = np.linalg.norm(X[:, :, None] - X[:, None], axis=3).max(axis=(1, 2))
    # never above the lattice's least value, never below it by more than the lattice's resolution
    assert np.all(near.distance <= brute + 1e-12) and np.all(brute - near.distance <= size / 60 + 1e-12)


@pytest.mark.parametrize("k", [0, 1, 2])
def test_first_contact_is_never_after_the_contact_and_right_up_to_the_tolerance(k):
    t = Torus()
    rng = np.random.default_rng(10 + k)
    start = np.c_[rng.uniform(-0.6, 0.6, (30, 2)), np.full(30, 0.8)][:, None] + rng.normal(size=(30, k + 1, 3)) * 0.1
    end = start + np.c_[rng.normal(size=(30, 2)), rng.uniform(-2.0, -1.0, 30)][:, None]
    first = t.first_contact(start, end)
    steps = np.linspace(0.0, 1.0, 401)
    distance = np.stack([t.proximity(start + s * (end - start)).distance for s in steps])
    touched = (distance <= 0).any(axis=0)
    assert touched.sum() >= 5 and (~touched).sum() >= 1  # both kinds of step are tested
    assert np.all(np.isinf(first[~touched]))
    at = steps[np.argmax(distance <= 0, axis=0)][touched]
    assert np.all(first[touched] <= at) and np.all(first[touched] >= at - steps[1])
    # a simplex that starts inside touches at once
    inside = np.array([[[1.0, 0.0, 0.0]]])
    assert t.first_contact(inside, inside + 1.0)[0] == 0.0


class PointSprings(so.Functional):
    """|x_v - t_v|^2 for every vertex v: each vertex pulled to its own target."""

    grade = 0

    def __init__(self, targets):
        self.targets = np.asarray(targets, dtype=float)

    def element_gradients(self, el):
        D = el.X[:, 0] - self.targets[el.ids]
        return np.einsum("nd,nd->n", D, D), 2.0 * D[:, None, :]

    def element_hessians(self, el):
        H = np.zeros((el.n, 1, 3, 1, 3))
        H[:, 0, :, 0, :] = 2.0 * np.eye(3)
        return H


def test_a_plugin_obstacle_holds_vertices_with_newton():
    # every vertex is pulled to a target inside the torus: the answer is the target's closest
    # point on the surface, which the constraint reaches exactly with Newton's barrier
    t = Torus()
    rng = np.random.default_rng(3)
    angle = rng.uniform(0, 2 * np.pi, 12)
    targets = np.c_[np.cos(angle), np.sin(angle), np.zeros(12)] * rng.uniform(0.8, 1.2, (12, 1))
    targets[:, 2] = rng.uniform(-0.2, 0.2, 12)
    start = targets.copy()
    start[:, 2] = np.where(targets[:, 2] >= 0, 0.6, -0.6)  # outside, above or below
    points = so.Mesh(start)
    problem = so.OptimizationProblem(points)
    problem.add_energy(PointSprings(targets))
    constraint = ObstacleConstraint(t)
    problem.add_constraint(constraint)
    result = so.ShapeOptimizer(problem, points).newton(60, quiet=True, etol=0.0, gtol=1e-12)
    assert result.converged
    assert np.abs(t.signed_distance(points.vertices)).max() < 1e-9
    assert np.allclose(points.vertices, t.closest_point(targets), atol=1e-8)


def test_distance_hessians_match_differences_of_the_normals():
    from shapeopt_hydrogel import ScalarPotential

    t = Torus()
    P = np.random.default_rng(5).uniform(-1.4, 1.4, size=(200, 3)) * [1, 1, 0.3]
    h = 1e-6
    fd = np.stack([(t.normal_at(P + h * e) - t.normal_at(P - h * e)) / (2 * h) for e in np.eye(3)], axis=2)
    assert np.abs(t.distance_hessian(P) - fd).max() < 1e-5
    # and a level set's, from its shape operator at the closest point
    blob = ScalarPotential(lambda x, y, z: x ** 2 + 2 * y ** 2 + 3 * z ** 2 + 0.5 * x * z - 1)
    P = np.random.default_rng(4).normal(size=(50, 3)) * 0.8
    H = blob.distance_hessian(P)
    h = 1e-6
    fd = np.stack([(blob.normal_at(P + h * e) - blob.normal_at(P - h * e)) / (2 * h) for e in np.eye(3)], axis=2)
    near_surface = np.abs(blob.signed_distance(P)) < 0.3  # away from the medial axis
    assert near_surface.sum() > 10
    assert np.abs(H[near_surface] - fd[near_surface]).max() < 1e-5


def test_the_checks_and_the_contact_analysis_ask_a_plugin_obstacle():
    from shapeopt_hydrogel.analysis import check_geometry, contact_vertices, obstacle_normals, untouched_obstacles

    t = Torus(R=1.5, r=0.3)
    ball = so.meshgen.ball(radius=1.0, h=0.4)
    assert check_geometry(ball, [t]).ok and untouched_obstacles(ball, [t]) == [repr(t)]
    # a torus whose core passes through the ball cuts it, and the gel covers its inside point
    cutting = Torus(R=0.9, r=0.3)
    report = check_geometry(ball, [cutting])
    check = report.obstacles[0]
    assert not report.ok and check.kind == "torus" and check.method == "converged"
    assert check.center_element is not None and check.faces_beyond > 0
    # the ball's vertices moved onto the torus touch it, with the torus's normals
    moved = ball.copy()
    B = moved.boundary(0)
    moved.vertices[B] = cutting.closest_point(moved.vertices[B] + [0.0, 0.0, 0.01])
    touching = contact_vertices(moved, [cutting])
    assert touching[B].all()
    assert np.allclose(obstacle_normals(moved, [cutting])[B], cutting.normal_at(moved.vertices[B]))
