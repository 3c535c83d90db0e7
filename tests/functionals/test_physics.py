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
    assert so.Gravity(3.0, 9.81).total(shifted) == pytest.approx(3 * 9.81 * 2.5)
    # a vector g is the acceleration itself: energy -rho g.x
    assert so.Gravity(3.0, [0, 0, -9.81]).total(shifted) == pytest.approx(3 * 9.81 * 2.5)
    assert so.Gravity(1.0, [1.0, 0, 0]).total(m) == pytest.approx(-0.5)


@pytest.mark.parametrize("f", [so.SurfaceTension(0.7), so.Gravity(2.0, 3.0), so.Gravity(1.0, [0.3, -0.2, -1.0])],
                         ids=["tension", "gravity", "gravity-vector"])
def test_derivatives(f):
    m = random_perturbation(cube_tets(), 0.2, seed=5)
    assert so.check_gradient(f, m) < 1e-7
    assert so.check_hessian(f, m) < 1e-6


def test_gravity_2d_derivatives():
    m = random_perturbation(so.Mesh([[0, 0], [1, 0], [0, 1], [1, 1]], [[0, 1, 2], [1, 3, 2]]), 0.2)
    f = so.Gravity(1.5, 2.0)
    assert so.check_gradient(f, m) < 1e-7
    assert so.check_hessian(f, m) < 1e-6


def test_bad_parameters():
    with pytest.raises(ParameterError, match="sigma"):
        so.SurfaceTension(float("nan"))
    with pytest.raises(ParameterError, match="density"):
        so.Gravity("heavy")
    with pytest.raises(ParameterError, match="components"):
        so.Gravity(1.0, [0, -1]).total(cube_tets())
