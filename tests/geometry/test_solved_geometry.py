"""The geometric check after every solve, for any problem with obstacles (not only the
hydrogel study's), and the surface kept from passing through itself."""

import numpy as np
import pytest

import shapeopt as so
from shapeopt.constraints import SelfContact
from shapeopt.geometry import check_geometry
from shapeopt_hydrogel import ScalarPotential
from shapeopt_hydrogel.obstacles import Sphere


def _sphere_potential(center, radius):
    c = np.asarray(center, dtype=float)
    return ScalarPotential(lambda x, y, z: ((x - c[0]) ** 2 + (y - c[1]) ** 2 + (z - c[2]) ** 2) / radius ** 2 - 1)


def test_a_level_set_the_body_has_swallowed_is_found_without_any_point_it_knows_inside():
    # a generic level set knows no inside point of its own: the check walks into it from
    # where it comes closest to the body, and finds that point inside the body
    ball = so.meshgen.ball(1.0, h=0.4)
    inside = _sphere_potential([0.3, 0.0, 0.0], 0.2)  # wholly inside the ball, every boundary vertex outside it
    report = check_geometry(ball, [inside])
    assert not report.ok and len(report.centers_inside) == 1
    check = report.obstacles[0]
    assert check.witness == "point" and check.center_element is not None
    assert np.linalg.norm(np.array(check.center) - [0.3, 0.0, 0.0]) < 0.2  # deep inside the sphere
    assert "a point inside it" in report.problems[0]
    # one touching the ball from outside is not covered
    beside = _sphere_potential([1.2, 0.0, 0.0], 0.2)
    assert check_geometry(ball, [beside]).ok


def test_every_solve_with_obstacles_is_checked_and_a_failed_check_is_not_converged():
    # the README's way: a gel ball and hard spheres as one-sided level-set constraints,
    # spheres smaller than its faces; held at the vertices, the gel closes over them
    from shapeopt_hydrogel import Hydrogel, NetworkShear, phi0_for_swelling_ratio

    gel = so.meshgen.ball(1.0, h=0.5)
    reference = gel.copy()
    network = Hydrogel.flory_rehner(reference, chi=0.499, phi_initial=phi0_for_swelling_ratio(3.0), phi_ref=0.0359465)
    problem = so.OptimizationProblem(gel)
    problem.add_energy(network)
    problem.add_energy(NetworkShear.for_gel(network))
    boundary = so.Selection(gel, boundary=True)
    for center in ([1.2, 0.0, 0.0], [-1.2, 0.0, 0.0]):
        problem.add_local_constraint(_sphere_potential(center, 0.15), selection=boundary, onesided=True)
    problem.add_constraint(so.constraints.MeanRotation(reference.vertices))
    with pytest.warns(so.ShapeOptWarning, match="not known to be convex"):
        result = so.ShapeOptimizer(problem, gel).newton(100, quiet=True, etol=0.0, gtol=1e-10)
    assert result.geometry is not None and not result.geometry.ok
    assert not result.converged and result.criterion == "geometry"
    assert "constraint 0 (ScalarPotential" in result.message
    # the same check can be switched off (a Morpho-style loop checks once, at its end)
    again = so.ShapeOptimizer(problem, gel).newton(1, quiet=True, check_geometry=False)
    assert again.geometry is None


def test_a_problem_without_obstacles_has_no_check():
    loop = so.Mesh(np.c_[np.cos(np.linspace(0, 2 * np.pi, 13)[:-1]), np.sin(np.linspace(0, 2 * np.pi, 13)[:-1])],
                   [[i, (i + 1) % 12] for i in range(12)])
    problem = so.OptimizationProblem(loop)
    problem.add_energy(so.Length())
    problem.add_constraint(so.AreaEnclosed())
    result = so.ShapeOptimizer(problem, loop).newton(20, quiet=True)
    assert result.converged and result.geometry is None


def test_a_surface_mesh_is_checked_by_its_own_elements():
    # a membrane (triangles in space) held above a sphere: its elements are its faces, and it
    # encloses nothing
    sphere = Sphere([0.0, 0.0, 0.0], 0.5)
    sheet = so.Mesh(np.array([[-1.0, -1.0, 0.4], [1.0, -1.0, 0.4], [0.0, 1.5, 0.4]]), [[0, 1, 2]])
    report = check_geometry(sheet, [sphere])
    assert report.faces_checked == 1 and not report.ok  # its middle is 0.1 inside the sphere
    assert report.obstacles[0].depth == pytest.approx(0.1)
    lifted = so.Mesh(sheet.vertices + [0.0, 0.0, 0.2], [[0, 1, 2]])
    assert check_geometry(lifted, [sphere]).ok


def _two_balls(gap):
    a = so.meshgen.ball(0.5, h=0.3)
    V = np.vstack([a.vertices - [0.5 + gap / 2, 0, 0], a.vertices + [0.5 + gap / 2, 0, 0]])
    mesh = so.Mesh(V, np.vstack([a.cells(3), a.cells(3) + a.nv]))
    mesh.add_grade(2)
    return mesh, a.nv


def test_the_self_contact_barrier_has_exact_derivatives_and_refuses_a_step_through_itself():
    mesh, n = _two_balls(0.04)
    contact = SelfContact(mesh, dhat=0.1)
    assert not contact.intersects(mesh.vertices) and 0.04 <= contact.closest_approach(mesh.vertices) < 0.1
    problem = so.OptimizationProblem(mesh)
    problem.add_energy(contact)
    target = so.ShapeOptimizer(problem, mesh).target
    x = target.get()
    rng = np.random.default_rng(2)
    d = rng.normal(size=x.size)
    h = 1e-6
    e, g = target.energy_and_gradient(x)
    assert e > 0
    assert g @ d == pytest.approx((target.energy(x + h * d) - target.energy(x - h * d)) / (2 * h), rel=1e-6)
    fd = (target.energy_and_gradient(x + h * d)[1] - target.energy_and_gradient(x - h * d)[1]) / (2 * h)
    assert np.linalg.norm(target.hessian(x) @ d - fd) <= 1e-5 * np.linalg.norm(fd)
    moved = mesh.vertices.copy()
    moved[:n] += [0.2, 0.0, 0.0]  # the left ball pushed into the right one
    assert contact.intersects(moved)
    reason = contact.check_step(lambda t: target.state(x + t * (moved.ravel() - x)))
    assert reason == "the step would carry the surface through itself"
    far = mesh.vertices.copy()
    far[:n] -= [0.2, 0.0, 0.0]
    assert contact.check_step(lambda t: target.state(x + t * (far.ravel() - x))) is None


def _two_swelling_balls(self_contact):
    """Two gel balls 0.1 apart that swell twofold (each radius grows by 0.13): they meet."""
    from shapeopt_hydrogel import Hydrogel, NetworkShear, phi0_for_swelling_ratio

    mesh, n = _two_balls(0.1)
    reference = mesh.copy()
    network = Hydrogel.flory_rehner(reference, chi=0.499, phi_initial=phi0_for_swelling_ratio(2.0), phi_ref=0.0359465)
    problem = so.OptimizationProblem(mesh)
    problem.add_energy(network)
    problem.add_energy(NetworkShear.for_gel(network))
    if self_contact:
        problem.add_energy(SelfContact(mesh, dhat=0.02))
    result = so.ShapeOptimizer(problem, mesh).newton(100, quiet=True, etol=0.0)
    mesh.n_first = n
    return mesh, result


def test_two_swelling_bodies_press_on_each_other_instead_of_passing_through():
    mesh, result = _two_swelling_balls(self_contact=False)
    assert result.converged and SelfContact(mesh).intersects(mesh.vertices)  # they pass through each other
    mesh, result = _two_swelling_balls(self_contact=True)
    assert result.converged and result.geometry.ok and result.geometry.self_intersecting is False
    gap = SelfContact(mesh, dhat=0.02).closest_approach(mesh.vertices)
    assert 0 < gap < 0.02  # pressed together, held apart by the barrier
    # free bodies: each swells fully, and the contact pushes them apart instead
    assert so.Volume().total(mesh) == pytest.approx(2.0 * so.Volume().total(_two_balls(0.1)[0]), rel=1e-6)
    n = mesh.n_first
    apart = mesh.vertices[n:, 0].mean() - mesh.vertices[:n, 0].mean()
    assert apart > 2 * 0.5 * 2 ** (1 / 3)  # at least the swollen diameter: touching, not overlapping
