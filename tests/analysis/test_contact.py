import numpy as np
import pytest

import shapeopt as so
from shapeopt_hydrogel import analysis as an
from shapeopt_hydrogel.analysis import (
    boundary_facets,
    contact_forces,
    contact_pressure,
    contact_profile,
    fit_hertz,
    held_reaction,
    hertz_pressure,
    vertex_areas,
    vertex_normals,
)


def _boundary_area(mesh):
    F = mesh.vertices[boundary_facets(mesh)]
    return 0.5 * np.linalg.norm(np.cross(F[:, 1] - F[:, 0], F[:, 2] - F[:, 0]), axis=1).sum()


def test_vertex_areas_sum_to_the_surface_area(ball):
    A = vertex_areas(ball)
    assert A.sum() == pytest.approx(_boundary_area(ball), rel=1e-12)
    assert A.sum() == pytest.approx(4 * np.pi, rel=0.02)  # the inscribed polyhedron
    interior = np.setdiff1d(np.arange(ball.nv), ball.boundary(0))
    assert interior.size > 0 and np.all(A[interior] == 0)


def test_vertex_areas_of_the_unit_cube_and_a_disk(cube, disk):
    assert vertex_areas(cube(2)).sum() == pytest.approx(6.0, rel=1e-12)
    perimeter = vertex_areas(disk).sum()
    assert perimeter == pytest.approx(2 * np.pi, rel=0.01)


def test_surface_mesh_uses_its_own_triangles(ball):
    surface = so.Mesh(ball.vertices, boundary_facets(ball))
    np.testing.assert_allclose(vertex_areas(surface), vertex_areas(ball), rtol=1e-12)


def test_boundary_facets_point_outward(ball, cube):
    for mesh in (ball, cube(2)):
        F = mesh.vertices[boundary_facets(mesh)]
        n = np.cross(F[:, 1] - F[:, 0], F[:, 2] - F[:, 0])
        outward = np.einsum("nd,nd->n", n, F.mean(axis=1) - mesh.vertices.mean(axis=0))
        assert np.all(outward > 0)
    b = ball.boundary(0)
    normals = vertex_normals(ball)
    np.testing.assert_allclose(np.linalg.norm(normals[b], axis=1), 1.0)
    assert np.all(np.einsum("nd,nd->n", normals[b], ball.vertices[b]) > 0.95)


def test_uniform_normal_force_gives_uniform_pressure(ball):
    p = 2.5
    forces = p * vertex_areas(ball)[:, None] * vertex_normals(ball)
    pressure = contact_pressure(forces, ball)
    b = ball.boundary(0)
    np.testing.assert_allclose(pressure.magnitude[b], p, rtol=1e-12)
    np.testing.assert_allclose(pressure.normal[b], p, rtol=1e-12)
    inward = contact_pressure(-forces, ball)
    np.testing.assert_allclose(inward.normal[b], -p, rtol=1e-12)


def test_contact_forces_are_minus_the_energy_gradient_on_the_boundary(ball):
    volume = so.Volume()
    forces = contact_forces(volume, ball)
    b = ball.boundary(0)
    np.testing.assert_allclose(forces[b], -volume.gradient(ball)[b])
    interior = np.setdiff1d(np.arange(ball.nv), b)
    assert np.all(forces[interior] == 0)
    everywhere = contact_forces(volume.gradient(ball), ball, boundary_only=False)
    np.testing.assert_allclose(everywhere, -volume.gradient(ball))
    # the volume's gradient at the surface is outward with magnitude = vertex area (sphere)
    pressure = contact_pressure(forces, ball)
    assert np.median(pressure.normal[b]) == pytest.approx(-1.0, rel=0.05)
    with pytest.raises(so.ParameterError, match="shape of the vertices"):
        contact_forces(np.zeros((3, 3)), ball)


def test_contact_profile_recovers_a_hertz_pressure_on_a_bead(ball):
    """The gel's boundary lies on a 'bead' of radius 1 at the origin, and the gel centre is
    put far below it, so the contact centre is the south pole and d / R_b is the polar angle
    from it."""
    a, d0 = 3.0, 0.9
    b = ball.boundary(0)
    angle_from_south = np.arccos(np.clip(-ball.vertices[:, 2] / np.linalg.norm(ball.vertices, axis=1), -1, 1))
    pressure = np.zeros(ball.nv)
    pressure[b] = hertz_pressure(angle_from_south[b], a, d0)
    prof = contact_profile(ball, pressure, [[0, 0, 0]], 1.0, bins=12, max_arc=1.5, center=[0, 0, -5.0])
    # every boundary vertex is on the bead; those within the binned range are sampled
    assert set(prof.samples_vertex) == set(b[angle_from_south[b] <= 1.5])
    np.testing.assert_allclose(prof.samples_d, angle_from_south[prof.samples_vertex], atol=1e-12)
    fit = fit_hertz(prof.samples_d, prof.samples_p)
    assert fit.a == pytest.approx(a, rel=1e-6) and fit.d0 == pytest.approx(d0, rel=1e-6)
    binned = fit_hertz(prof.d, prof.mean)
    assert binned.r_squared > 0.97 and binned.d0 == pytest.approx(d0, rel=0.1)
    assert prof.as_table().shape == (12, 4)


def test_contact_profile_selects_vertices_near_each_bead(ball):
    R = 0.5
    beads = np.array([[0, 0, 1 + R], [1 + R, 0, 0], [0, 0, 10.0]])
    prof = contact_profile(ball, np.ones(ball.nv), beads, R, shell_tolerance=0.1)
    X = ball.vertices[prof.samples_vertex]
    dist = np.linalg.norm(X - beads[prof.samples_bead], axis=1)
    assert np.all(np.abs(dist - R) <= 0.1)
    assert set(prof.samples_bead) == {0, 1}  # the far bead touches nothing
    # d / R_b is the angle at the bead centre between the vertex and the gel's centroid
    tets = ball.vertices[ball.cells(3)]
    centroid = np.average(tets.mean(axis=1), axis=0, weights=ball.measures())
    to_vertex = X - beads[prof.samples_bead]
    to_gel = centroid - beads[prof.samples_bead]
    cos = np.einsum("nd,nd->n", to_vertex, to_gel) / np.linalg.norm(to_vertex, axis=1) / np.linalg.norm(to_gel, axis=1)
    np.testing.assert_allclose(prof.samples_d, np.arccos(cos), atol=1e-7)
    assert prof.samples_d.min() < 0.3  # vertices near each contact centre are found
    empty = contact_profile(ball, np.ones(ball.nv), [[0, 0, 10.0]], R, bins=4)
    assert empty.count.sum() == 0 and np.all(np.isnan(empty.mean))


def test_fit_hertz_recovers_noisy_profile():
    rng = np.random.default_rng(7)
    a, d0 = 1.7, 0.45
    d = np.linspace(0, 0.6, 200)
    p = hertz_pressure(d, a, d0) + rng.normal(scale=0.03, size=d.size)
    fit = fit_hertz(d, p)
    assert fit.a == pytest.approx(a, rel=0.02)
    assert fit.d0 == pytest.approx(d0, rel=0.02)
    assert fit.r_squared > 0.95
    assert fit.n_points == 200 and fit.covariance.shape == (2, 2)
    np.testing.assert_allclose(fit(d), hertz_pressure(d, fit.a, fit.d0))
    assert "R^2" in fit.label()


def test_fit_hertz_ignores_nan_and_limits_range():
    d = np.linspace(0, 1.0, 21)
    p = hertz_pressure(d, 1.0, 0.5)
    p[d > 0.75] = 5.0  # a non-Hertzian tail outside the fitted range
    p[3] = np.nan
    fit = fit_hertz(d, p, d_max=0.71)
    assert fit.a == pytest.approx(1.0, rel=1e-6) and fit.d0 == pytest.approx(0.5, rel=1e-6)
    assert fit.n_points == 14


def test_fit_hertz_bad_input():
    with pytest.raises(so.ParameterError, match="at least 3"):
        fit_hertz([0.0, 0.1], [1.0, 1.0])
    with pytest.raises(so.ParameterError, match="positive pressure"):
        fit_hertz([0.0, 0.1, 0.2], [0.0, 0.0, 0.0])


def test_hydrogel_held_below_equilibrium_presses_with_its_osmotic_pressure(cube):
    """A homogeneous gel scaled uniformly (not yet at its swollen size) pushes on whatever holds
    its boundary with the osmotic pressure Pi(phi): on the flat faces of a cube the normal
    contact pressure is exactly Pi."""
    from shapeopt_hydrogel import Hydrogel, osmotic_pressure

    reference = cube(3)
    chi, phi_initial, phi_ref, scale = 0.499, 0.6, 0.0359465, 1.2
    gel = Hydrogel.flory_rehner(reference, chi=chi, phi_initial=phi_initial, phi_ref=phi_ref)
    held = reference.with_vertices(reference.vertices * scale)
    pressure = contact_pressure(contact_forces(gel, held), held)
    # vertices inside the faces of the cube (not on its edges or corners)
    on_edge = np.sum(np.isclose(reference.vertices, 0) | np.isclose(reference.vertices, 1), axis=1) > 1
    face_interior = np.setdiff1d(reference.boundary(0), np.flatnonzero(on_edge))
    expected = osmotic_pressure(phi_initial / scale**3, chi=chi, phi_initial=phi_initial, phi_ref=phi_ref)
    assert expected > 0  # the gel wants to grow
    np.testing.assert_allclose(pressure.normal[face_interior], expected, rtol=1e-10)
    np.testing.assert_allclose(pressure.magnitude[face_interior], expected, rtol=1e-10)


def test_held_reaction_recovers_the_multipliers_of_rows_balanced_beside_contacts(ball):
    """A gradient made of a held rotation's reaction ``J^T lambda`` plus forces on a few
    contact vertices: the fit on the other vertices returns ``lambda`` and that reaction, and
    what is left is the contact forces alone."""
    hold = so.constraints.MeanRotation()
    hold.freeze(ball)
    J = hold.jacobian
    rng = np.random.default_rng(3)
    multipliers = rng.normal(size=3)
    contacts = np.zeros(ball.nv, dtype=bool)
    contacts[rng.choice(ball.boundary(0), size=8, replace=False)] = True
    pushes = np.where(contacts[:, None], rng.normal(size=(ball.nv, 3)), 0.0)
    gradient = (J.T @ multipliers).reshape(-1, 3) + pushes
    reaction, fitted = held_reaction(gradient, J, contacts)
    np.testing.assert_allclose(fitted, multipliers, rtol=1e-10)
    np.testing.assert_allclose(gradient - reaction, pushes, atol=1e-12 * np.abs(gradient).max())


def test_pushes_through_a_beads_centre_have_no_torque_about_it_and_tangential_ones_all():
    """A face's push at an interior point, shared among its vertices by barycentric weights,
    each share along the normal at the contact point (not at the vertex): no torque about the
    bead's centre, although each share is tangential at its own vertex."""
    rng = np.random.default_rng(3)
    centre, radius = np.array([0.2, -0.1, 0.4]), 0.7
    triangle = centre + np.array([[0.8, 0.1, 0.0], [0.75, -0.2, 0.15], [0.78, 0.05, -0.25]])
    weights = np.array([0.5, 0.3, 0.2])
    point = weights @ triangle
    push = 2.5 * (point - centre) / np.linalg.norm(point - centre)
    forces = weights[:, None] * push
    assert an.bead_torque_fraction(triangle, forces, [centre]) < 1e-15
    normals = (triangle - centre) / np.linalg.norm(triangle - centre, axis=1, keepdims=True)
    assert an.tangential_fraction(forces, normals) > 1e-2  # per vertex it reads as friction
    # a push along the sphere's surface is all torque: |(x - c) x f| = |x - c| |f|
    x = centre + radius * np.array([[1.0, 0.0, 0.0]])
    assert an.bead_torque_fraction(x, np.array([[0.0, 0.0, 3.0]]), [centre]) == pytest.approx(1.0)
    # each force is given to its nearest centre: two beads each pushed through its own centre
    other = centre + np.array([3.0, 0.0, 0.0])
    x2 = np.vstack([centre + radius * rng.normal(size=(4, 3)) / 2, other + radius * np.eye(3)])
    f2 = np.vstack([x2[:4] - centre, x2[4:] - other])
    assert an.bead_torque_fraction(x2, f2, [centre, other]) < 1e-15
    assert an.bead_torque_fraction(x2, np.zeros_like(f2), [centre, other]) == 0.0
