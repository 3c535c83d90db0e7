"""Contact on the whole surface: the derivatives of a simplex's least distance, and
SurfaceContact holding every face out of small beads that vertex contact lets the gel swallow."""

import sys
from pathlib import Path

import numpy as np
import pytest

import shapeopt as so
from shapeopt.constraints import SurfaceContact
from shapeopt.testing import check_constraint

sys.path.insert(0, str(Path(__file__).parent))
from test_obstacle_protocol import Torus  # noqa: E402  (the plugin-style obstacle of the protocol tests)


def _obstacles():
    from shapeopt_hydrogel import ScalarPotential
    from shapeopt_hydrogel.obstacles import Beads, Ellipsoid, Plane, Sphere, Superellipsoid

    return {
        "sphere": Sphere([0.1, 0.0, 0.2], 0.7),
        "ellipsoid": Ellipsoid([0.1, -0.2, 0.3], [0.8, 0.5, 0.3]),
        "superellipsoid": Superellipsoid([0.0, 0.1, 0.0], [0.8, 0.5, 0.6], n=4),
        "plane": Plane([0.3, -0.2, 1.0], 0.1),
        "beads": Beads([[0.6, 0.0, 0.0], [-0.5, 0.5, 0.1], [0.0, -0.6, -0.3]], 0.3),
        "level set": ScalarPotential(lambda x, y, z: (x / 0.9) ** 2 + (y / 0.6) ** 2 + (z / 0.45) ** 2 + 0.3 * x * y - 1),
        "torus": Torus(),
    }


OBSTACLES = _obstacles()


def _near_surface_simplices(obstacle, k, n, rng):
    """Simplices near the surface (so the least distance is smooth there: no point deeper than
    half the smallest radius of curvature, where a body's inside distance has kinks)."""
    P = rng.uniform(-1.5, 1.5, size=(4 * n, 3)) * [1.0, 1.0, 0.6]
    Q = obstacle.closest_point(P)
    X = Q[:, None] + 0.03 * obstacle.normal_at(P)[:, None] + rng.normal(size=(len(P), k + 1, 3)) * 0.08
    near = obstacle.proximity(X)
    radius = obstacle.curvature_radius
    shallow = -near.distance < 0.5 * (radius if radius is not None and np.isfinite(radius) else 0.2)
    clear_rim = np.all((near.barycentric > 1e-3) | (near.barycentric == 0.0), axis=1)  # away from a change of face
    return X[shallow & clear_rim][:n]


@pytest.mark.parametrize("k", [0, 1, 2])
@pytest.mark.parametrize("name", list(OBSTACLES))
def test_the_least_distance_of_a_simplex_has_the_derivatives_of_its_differences(name, k):
    obstacle = OBSTACLES[name]
    X = _near_surface_simplices(obstacle, k, 6, np.random.default_rng(k))
    assert len(X) >= 4
    near, gradient, hessian = obstacle.proximity_derivatives(X)
    h = 1e-6
    for i in range(len(X)):  # the simplices of the test, one finite-difference stencil each
        fd_g = np.zeros((k + 1, 3))
        fd_h = np.zeros((k + 1, 3, k + 1, 3))
        for a in range(k + 1):
            for j in range(3):
                plus, minus = X[i:i + 1].copy(), X[i:i + 1].copy()
                plus[0, a, j] += h
                minus[0, a, j] -= h
                (np_, gp, _), (nm, gm, _) = (obstacle.proximity_derivatives(Y, near.part[i:i + 1]) for Y in (plus, minus))
                fd_g[a, j] = (np_.distance[0] - nm.distance[0]) / (2 * h)
                fd_h[:, :, a, j] = (gp[0] - gm[0]) / (2 * h)
        assert np.abs(fd_g - gradient[i]).max() < 1e-7
        assert np.abs(fd_h - hessian[i]).max() < 1e-5 * max(1.0, np.abs(hessian[i]).max())


def _swelling_ball(hold, **newton):
    """A ball (h 0.5) swelling threefold, its boundary held by ``hold(problem, boundary)``, its
    rotation held, solved by Newton: ``(result, gel, reference)``."""
    from shapeopt_hydrogel import Hydrogel, NetworkShear, phi0_for_swelling_ratio

    gel = so.meshgen.ball(radius=1.0, h=0.5)
    reference = gel.copy()
    network = Hydrogel.flory_rehner(reference, chi=0.499, phi_initial=phi0_for_swelling_ratio(3.0), phi_ref=0.0359465)
    problem = so.OptimizationProblem(gel)
    problem.add_energy(network)
    problem.add_energy(NetworkShear.for_gel(network))
    hold(problem, so.Selection(gel, boundary=True))
    problem.add_constraint(so.constraints.MeanRotation(reference.vertices))
    result = so.ShapeOptimizer(problem, gel).newton(200, quiet=True, etol=0.0, gtol=1e-10, **newton)
    return result, gel, reference


def _gel_among_beads(radius, contact, **newton):
    """The ball among six beads on the axes, just clear of it; returns the result, the gel,
    its reference and the beads."""
    from shapeopt_hydrogel.obstacles import Beads

    beads = Beads(np.vstack([np.eye(3), -np.eye(3)]) * (1.05 + radius), radius)

    def hold(problem, boundary):
        problem.add_constraint(beads.constraint(boundary) if contact == "vertices" else SurfaceContact(beads, boundary))

    return (*_swelling_ball(hold, **newton), beads)


def test_surface_contact_holds_beads_smaller_than_the_faces():
    # held at its vertices the same gel cannot be held at all (its solve's own check finds
    # faces cut deep into the beads and says it did not converge): the example of
    # docs/optimization.md ("Contact on the whole surface") asserts that half
    from shapeopt_hydrogel.analysis import check_geometry

    R = 0.15  # smaller than the gel's faces: the beads slip between the vertices
    held, gel, reference, beads = _gel_among_beads(R, "surface")
    assert held.converged and held.relative_force < 1e-10
    assert held.geometry.ok and held.geometry.obstacles[0].held == "surface"
    report = check_geometry(gel, [beads], reference=reference)
    assert not report.centers_inside
    deepest = max(c.depth for c in report.obstacles if c.depth is not None)
    assert deepest <= 1e-6 * R  # no point of any face inside a bead
    confined = so.Volume().total(gel) / so.Volume().total(reference)
    assert 2.4 < confined < 2.9  # held back by the beads
    # an independent check: a narrower barrier schedule finds the same equilibrium
    again, gel2, _, _ = _gel_among_beads(R, "surface", contact_gap=1e-5 * R)
    assert again.converged and again.energy == pytest.approx(held.energy, abs=1e-10)
    assert np.abs(gel2.vertices - gel.vertices).max() < 1e-6


def test_the_barrier_is_softened_until_the_contacts_are_as_near_as_a_curved_obstacle_asks(caplog):
    # a flat face tilting on a curved obstacle digs in to second order: the active set takes
    # over only once the barrier's contacts are within 1e-5 of the bead's size; against a
    # plane a face's least distance is a vertex's, and the barrier's own contacts will do
    import logging

    from shapeopt.constraints.surface import CONTACT_DISTANCE
    from shapeopt_hydrogel.obstacles import Beads, Plane

    gel = so.meshgen.ball(radius=1.0, h=0.6)
    assert SurfaceContact(Beads([[0.0, 0.0, 1.5]], 0.4)).contact_distance == pytest.approx(CONTACT_DISTANCE * 0.4)
    assert SurfaceContact(Plane([0.0, 0.0, 1.0], -1.0), so.Selection(gel, boundary=True)).contact_distance is None
    with caplog.at_level(logging.INFO, logger="shapeopt.optimize"):
        result, _, _, _ = _gel_among_beads(0.15, "surface")
    phases = [r.getMessage() for r in caplog.records if r.getMessage().startswith("newton: barrier")]
    # the range stays at 0.1; the stiffness falls tenfold per phase: 0.5 * 0.1 / 1.5e-6 -> 5 softenings
    assert len(phases) == 6 and all("gap 0.1 " in m for m in phases)
    assert result.converged and result.relative_force < 1e-10


@pytest.mark.benchmark
def test_a_gel_swelling_in_a_cage_of_generic_level_sets_holds_its_whole_surface_out():
    """The framework alone, as a user writes it: six spheres given as generic level sets
    (declared convex), a gel ball swelling threefold between them, Newton with the whole
    surface held: ``benchmarks/bench_contact_geometry.py``'s level-set cage, checked."""
    from shapeopt.geometry import check_geometry
    from shapeopt_hydrogel import ScalarPotential

    r = 0.2
    centres = 1.25 * np.vstack([np.eye(3), -np.eye(3)])  # on the axes: a cage the gel cannot slide out of
    spheres = [ScalarPotential(lambda x, y, z, c=c: ((x - c[0]) ** 2 + (y - c[1]) ** 2 + (z - c[2]) ** 2) / r ** 2 - 1,
                               convex=True) for c in centres]

    def hold(problem, boundary):
        for sphere in spheres:
            problem.add_constraint(SurfaceContact(sphere, boundary))

    result, gel, reference = _swelling_ball(hold)
    assert result.converged and result.relative_force < 1e-10
    report = check_geometry(gel, spheres, held="surface")
    assert report.ok and not report.centers_inside
    assert max(c.depth for c in report.obstacles) <= 1e-6 * r  # no point of any face inside a sphere
    # an independent check: the same spheres as closed forms measure the same faces alike,
    # and the faces in contact touch them
    from shapeopt_hydrogel.obstacles import Beads

    beads = Beads(centres, r)
    faces = gel.vertices[gel.cells(2)[gel.boundary(2)]]
    exact = beads.proximity(faces)
    near = exact.distance < 0.05
    for i, sphere in enumerate(spheres):
        mine = near & (exact.part == i)
        assert mine.any()  # every sphere holds the gel back
        measured = sphere.proximity(faces[mine]).distance
        assert np.abs(measured - exact.distance[mine]).max() < 1e-9
        assert -1e-6 * r < exact.distance[mine].min() < 1e-4 * r  # touching, not inside
    swelling = so.Volume().total(gel) / so.Volume().total(reference)
    assert 2.3 < swelling < 2.8  # free, r_sw = 3; the cage holds it back


def test_the_surface_contact_keeps_the_constraint_contract():
    from shapeopt_hydrogel.obstacles import Beads

    gel = so.testing.random_perturbation(so.meshgen.ball(radius=1.0, h=0.6), 0.05, seed=1)
    beads = Beads([[0.0, 0.0, 1.5], [1.3, 0.5, 0.0]], 0.35)  # just clear of the gel: every row holds
    check_constraint(SurfaceContact(beads, so.Selection(gel, boundary=True)), gel, n_coords=40)


def _tetrahedron_on_a_sphere(gap):
    """A tetrahedron whose face z = 0 touches a large sphere under it at an interior point,
    ``gap`` away: that face, its three edges and its three vertices are all within 0.02 of the
    sphere; every other feature's least distance is on its rim (a void row)."""
    from shapeopt_hydrogel.obstacles import Sphere

    tet = so.Mesh([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], [[0, 1, 2, 3]])
    radius = 50.0
    contact = SurfaceContact(Sphere([0.3, 0.25, -radius - gap], radius), so.Selection(tet, boundary=True))
    problem = so.OptimizationProblem(tet)
    problem.add_constraint(contact)
    return contact, so.ShapeOptimizer(problem, tet).target


def test_a_face_touching_at_an_interior_point_is_moved_onto_its_bound_not_its_edges_and_vertices():
    # the face touches; its edges and vertices are near only because they are near the face:
    # moved onto their bounds with it they would ask a flat face to touch a sphere at seven
    # points, which only a face squeezed to a point does
    from types import SimpleNamespace

    from shapeopt.optimize.contact import BarrierContact

    contact, target = _tetrahedron_on_a_sphere(1e-5)
    x = target.get()
    rows = target.constraint_rows(x)
    near = rows.residual < 0.02
    assert near.sum() == 7  # the face z = 0, its edges and its vertices
    snapped = contact.snappable(near)
    face = [i for i in np.flatnonzero(near) if rows.jacobian[i].nnz == 9]  # a face row: three vertices
    assert np.flatnonzero(snapped).tolist() == face

    settings = SimpleNamespace(ctol=1e-12, maxconstraintsteps=20)
    x1 = BarrierContact._contacts_on_bounds(target, settings, x, 0.02)
    assert x1 is not None
    moved = target.constraint_rows(x1).residual
    assert abs(moved[face[0]]) <= 1e-12 and np.all(moved[near] >= -1e-12)
    assert np.abs(x1 - x).max() <= 2e-5  # a move of about the gap closed

    contact.snappable = lambda near: near  # every near row a contact of its own
    every = BarrierContact._contacts_on_bounds(target, settings, x, 0.02)
    assert every is None or np.abs(every - x).max() > 0.1  # no small move: the face is squeezed to a point


def test_a_surfaces_vertices_near_an_obstacle_with_no_face_or_edge_near_are_its_contacts():
    from shapeopt_hydrogel.obstacles import Beads

    gel = so.meshgen.ball(radius=1.0, h=0.6)
    contact = SurfaceContact(Beads([[0.0, 0.0, 1.5]], 0.4), so.Selection(gel, boundary=True))
    n_vertices = len(gel.boundary(0))
    problem = so.OptimizationProblem(gel)
    problem.add_constraint(contact)
    target = so.ShapeOptimizer(problem, gel).target
    rows = target.constraint_rows(target.get())
    assert rows.m == n_vertices + len(gel.boundary(1)) + len(gel.boundary(2))  # one part: a row per feature
    vertices_only = np.zeros(rows.m, dtype=bool)
    vertices_only[:n_vertices] = True
    assert np.array_equal(contact.snappable(vertices_only), vertices_only)
    everything = np.ones(rows.m, dtype=bool)
    assert not contact.snappable(everything)[:n_vertices].any()  # every vertex is on a face


def test_a_face_through_an_obstacle_is_pulled_out_by_a_small_move_its_edges_and_vertices_following():
    # the face is 1e-2 through a sphere, its edges and vertices through it too, less deep:
    # the reprojection holds the face alone, and the others come out with it (held with it,
    # the seven rows ask a flat face to meet the sphere at seven points)
    from shapeopt.constraints.projection import reproject

    contact, target = _tetrahedron_on_a_sphere(-1e-2)
    x = target.get()
    rows = target.constraint_rows(x)
    assert (rows.residual < 0).sum() == 7 and rows.residual.min() == pytest.approx(-1e-2, rel=1e-6)
    x1, rows1, violation, steps = reproject(x, target.constraint_rows, target.free, 1e-12, 20, warn=False)
    assert violation <= 1e-12 and np.all(rows1.residual >= -1e-12)
    assert np.abs(x1 - x).max() <= 2e-2  # a move of the depth's order (the face tilts back out)


def test_the_barrier_against_a_plane_is_its_vertices_distances_the_faces_least_ones():
    # a face's least distance to a plane is its lowest vertex's: the barrier holds the
    # vertices, smooth where the faces' minimum has a kink (a face lying flat on a wall made
    # the supersphere-and-wall scene stall in its barrier phase on the whole surface)
    from shapeopt_hydrogel.obstacles import Plane

    gel = so.testing.random_perturbation(so.meshgen.ball(radius=1.0, h=0.6), 0.05, seed=2)
    plane = Plane([0.2, -0.1, 1.0], -1.2)
    contact = SurfaceContact(plane, so.Selection(gel, boundary=True))
    problem = so.OptimizationProblem(gel)
    problem.add_constraint(contact)
    target = so.ShapeOptimizer(problem, gel).target
    state = target.state(target.get())
    barrier_rows = contact.barrier(0.1, 1.0).constraint.rows(state, target.layout)
    boundary = np.asarray(gel.boundary(0))
    assert np.allclose(barrier_rows.residual, plane.signed_distance(gel.vertices[boundary]), atol=1e-14)
    faces = gel.cells(2)[np.asarray(gel.boundary(2))]
    least = plane.proximity(gel.vertices[faces], np.zeros(len(faces), dtype=np.int64)).distance
    at_vertex = dict(zip(boundary.tolist(), barrier_rows.residual))
    assert np.allclose(least, [min(at_vertex[v] for v in face) for face in faces], atol=1e-14)
