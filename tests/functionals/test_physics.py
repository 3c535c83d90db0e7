import numpy as np
import pytest

import shapeopt as so
from shapeopt.errors import ParameterError
from shapeopt.testing import random_perturbation

from test_geometry import cube_tets


def test_surface_tension_is_sigma_times_boundary_area():
    m = cube_tets()
    assert so.SurfaceTension(0.25).total(m) == pytest.approx(1.5)
    disk = so.Mesh([[0, 0], [1, 0], [0, 1]], [[0, 1, 2]])
    assert so.SurfaceTension(2.0).total(disk) == pytest.approx(2 * (2 + np.sqrt(2)))


def test_gravity_energy_is_mass_times_height_of_centroid():
    m = cube_tets()
    shifted = m.with_vertices(m.vertices + [0, 0, 2.0])
    # unit cube, centroid height 2.5, density 3, g 9.81
    for per in ("reference", "current"):
        assert so.Gravity(3.0, 9.81, reference=m, per=per).total(shifted) == pytest.approx(3 * 9.81 * 2.5)
        # a vector g is the acceleration itself: energy -rho g.x
        assert so.Gravity(3.0, [0, 0, -9.81], reference=m, per=per).total(shifted) == pytest.approx(3 * 9.81 * 2.5)
        assert so.Gravity(1.0, [1.0, 0, 0], reference=m, per=per).total(m) == pytest.approx(-0.5)


def test_a_swollen_body_keeps_its_reference_mass():
    """Scaled by 2 about its corner the unit cube has 8 times the volume and its centroid at
    height 1: per reference its energy is the fixed mass 3 times g times 1, per current it is
    8 times that."""
    m = cube_tets()
    swollen = m.with_vertices(2.0 * m.vertices)
    reference = so.Gravity(3.0, 9.81, reference=m)
    assert reference.mass == pytest.approx(3.0)
    assert reference.total(swollen) == pytest.approx(3 * 9.81 * 1.0)
    assert so.Gravity(3.0, 9.81, per="current").total(swollen) == pytest.approx(8 * 3 * 9.81 * 1.0)
    # one density per element: only the elements' own masses count
    rho = np.arange(1.0, m.count(3) + 1)
    graded = so.Gravity(rho, 9.81, reference=m)
    heights = swollen.vertices[swollen.cells(3)].mean(axis=1)[:, 2]
    assert graded.total(swollen) == pytest.approx(9.81 * float(rho * m.measures(3) @ heights))


def test_per_reference_gravity_changes_by_a_constant_under_translation():
    m = random_perturbation(cube_tets(), 0.2, seed=5)
    f = so.Gravity(2.0, [0.3, -0.2, -1.0], reference=m.copy())
    state = random_perturbation(m, 0.2, seed=6)
    moved = state.with_vertices(state.vertices + [0.4, -1.0, 5.0])
    assert np.allclose(f.gradient(moved), f.gradient(state), atol=1e-12)
    assert f.total(moved) - f.total(state) == pytest.approx(-f.mass * np.dot([0.3, -0.2, -1.0], [0.4, -1.0, 5.0]))
    # per current measure the force depends on the height: the origin matters
    current = so.Gravity(2.0, [0.3, -0.2, -1.0], per="current")
    assert not np.allclose(current.gradient(moved), current.gradient(state), atol=1e-6)


def _gravities(reference):
    return {"reference": so.Gravity(2.0, 3.0, reference=reference),
            "reference-vector": so.Gravity(1.0, [0.3, -0.2, -1.0], reference=reference),
            "current": so.Gravity(2.0, 3.0, per="current"),
            "current-vector": so.Gravity(1.0, [0.3, -0.2, -1.0], per="current")}


@pytest.mark.parametrize("name", ["tension", "reference", "reference-vector", "current", "current-vector"])
def test_derivatives(name):
    m = random_perturbation(cube_tets(), 0.2, seed=5)
    f = so.SurfaceTension(0.7) if name == "tension" else _gravities(random_perturbation(m, 0.1, seed=8))[name]
    assert so.check_gradient(f, m) < 1e-7
    assert so.check_hessian(f, m) < 1e-6


@pytest.mark.parametrize("per", ["reference", "current"])
def test_gravity_2d_derivatives(per):
    m = random_perturbation(so.Mesh([[0, 0], [1, 0], [0, 1], [1, 1]], [[0, 1, 2], [1, 3, 2]]), 0.2)
    f = so.Gravity(1.5, 2.0, reference=m.copy(), per=per)
    assert so.check_gradient(f, m) < 1e-7
    assert so.check_hessian(f, m) < 1e-6


def test_bad_parameters():
    with pytest.raises(ParameterError, match="sigma"):
        so.SurfaceTension(float("nan"))
    with pytest.raises(ParameterError, match="density"):
        so.Gravity("heavy", per="current")
    with pytest.raises(ParameterError, match="components"):
        so.Gravity(1.0, [0, -1], per="current").total(cube_tets())
    with pytest.raises(ParameterError, match="reference=<the undeformed mesh>.*per='current'"):
        so.Gravity(1.0)
    with pytest.raises(ParameterError, match="per must be"):
        so.Gravity(1.0, per="initial")
    with pytest.raises(ParameterError, match="one per element"):
        so.Gravity([1.0, 2.0], reference=cube_tets())
    with pytest.raises(ParameterError, match="needs per='reference'"):
        so.Gravity([1.0, 2.0], per="current")
