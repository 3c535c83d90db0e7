"""Every built-in obstacle's geometry against brute force: signed distances and closest points
of points against dense samples of the surface, the proximity of segments and triangles against
dense lattices on them, first contacts against dense sampling of the step, distance Hessians
against differences of the normals."""

import numpy as np
import pytest
from scipy.spatial import cKDTree

from shapeopt.geometry import barycentric_lattice
from shapeopt_hydrogel import ScalarPotential
from shapeopt_hydrogel.obstacles import Beads, Ellipsoid, Plane, Sphere, Superellipsoid

RNG = np.random.default_rng(20261223)
BEAD_CENTERS = np.array([[0.6, 0.0, 0.0], [-0.5, 0.5, 0.1], [0.0, -0.6, -0.3], [0.1, 0.2, 0.8]])


def blob(x, y, z):
    """A level set no closed form knows: a tilted, lopsided ellipsoid."""
    return (x / 0.9) ** 2 + (y / 0.6) ** 2 + (z / 0.45) ** 2 + 0.3 * x * y + 0.2 * x ** 3 - 1


OBSTACLES = {
    "sphere": Sphere([0.1, 0.0, 0.2], 0.7),
    "ellipsoid": Ellipsoid([0.1, -0.2, 0.3], [0.8, 0.5, 0.3]),
    "superellipsoid": Superellipsoid([0.0, 0.1, 0.0], [0.8, 0.5, 0.6], n=4),
    "plane": Plane([0.3, -0.2, 1.0], 0.1),
    "beads": Beads(BEAD_CENTERS, 0.3),
    "level set": ScalarPotential(blob),
}


def _star_surface(f, center, n=400_000):
    """Points of the surface ``f = 0`` of a region star-shaped about ``center``, by bisection
    along random rays (independent of the obstacle's own projection)."""
    u = RNG.normal(size=(n, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    lo, hi = np.zeros(n), np.full(n, 3.0)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        outside = f(center + mid[:, None] * u) >= 0
        hi, lo = np.where(outside, mid, hi), np.where(outside, lo, mid)
    return center + hi[:, None] * u


def surface_samples(name):
    obstacle = OBSTACLES[name]
    if name == "plane":
        n = obstacle.normal / np.linalg.norm(obstacle.normal)
        a = np.cross(n, [1.0, 0.0, 0.0])
        a /= np.linalg.norm(a)
        b = np.cross(n, a)
        s, t = np.meshgrid(np.linspace(-4, 4, 700), np.linspace(-4, 4, 700))
        return obstacle.offset / np.linalg.norm(obstacle.normal) * n + s.ravel()[:, None] * a + t.ravel()[:, None] * b
    if name == "beads":
        u = RNG.normal(size=(100_000, 3))
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        return np.concatenate([c + obstacle.radius * u for c in obstacle.centers])
    center = np.array(getattr(obstacle, "center", [0.0, 0.0, 0.0]))
    return _star_surface(obstacle.values_at, center)


def near_surface_points(name, n, spread):
    """Points within about ``spread`` of the obstacle's surface, on both sides."""
    S = surface_samples(name)
    return S[RNG.integers(0, len(S), n)] + RNG.normal(size=(n, 3)) * spread


@pytest.mark.parametrize("name", list(OBSTACLES))
def test_points_are_measured_as_dense_surface_sampling_does(name):
    obstacle = OBSTACLES[name]
    P = np.concatenate([RNG.uniform(-1.3, 1.3, size=(600, 3)), near_surface_points(name, 400, 0.05)])
    near = obstacle.point_proximity(P)
    brute = cKDTree(surface_samples(name)).query(P)[0]
    assert np.all(np.abs(near.distance) <= brute + 1e-9)  # never farther than a point of the surface
    assert np.all(brute - np.abs(near.distance) < 2e-2)  # the samples' resolution
    assert np.array_equal(np.sign(near.distance), np.sign(obstacle.values_at(P)))
    # the closest point is on the surface, at that distance, and the normal is the level set's
    g = obstacle.gradient_at(near.on_obstacle)
    assert np.abs(obstacle.values_at(near.on_obstacle) / np.linalg.norm(g, axis=1)).max() < 1e-9
    assert np.allclose(np.linalg.norm(P - near.on_obstacle, axis=1), np.abs(near.distance), atol=1e-12)
    assert np.allclose(near.normal, g / np.linalg.norm(g, axis=1, keepdims=True), atol=1e-9)


@pytest.mark.parametrize("k", [1, 2])
@pytest.mark.parametrize("name", list(OBSTACLES))
def test_segments_and_triangles_are_measured_as_dense_lattices_on_them(name, k):
    obstacle = OBSTACLES[name]
    X = near_surface_points(name, 40, 0.1)[:, None] + RNG.normal(size=(40, k + 1, 3)) * 0.15
    near = obstacle.proximity(X)
    L = barycentric_lattice(k + 1, 48)
    S = np.einsum("sk,nkd->nsd", L, X)
    brute = obstacle.signed_distance(S.reshape(-1, 3)).reshape(40, -1).min(axis=1)
    size = np.linalg.norm(X[:, :, None] - X[:, None], axis=3).max(axis=(1, 2))
    assert np.all(near.distance <= brute + 1e-10)  # the least value over the simplex, attained
    assert np.all(near.distance >= brute - size / 48 - 1e-12)  # never below what the lattice allows
    assert np.all(near.lower <= brute + 1e-10)  # the bound holds
    assert np.allclose(obstacle.signed_distance(near.on_simplex, near.part), near.distance, atol=1e-12)
    assert np.allclose(np.einsum("nk,nkd->nd", near.barycentric, X), near.on_simplex)
    if obstacle.exact:
        assert np.array_equal(near.lower, near.distance)


@pytest.mark.parametrize("k", [0, 1, 2])
@pytest.mark.parametrize("name", list(OBSTACLES))
def test_first_contact_is_never_after_the_contact_and_stops_at_it(name, k):
    obstacle = OBSTACLES[name]
    start = near_surface_points(name, 30, 0.0)[:, None] + RNG.normal(size=(30, k + 1, 3)) * 0.1
    outward = obstacle.normal_at(start.mean(axis=1))
    start = start + 0.3 * outward[:, None]  # clear of the obstacle, mostly
    end = start - RNG.uniform(0.0, 0.8, (30, 1, 1)) * outward[:, None] + RNG.normal(size=(30, 1, 3)) * 0.2
    first = obstacle.first_contact(start, end)
    # brute force: the first of 401 times at which a point of a dense lattice on the simplex
    # is inside (the level set is negative there)
    L = barycentric_lattice(k + 1, 16)
    steps = np.linspace(0.0, 1.0, 401)
    inside = np.stack([obstacle.values_at(np.einsum("sk,nkd->nsd", L, start + s * (end - start)).reshape(-1, 3))
                       .reshape(30, -1).min(axis=1) < 0 for s in steps])
    touched = inside.any(axis=0)
    assert touched.any() and (~touched).any()  # both kinds of step are tested
    at = np.where(touched, steps[np.argmax(inside, axis=0)], np.inf)
    assert np.all(first <= at)  # never after a point of the simplex is inside
    # and where it stops, the simplex touches: no farther than a small fraction of the step
    hit = np.isfinite(first)
    assert hit.sum() >= touched.sum() - 1  # a contact the lattice missed is still a contact
    X = start[hit] + first[hit, None, None] * (end[hit] - start[hit])
    near = obstacle.proximity(X)
    assert np.all(near.distance <= 1e-3) and np.all((near.distance >= -1e-9) | (first[hit] == 0))
    assert np.all(np.isinf(first[~touched & ~hit]))

@pytest.mark.parametrize("name", list(OBSTACLES))
def test_distance_hessians_are_the_derivatives_of_the_normals(name):
    obstacle = OBSTACLES[name]
    P = near_surface_points(name, 100, 0.05)
    h = 1e-6
    fd = np.stack([(obstacle.normal_at(P + h * e) - obstacle.normal_at(P - h * e)) / (2 * h) for e in np.eye(3)],
                  axis=2)
    H = obstacle.distance_hessian(P)
    assert np.allclose(H, H.transpose(0, 2, 1), atol=1e-9)
    assert np.abs(H - fd).max() < 1e-4 * max(1.0, np.abs(H).max())


def test_the_ellipsoids_tightest_curvature_is_at_the_ends_of_its_longest_axis():
    e = OBSTACLES["ellipsoid"]  # radii 0.8, 0.5, 0.3: in the x-z plane x = a cos t, z = c sin t
    a, c = 0.8, 0.3
    t = np.linspace(-0.01, 0.01, 5)
    x, z = a * np.cos(t), c * np.sin(t)
    dx, dz = np.gradient(x, t), np.gradient(z, t)
    kappa = np.abs(dx * np.gradient(dz, t) - dz * np.gradient(dx, t)) / (dx * dx + dz * dz) ** 1.5
    assert e.curvature_radius == pytest.approx(1 / kappa[2], rel=1e-4)


def test_beads_answer_for_the_nearest_bead_or_the_one_asked_for():
    beads = OBSTACLES["beads"]
    P = RNG.uniform(-1, 1, size=(200, 3))
    near = beads.point_proximity(P)
    each = np.stack([Sphere(c, beads.radius).signed_distance(P) for c in beads.centers])
    assert np.allclose(near.distance, each.min(axis=0)) and np.array_equal(near.part, each.argmin(axis=0))
    assert np.allclose(beads.signed_distance(P, part=2), each[2])
    index, part = beads.near(P, 0.1)
    assert np.all(each[part, index] <= 0.1 + 1e-12)
    assert np.count_nonzero(each <= 0.1) == index.size  # every (point, bead) pair within reach
    assert beads.part_label(3) == "bead 3 (radius 0.3)" and beads.interior_points()[0].shape == (4, 3)


def test_a_level_set_whose_projection_fails_says_so():
    from shapeopt.errors import ShapeOptWarning

    nowhere = ScalarPotential(lambda x, y, z: x ** 2 + y ** 2 + z ** 2 + 1.0)  # no zero set to project onto
    with pytest.warns(ShapeOptWarning, match="closest-point projection did not converge for 1 of 1 points"):
        nowhere.signed_distance(np.array([[0.3, 0.2, 0.1]]))


@pytest.mark.parametrize("name", ["ellipsoid", "superellipsoid"])
def test_a_warm_started_simplex_finds_the_cold_answer_when_its_minimum_moved_to_another_face(name):
    """Against a convex obstacle the minimization restarted from another simplex's answer (a
    nearby step's) polishes on that face, enlarges the face where a vertex descends, and
    descends where it must: the least distance is the cold start's, its bound tight."""
    obstacle = OBSTACLES[name]
    X = near_surface_points(name, 30, 0.05)[:, None] + RNG.normal(size=(30, 3, 3)) * 0.15
    cold = obstacle.proximity(X)
    # starts at every vertex and every edge midpoint: mostly on faces that do not hold the minimum
    for start in (np.eye(3)[[0, 1, 2] * 10], np.array([[0.5, 0.5, 0.0], [0.0, 0.5, 0.5], [0.5, 0.0, 0.5]] * 10)):
        warm = obstacle.proximity(X, cold.part, start)
        assert np.allclose(warm.distance, cold.distance, atol=1e-9)
        assert np.all(warm.lower <= warm.distance + 1e-15)
        assert np.all(warm.distance - warm.lower < 1e-8)


def test_a_hinted_projection_from_inside_a_convex_region_is_never_shallower_than_the_truth():
    """A point inside a convex level set projected from a hint keeps the stationary point it
    converges to only where the point is shallow for the curvature there; whatever it keeps,
    the depth is never smaller than the closest point's (every stationary point is at least
    as far), and shallow points get the closest one."""
    obstacle = OBSTACLES["superellipsoid"]
    surface = surface_samples("superellipsoid")
    P = near_surface_points("superellipsoid", 400, 0.3)
    P = P[obstacle.values_at(P) < 0]
    exact = obstacle.signed_distance(P)  # every start, no hint
    far_hint = surface[RNG.integers(0, len(surface), P.shape[0])]  # closest points of other points
    hinted = obstacle.point_proximity(P, hint=far_hint).distance
    assert np.all(hinted <= exact + 1e-12)
    shallow = -exact < 1e-3
    near_hint = obstacle.closest_point(P[shallow]) + RNG.normal(size=(shallow.sum(), 3)) * 1e-3
    assert np.allclose(obstacle.point_proximity(P[shallow], hint=near_hint).distance, exact[shallow], atol=1e-12)
