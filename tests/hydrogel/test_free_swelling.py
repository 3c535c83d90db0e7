"""The first physical proof: a free homogeneous gel swells uniformly to exactly V_i * r_sw
(r_sw = phi0 / phi_eq, the true root of dE/dV = 0) on any mesh, in 1D, 2D and 3D, with the
paper's parameters (a=0, b=1, c=0.499, d=-1, phiref=0.0359465)."""

import numpy as np
import pytest
from conftest import cube_mesh, interval_mesh, mixed_orientation

import shapeopt as so
from shapeopt.testing import random_perturbation
from shapeopt_hydrogel import Hydrogel, NoEquilibriumError, phi0_for_swelling_ratio

PAPER = dict(a=0.0, b=1.0, c=0.499, d=-1.0, phiref=0.0359465)


def small_mesh(dim):
    if dim == 1:
        return random_perturbation(interval_mesh(10), 0.2, seed=1)
    if dim == 2:
        return so.meshgen.ball(radius=1.0, h=0.3, dim=2)
    return random_perturbation(mixed_orientation(cube_mesh(2)), 0.15, seed=3)


def swell(ref, gel, iterations=100):
    mesh = ref.copy()
    prob = so.OptimizationProblem(mesh)
    prob.add_energy(gel)
    opt = so.ShapeOptimizer(prob, mesh)
    opt.quiet = True
    opt.etol = 1e-15
    result = opt.newton(iterations)
    return mesh, result


@pytest.mark.parametrize("dim", [1, 2, 3], ids=["1D", "2D", "3D"])
@pytest.mark.parametrize("r_sw", [2, 3, 6])
def test_free_swelling_reaches_r_sw_uniformly(dim, r_sw):
    ref = small_mesh(dim)
    gel = Hydrogel(ref, phi0=phi0_for_swelling_ratio(r_sw), **PAPER)
    mesh, result = swell(ref, gel)
    assert result.converged
    ratio = mesh.measures().sum() / ref.measures().sum()
    assert ratio == pytest.approx(r_sw, rel=1e-6)
    phi = gel.element_phi(mesh)
    assert np.ptp(phi) / np.mean(phi) < 1e-6
    assert np.mean(phi) == pytest.approx(gel.phi0 / r_sw, rel=1e-6)


def test_free_swelling_of_a_generated_ball():
    ref = so.meshgen.ball(radius=1.0, h=0.5, dim=3)
    gel = Hydrogel.flory_rehner(ref, chi=0.499, phi_initial=phi0_for_swelling_ratio(3), phi_ref=0.0359465)
    mesh, result = swell(ref, gel)
    assert result.converged
    assert so.Volume().total(mesh) / so.Volume().total(ref) == pytest.approx(3.0, rel=1e-6)


def test_r_sw_ten_needs_a_softer_network():
    # with the paper's network phi_eq ~ 0.1 for every phi0 < 1: r_sw = 10 is out of reach
    with pytest.raises(NoEquilibriumError):
        phi0_for_swelling_ratio(10)
    phi0 = phi0_for_swelling_ratio(10, elastic=0.5)  # 0.985: the extreme phi0 -> 1
    for dim in (1, 2, 3):
        ref = small_mesh(dim)
        gel = Hydrogel.flory_rehner(ref, chi=0.499, phi_initial=phi0, phi_ref=0.0359465, elastic=0.5)
        mesh, result = swell(ref, gel, iterations=200)
        assert result.converged
        assert np.all(np.isfinite(mesh.vertices))
        assert mesh.measures().sum() / ref.measures().sum() == pytest.approx(10.0, rel=1e-6)
