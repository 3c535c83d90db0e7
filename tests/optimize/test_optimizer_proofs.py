"""Known-answer proofs, run through the example scripts."""

import numpy as np
import pytest

import shapeopt as so
import catenoid
import cube_to_sphere
import droplet2d
import thomson

METHODS = ["relax", "linesearch", "conjugate_gradient", "lbfgs", "newton"]


@pytest.mark.parametrize("n, method, seed", [(12, "newton", 0), (12, "lbfgs", 1), (32, "newton", 0), (32, "lbfgs", 2)])
def test_thomson_reaches_the_tabulated_minimum_from_a_random_start(n, method, seed):
    energy, result, mesh = thomson.thomson(n, seed=seed, method=method)
    assert result.converged
    assert energy == pytest.approx(thomson.KNOWN_MINIMA[n], rel=1e-8)
    assert np.allclose(np.linalg.norm(mesh.vertices, axis=1), 1.0, atol=1e-9)


def test_cube_relaxes_towards_the_sphere_as_the_mesh_is_refined():
    excess = []
    for n in (2, 4, 8):
        area, volume, result = cube_to_sphere.relax_cube(n)
        assert result.converged and volume == pytest.approx(8.0, rel=1e-9)
        excess.append(area / cube_to_sphere.sphere_area(volume) - 1)
    assert all(e > 0 for e in excess)  # a polyhedron never beats the sphere
    assert excess[0] > excess[1] > excess[2] and excess[2] < 2e-3


def test_every_method_reaches_the_same_cube_answer(record_property):
    areas, evaluations = {}, {}
    for method in METHODS:
        # (relative force 1e-6: where a line search of tolerance 1e-3 can still make progress)
        area, volume, result = cube_to_sphere.relax_cube(2, method, iterations=5000, gtol=1e-6)
        assert result.converged, (method, result.message)
        assert volume == pytest.approx(8.0, rel=1e-9)
        areas[method] = area
        evaluations[method] = (result.iterations, result.n_energy, result.n_gradient, result.n_hessian)
    record_property("evaluations (iterations, energy, gradient, hessian)", evaluations)
    print("cube n=2 evaluations (iterations, energy, gradient, hessian):", evaluations)
    reference = areas["newton"]
    for method, area in areas.items():
        assert area == pytest.approx(reference, rel=1e-6), method
    assert evaluations["newton"][0] < evaluations["lbfgs"][0] < evaluations["relax"][0]


def test_soap_film_between_rings_is_the_catenoid():
    exact, _ = catenoid.catenoid_area(1.0, 0.5)
    errors = []
    for n_theta, n_z in ((24, 8), (48, 16)):
        area, result, mesh = catenoid.soap_film(n_theta=n_theta, n_z=n_z)
        assert result.converged
        errors.append(abs(area / exact - 1))
        z = mesh.vertices[:, 2]
        neck = np.hypot(*mesh.vertices[np.abs(z) < 1e-9, :2].T)
        assert neck.size and np.all(neck < 0.87)  # the film necks in towards a = 0.848
    assert errors[1] < errors[0] / 3 and errors[1] < 1e-3  # second-order convergence


@pytest.mark.parametrize("method", ["newton", "lbfgs"])
def test_droplet_with_line_tension_becomes_a_circle(method):
    mesh, result = droplet2d.droplet(aspect=1.4, method=method, iterations=500)
    assert result.converged
    boundary = so.Selection(mesh, boundary=True)
    n = boundary.count(1)
    area = so.Area().total(mesh)
    assert area == pytest.approx(0.5 * n * np.sin(2 * np.pi / n), rel=1e-9)  # the start's area
    assert so.Length().total(mesh, boundary) == pytest.approx(droplet2d.polygon_perimeter(n, area), rel=1e-8)
    radii = np.linalg.norm(mesh.vertices[boundary.ids(0)] - mesh.vertices.mean(axis=0), axis=1)
    assert np.ptp(radii) < 1e-4 * radii.mean()


@pytest.mark.parametrize("method, regularize", [("newton", 0.0), ("lbfgs", 1e-2), ("relax", 1e-2)])
def test_drop_pushed_against_a_wall_never_crosses_it(method, regularize):
    # gravity pulls interior vertices down too; without a mesh regularizer the first-order
    # methods flatten the bottom triangles against the wall before the shape converges
    floor = -0.9
    lowest = []
    mesh, result = droplet2d.droplet(
        aspect=1.0, method=method, iterations=150, gravity=2.0, floor=floor, regularize=regularize,
        callback=lambda state: lowest.append(state.x.reshape(-1, 2)[:, 1].min()),
    )
    assert lowest and min(lowest) >= floor - 1e-10
    on_wall = np.abs(mesh.vertices[:, 1] - floor) < 1e-8
    assert on_wall.sum() >= 3  # the drop rests on the wall
    # the flat-bottomed equilibrium is out of this fixed mesh's reach (its triangles on the
    # floor would collapse first), so the run is capped; it must not claim convergence
    assert result.criterion in ("maxiter", "stalled") and not result.converged
    assert result.relative_force > 1e-6
