"""check_geometry: boundary faces (not only vertices) against beads, spheres, planes and
ellipsoids; obstacle centres inside the gel; inverted and degenerate elements.

Every expected number comes from geometry computed by hand or independently of the module
(brute-force sampling, the ball's own vertices)."""

import json

import numpy as np
import pytest

import shapeopt as so
from shapeopt.errors import MeshError, ParameterError, ShapeOptError
from shapeopt_hydrogel.analysis import (
    GeometryError,
    GeometryReport,
    check_geometry,
    chord_error,
    circumradii,
    closest_points,
)
from shapeopt_hydrogel.obstacles import Beads, Ellipsoid, Plane, Sphere, Superellipsoid

# the unit right tetrahedron; its face z = 0 is the right triangle with legs 1 (circumradius
# sqrt(2)/2, half its hypotenuse), much larger than the small beads below
CORNER = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])


def corner_tet():
    return so.Mesh(CORNER, np.array([[0, 1, 2, 3]]))


def face_id(mesh, vertex_ids):
    """Id (into mesh.cells(2)) of the face with these vertices."""
    return int(np.flatnonzero((np.sort(mesh.cells(2), axis=1) == sorted(vertex_ids)).all(axis=1))[0])


@pytest.fixture(scope="module")
def ball():
    return so.meshgen.ball(1.0, h=0.3)


def max_chord_error_of(mesh):
    """How far the ball's flat faces reach inside the unit sphere: the chord error of the
    largest boundary face (its vertices lie on the sphere)."""
    F = mesh.cells(2)[mesh.boundary(2)]
    return float(chord_error(1.0, circumradii(mesh.vertices[F])).max())


def directions(n, seed=0):
    d = np.random.default_rng(seed).normal(size=(n, 3))
    return d / np.linalg.norm(d, axis=1, keepdims=True)


# ---------------------------------------------------------------------------------------
# chord errors (the closest-point kernels are tested in tests/geometry)
# ---------------------------------------------------------------------------------------
def test_no_face_with_every_vertex_outside_a_larger_sphere_dips_past_its_chord_error():
    # the tolerance is the sharp bound of what vertex constraints allow: random triangles
    # and spheres through their nearest vertex (so every vertex is on or outside the sphere)
    rng = np.random.default_rng(1)
    X = rng.normal(size=(20000, 3, 3))
    c = 1.5 * rng.normal(size=(20000, 3))
    R = np.linalg.norm(X - c[:, None], axis=2).min(axis=1)
    depth = R - np.linalg.norm(closest_points(c, X) - c, axis=1)
    rho = circumradii(X)
    small = rho < R
    bound = chord_error(R[small], rho[small])
    assert np.all(depth[small] <= bound * (1 + 1e-9) + 1e-12)
    assert (depth[small] / bound).max() > 0.98  # ... and it is reached


# ---------------------------------------------------------------------------------------
# spheres and beads on a ball
# ---------------------------------------------------------------------------------------
def test_beads_tangent_from_outside_pass(ball):
    R = 0.3
    beads = Beads(directions(12) * (1.0 + R), R)
    report = check_geometry(ball, [beads])
    assert report.ok and report.problems == [] and report.faces_beyond == 0
    assert len(report.obstacles) == 12 and not report.centers_inside
    depth = np.array([c.depth for c in report.obstacles])
    # the faces lie inside the unit sphere, never outside: a clearance below the chord error
    assert np.all(depth <= 1e-12) and np.all(depth >= -max_chord_error_of(ball) - 1e-12)
    assert report.raise_if_failed() is report


def test_a_bead_moved_in_by_d_reports_d_to_within_the_chord_error(ball):
    R, d = 0.3, 0.08
    direction = directions(1, seed=4)[0]
    report = check_geometry(ball, [Sphere(direction * (1.0 + R - d), R)])
    check = report.obstacles[0]
    assert not report.ok and check.kind == "sphere" and check.method == "exact"
    # the bead enters the unit sphere by d; the faces sit inside it by up to the chord error
    assert d - max_chord_error_of(ball) - 1e-12 <= check.depth <= d + 1e-12
    assert check.faces_beyond > 0 and check.vertices_inside > 0  # the vertex constraint failed too
    assert check.tolerance < check.depth
    assert abs(np.linalg.norm(np.asarray(check.point) - direction * (1 + R - d)) - (R - check.depth)) < 1e-12
    assert "obstacle 0 (Sphere" in report.problems[0] and "check that the run converged" in report.problems[0]


def test_a_bead_centre_inside_the_ball_is_reported(ball):
    c = np.array([0.1, -0.2, 0.4])
    report = check_geometry(ball, [Beads([[0.0, 0.0, 1.3], c], 0.1)])
    assert not report.ok
    (inside,) = report.centers_inside
    assert inside.bead == 1 and inside.obstacle == 0 and np.allclose(inside.center, c)
    # the element named contains the centre: its four sub-tetrahedra fill it exactly
    X = ball.vertices[ball.cells(3)[inside.element]]
    parts = [X.copy() for _ in range(4)]
    for i in range(4):
        parts[i][i] = c
    volume = lambda Y: abs(np.linalg.det(Y[1:] - Y[0])) / 6  # noqa: E731
    assert abs(sum(volume(p) for p in parts) - volume(X)) < 1e-12
    # the gel covers the bead R + (distance from its centre to the boundary) deep; the
    # boundary lies inside the unit sphere by at most the chord error
    check = report.obstacles[1]
    assert check.center_element == inside.element
    to_sphere = 1.0 - np.linalg.norm(c)
    assert 0.1 + to_sphere - max_chord_error_of(ball) - 1e-12 <= check.depth <= 0.1 + to_sphere + 1e-12
    assert check.faces_beyond == 0  # no face comes near it: only the centre test sees it
    (problem,) = report.problems
    assert problem.startswith(f"bead 1 (radius 0.1): its centre (0.1, -0.2, 0.4) is inside the gel (element "
                              f"{inside.element}), which covers it {check.depth:.3g} deep")
    assert "start with every bead outside the gel" in problem


def test_a_covered_bead_fails_although_its_faces_are_within_tolerance():
    # what a coarse confined run leaves (40 beads of radius 0.3 on a surface of edge 0.2,
    # swelling 3x, measured a swelling suppression of -23 %): the gel has grown over the
    # bead; its outer face cuts only 0.02 into it, within the chord-error tolerance, and no
    # vertex is inside it, but its centre is 0.28 inside the boundary
    ball = so.meshgen.ball(1.0, h=0.3, surface_h=0.3)
    F = ball.cells(2)[ball.boundary(2)]
    X = ball.vertices[F]
    face = int(np.argmin(circumradii(X) / np.linalg.norm(np.cross(X[:, 1] - X[:, 0], X[:, 2] - X[:, 0]), axis=1)))
    a, b, c = X[face]
    normal = np.cross(b - a, c - a)
    normal /= np.linalg.norm(normal) * np.sign(normal @ a)  # outward
    R = 0.3
    beads = Beads([(a + b + c) / 3 - 0.28 * normal], R)
    assert np.all(beads.values_at(ball.vertices[ball.boundary(0)]) > 0)
    report = check_geometry(ball, [beads])
    check = report.obstacles[0]
    assert check.faces_beyond == 0 and check.vertices_inside == 0 and check.oversized_faces == 0
    assert check.center_element is not None and not check.ok and not report.ok
    assert abs(check.depth - (R + 0.28)) < 1e-12  # its own face is the nearest: 0.28 from the centre


# ---------------------------------------------------------------------------------------
# a bead between the vertices of a face (built by hand)
# ---------------------------------------------------------------------------------------
def test_a_bead_between_the_vertices_of_a_face_is_caught():
    mesh = corner_tet()
    R = 0.1
    bead = Beads([[0.25, 0.25, -0.05]], R)
    assert np.all(bead.values_at(mesh.vertices) > 0)  # every vertex is outside the bead
    report = check_geometry(mesh, [bead])
    check = report.obstacles[0]
    # the face z = 0 passes 0.05 from the centre, at its foot (0.25, 0.25, 0)
    assert abs(check.depth - (R - 0.05)) < 1e-15
    assert np.allclose(check.point, [0.25, 0.25, 0.0], atol=1e-15)
    assert check.face == face_id(mesh, [0, 1, 2])
    assert check.faces_beyond == 1 and check.faces_between == 1 and check.vertices_inside == 0
    # the face (circumradius sqrt(2)/2) is larger than the bead: no chord-error allowance
    assert check.tolerance == pytest.approx(1e-9 * R)
    assert check.oversized_faces == 1 and check.largest_contact_face == pytest.approx(np.sqrt(0.5))
    (problem,) = report.problems
    assert problem.startswith("bead 0 (radius 0.1): 1 boundary face cuts 0.05 into it")
    assert "the contact is not resolved" in problem and "--surface-mesh-size" in problem


def test_a_bead_under_an_edge_is_measured_from_the_edge():
    mesh = corner_tet()
    R = 0.1
    # closest to the edge (0,0,0)-(1,0,0) at (0.5, 0, 0): distance sqrt(0.05^2 + 0.05^2)
    report = check_geometry(mesh, Beads([[0.5, -0.05, -0.05]], R))
    check = report.obstacles[0]
    assert abs(check.depth - (R - np.sqrt(0.005))) < 1e-15
    assert np.allclose(check.point, [0.5, 0.0, 0.0], atol=1e-15)
    assert check.faces_beyond == 2  # both faces of that edge, z = 0 and y = 0
    assert report.faces_beyond == 2


def test_a_small_bead_swallowed_by_a_coarse_surface():
    # the failure that motivates the check: a bead smaller than the faces, centred on a
    # face of a coarse ball, every vertex outside it
    ball = so.meshgen.ball(1.0, h=0.6, surface_h=0.6)
    F = ball.cells(2)[ball.boundary(2)]
    centre = ball.vertices[F[0]].mean(axis=0)
    beads = Beads(centre[None, :] * 0.99, 0.1)
    assert np.all(beads.values_at(ball.vertices) > 0)
    report = check_geometry(ball, [beads])
    assert [c.bead for c in report.centers_inside] == [0]
    check = report.obstacles[0]
    assert check.depth > 0.09 and check.oversized_faces >= 1 and check.vertices_inside == 0


# ---------------------------------------------------------------------------------------
# the tolerance: a triangle inscribed in a sphere
# ---------------------------------------------------------------------------------------
def inscribed(R=0.5, rho=0.3, lift=0.0):
    """A tetrahedron whose face z = 0 is an equilateral triangle of circumradius rho, with
    its vertices on a sphere of radius R centred below it (moved up by ``lift``)."""
    t = 2 * np.pi * np.arange(3) / 3
    V = np.vstack([np.c_[rho * np.cos(t), rho * np.sin(t), np.zeros(3)], [0.0, 0.0, 1.0]])
    mesh = so.Mesh(V, np.array([[0, 1, 2, 3]]))
    s = np.sqrt(R * R - rho * rho)
    return mesh, Sphere([0.0, 0.0, -s + lift], R), face_id(mesh, [0, 1, 2]), R - s


def test_a_face_inscribed_in_a_sphere_dips_by_exactly_its_chord_error_and_passes():
    mesh, sphere, face, chord = inscribed()
    assert chord == pytest.approx(0.5 - 0.4)  # a 0.3-0.4-0.5 triangle
    assert circumradii(mesh.vertices[mesh.cells(2)[[face]]])[0] == pytest.approx(0.3, abs=1e-15)
    report = check_geometry(mesh, [sphere], boundary=[face])
    check = report.obstacles[0]
    assert abs(check.depth - chord) < 1e-15
    assert check.tolerance == pytest.approx(1.05 * chord + 1e-9 * 0.5, rel=1e-12)
    assert report.ok and report.faces_checked == 1


def test_the_tolerance_allows_five_percent_over_the_chord_error():
    _, _, _, chord = inscribed()
    for lift, ok in ((0.04 * chord, True), (0.06 * chord, False)):
        mesh, sphere, face, _ = inscribed(lift=lift)
        report = check_geometry(mesh, [sphere], boundary=[face])
        assert report.ok is ok
        assert abs(report.obstacles[0].depth - (chord + lift)) < 1e-14


def test_a_boundary_selection_restricts_the_faces():
    mesh, sphere, face, _ = inscribed()
    # the side faces pass over the sphere's cap too, deeper than their own chord error
    everything = check_geometry(mesh, [sphere])
    assert everything.faces_checked == 4
    below = so.Selection(mesh, lambda x: x[:, 2] < 0.5, boundary=True)
    assert check_geometry(mesh, [sphere], boundary=below).faces_checked == 1


# ---------------------------------------------------------------------------------------
# planes and ellipsoids
# ---------------------------------------------------------------------------------------
def test_a_plane_touching_the_ball_passes_and_one_cutting_it_reports_its_vertices(ball):
    assert check_geometry(ball, [Plane((1, 0, 0), -1.0)]).ok
    expected = -0.9 - ball.vertices[:, 0].min()  # how far the leftmost vertex is behind x = -0.9
    for plane in (Plane((1, 0, 0), -0.9), Plane((2, 0, 0), -1.8)):  # the normal need not be a unit vector
        report = check_geometry(ball, [plane])
        check = report.obstacles[0]
        assert check.kind == "plane" and check.method == "exact"
        assert abs(check.depth - expected) < 1e-15
        assert check.vertices_inside == int(np.sum(ball.vertices[:, 0] < -0.9))
        assert not report.ok and "behind it" in report.problems[0]
        assert check.point[0] == ball.vertices[:, 0].min()


def test_an_ellipsoid_over_a_face_is_measured_to_convergence():
    # radii (0.2, 0.1, 0.05) centred 0.02 below the face z = 0: the face's deepest point is
    # the foot (0.3, 0.3, 0) of the smallest axis, 0.05 - 0.02 below the ellipsoid's top
    mesh = corner_tet()
    ellipsoid = Ellipsoid([0.3, 0.3, -0.02], [0.2, 0.1, 0.05])
    assert np.all(ellipsoid.values_at(mesh.vertices) > 0)
    check = check_geometry(mesh, [ellipsoid]).obstacles[0]
    # the chord error is measured with the tightest curvature, c^2 / a at the ends of the longest axis
    assert check.kind == "ellipsoid" and check.method == "converged" and check.radius == 0.05 ** 2 / 0.2
    assert abs(check.depth - 0.03) < 1e-12
    assert np.allclose(check.point, [0.3, 0.3, 0.0], atol=1e-6)
    assert abs(-ellipsoid.signed_distance(np.array([check.point]))[0] - check.depth) < 1e-15


def test_an_ellipsoid_against_the_ball_agrees_with_dense_sampling(ball):
    ellipsoid = Ellipsoid([1.25, 0.1, 0.0], [0.4, 0.25, 0.3])
    report = check_geometry(ball, [ellipsoid])
    check = report.obstacles[0]
    F = ball.cells(2)[ball.boundary(2)]
    u = np.linspace(0.0, 1.0, 31)
    U, V = np.meshgrid(u, u)
    keep = U + V <= 1
    B = np.c_[1 - U[keep] - V[keep], U[keep], V[keep]]
    S = np.einsum("sk,nkd->nsd", B, ball.vertices[F]).reshape(-1, 3)
    sampled = -ellipsoid.signed_distance(S).min()
    assert sampled <= check.depth + 1e-12 and check.depth - sampled < 2e-3
    assert not report.ok and "from the chord error with its smallest radius of curvature 0.156" in report.problems[0]
    # moved out until tangent to the unit sphere at (1, 0, 0) it passes
    assert check_geometry(ball, [Ellipsoid([1.4, 0.0, 0.0], [0.4, 0.25, 0.3])]).ok


def test_a_superellipsoid_is_measured_to_convergence():
    mesh = corner_tet()
    box = Superellipsoid([0.3, 0.3, -0.02], [0.2, 0.1, 0.05], n=4)
    check = check_geometry(mesh, [box]).obstacles[0]
    assert check.kind == "superellipsoid" and check.method == "converged"
    # the face's deepest point is the foot of the smallest axis, 0.05 - 0.02 below the top
    assert abs(check.depth - 0.03) < 1e-12


# ---------------------------------------------------------------------------------------
# elements
# ---------------------------------------------------------------------------------------
def test_a_flipped_tetrahedron_is_reported_against_its_reference():
    ref = corner_tet()
    flipped = ref.with_vertices(np.vstack([CORNER[:3], [0.0, 0.0, -1.0]]))
    report = check_geometry(flipped, [], reference=ref)
    assert report.inverted.tolist() == [0] and report.degenerate.tolist() == []
    assert report.problems == ["1 element is inverted relative to the reference (id 0): the state is not a "
                               "deformation of the reference gel and must not be used as a result"]
    assert check_geometry(flipped, []).inverted is None  # no reference: not checked
    assert check_geometry(ref, [], reference=ref).ok


def test_a_collapsed_tetrahedron_is_degenerate_not_inverted():
    ref = corner_tet()
    flat = ref.with_vertices(np.vstack([CORNER[:3], [0.2, 0.2, 0.0]]))
    report = check_geometry(flat, [], reference=ref)
    assert report.degenerate.tolist() == [0] and report.inverted.tolist() == []
    assert "zero volume" in report.problems[0]


def test_a_reference_with_other_elements_is_refused(ball):
    with pytest.raises(MeshError, match="does not have the body's elements"):
        check_geometry(ball, [], reference=corner_tet())


# ---------------------------------------------------------------------------------------
# 2D
# ---------------------------------------------------------------------------------------
def test_a_disk_between_the_vertices_of_a_boundary_edge():
    mesh = so.Mesh([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]], np.array([[0, 1, 2]]))
    report = check_geometry(mesh, [Beads([[0.4, -0.03]], 0.1), Sphere([2.0, 2.0], 0.5)])
    bead, sphere = report.obstacles
    assert abs(bead.depth - 0.07) < 1e-15 and np.allclose(bead.point, [0.4, 0.0])
    assert bead.faces_between == 1 and bead.oversized_faces == 1  # the edge (half-length 0.5) is larger
    assert sphere.depth is None or sphere.depth < 0
    assert not report.ok and report.centers_inside == []
    disk = so.meshgen.ball(1.0, h=0.2, dim=2)
    assert check_geometry(disk, [Sphere([0.0, 1.3], 0.3)]).ok
    assert [c.bead for c in check_geometry(disk, [], bead_centers=[[0.0, 0.5], [3.0, 0.0]]).centers_inside] == [0]


# ---------------------------------------------------------------------------------------
# the report and its error
# ---------------------------------------------------------------------------------------
def test_raise_if_failed_names_the_bead():
    mesh = corner_tet()
    beads = Beads([[2.0, 2.0, 2.0], [5.0, 5.0, 5.0], [0.25, 0.25, -0.05]], 0.1)
    report = check_geometry(mesh, [beads])
    with pytest.raises(GeometryError) as err:
        report.raise_if_failed()
    assert isinstance(err.value, ShapeOptError)
    assert "bead 2 (radius 0.1)" in str(err.value) and "bead 0" not in str(err.value)
    assert str(err.value).startswith("the gel's geometry fails 1 check:")
    assert err.value.report is report and err.value.problems == report.problems


def test_as_dict_is_json_ready(ball):
    report = check_geometry(ball, [Beads([[0.0, 0.0, 0.2], [0.0, 0.0, 1.25], [3.0, 0.0, 0.0]], 0.3),
                                   Plane((0, 0, 1), -0.95), Ellipsoid([1.3, 0, 0], [0.4, 0.3, 0.3])],
                            reference=ball)
    d = json.loads(json.dumps(report.as_dict()))
    assert d["ok"] is False and d["problems"] == report.problems
    assert [o["label"] for o in d["obstacles"]][:2] == ["bead 0 (radius 0.3)", "bead 1 (radius 0.3)"]
    assert d["obstacles"][2]["depth"] is None  # bead 2 is far from the gel
    assert d["centers_inside"][0]["bead"] == 0 and d["inverted"] == [] and d["degenerate"] == []
    assert isinstance(report, GeometryReport) and "FAILS" in str(report)


def test_bead_arrays_are_checked_once(ball):
    centres, R = [[0.0, 0.0, 1.25]], 0.3
    as_arrays = check_geometry(ball, [], bead_centers=centres, bead_radius=R)
    both = check_geometry(ball, [Beads(centres, R)], bead_centers=centres, bead_radius=R)
    assert len(as_arrays.obstacles) == len(both.obstacles) == 1
    assert as_arrays.obstacles[0].obstacle is None and both.obstacles[0].obstacle == 0
    assert as_arrays.obstacles[0].depth == both.obstacles[0].depth


def test_bad_input_says_what_is_wrong(ball):
    with pytest.raises(ParameterError, match="asks each obstacle for its geometry"):
        check_geometry(ball, [object()])
    with pytest.raises(ParameterError, match="2-dimensional"):
        check_geometry(ball, [Sphere([0.0, 0.0], 1.0)])
    with pytest.raises(ParameterError, match="bead_radius needs bead_centers"):
        check_geometry(ball, [], bead_radius=0.3)
    with pytest.raises(MeshError, match="volume mesh"):
        check_geometry(so.Mesh(CORNER, np.array([[0, 1], [1, 2]])), [])  # a curve in space bounds nothing


def test_a_superellipsoids_tolerance_uses_its_tightest_curvature():
    # |x|^n + |y|^n = a^n: the curvature (n - 1) / (sqrt 2 t) at x = y = t = a 2^(-1/n),
    # measured here by finite differences of the curve's tangent angle
    a, n = 0.5, 4.0
    assert Superellipsoid([0, 0, 0], a, n=2).curvature_radius == a
    s = np.linspace(-0.02, 0.02, 5) + np.pi / 4  # parameter around the diagonal
    x = a * np.sign(np.cos(s)) * np.abs(np.cos(s)) ** (2 / n)
    y = a * np.sign(np.sin(s)) * np.abs(np.sin(s)) ** (2 / n)
    dx, dy = np.gradient(x, s), np.gradient(y, s)
    ddx, ddy = np.gradient(dx, s), np.gradient(dy, s)
    kappa = np.abs(dx * ddy - dy * ddx) / (dx * dx + dy * dy) ** 1.5
    assert Superellipsoid([0, 0, 0], a, n=n).curvature_radius == pytest.approx(1 / kappa[2], rel=1e-3)
