"""Swelling kinetics: the linear theory (shapeopt_hydrogel.kinetics) against its analytic
limits, and the gel's gradient flow (so.GradientFlow with so.Friction) against the theory,
at large swelling, and at the extremes."""

import numpy as np
import pytest

import shapeopt as so
from shapeopt_hydrogel import Hydrogel
from shapeopt_hydrogel.kinetics import (
    LinearSwelling,
    equilibrium_moduli,
    linear_swelling,
    mode_weights,
    surface_roots,
    tanaka_fillmore,
)
from shapeopt_hydrogel.shear import NetworkShear
from shapeopt_hydrogel.thermodynamics import energy_per_reference_measure, phi0_for_swelling_ratio

CHI, PHI_REF = 0.499, 0.0359465


def _gel(reference, swelling_ratio):
    phi0 = phi0_for_swelling_ratio(swelling_ratio, chi=CHI, phi_ref=PHI_REF, elastic=1.0)
    return Hydrogel.flory_rehner(reference, chi=CHI, phi_initial=phi0, phi_ref=PHI_REF, elastic=1.0)


def _swelling_ball(swelling_ratio, h=0.5, surface_h=0.3, shear=True, radius=1.0):
    """``(problem, mesh, reference, gel, shear modulus)`` of a free gel ball at its reference."""
    mesh = so.meshgen.ball(radius=radius, h=h, seed=0, surface_h=surface_h)
    reference = mesh.copy()
    gel = _gel(reference, swelling_ratio)
    problem = so.OptimizationProblem(mesh)
    problem.add_energy(gel)
    modulus = 0.0
    if shear:
        network = NetworkShear.for_gel(gel)
        problem.add_energy(network)
        modulus = network.modulus
    return problem, mesh, reference, gel, modulus


def _volume_curve(problem, mesh, reference, t_end, dt, **run):
    """The flow's ``(times, volumes, result)`` at every step, from the reference state."""
    times, volumes = [0.0], [so.Volume().total(mesh)]

    def record(state):
        times.append(state.step.t)
        volumes.append(so.Volume().total(state.flow.mesh))

    result = so.GradientFlow(problem, so.Friction(1.0, reference=reference), mesh).run(t_end, dt, callback=record, **run)
    return np.array(times), np.array(volumes), result


# -- the theory ---------------------------------------------------------------------------
def test_without_shear_the_modes_are_tanaka_and_fillmores():
    roots = surface_roots(0.7, 0.0, 6)
    assert np.allclose(roots, np.pi * np.arange(1, 7))
    assert np.allclose(mode_weights(roots), 6 / (np.pi * np.arange(1, 7)) ** 2, rtol=1e-13)
    theory = LinearSwelling(K=0.7, mu=0.0, friction=2.0, radius=1.3, terms=3000)
    t = theory.tau * np.array([1e-3, 0.1, 1.0, 3.0])
    assert np.allclose(theory.relaxation(t), tanaka_fillmore(t, theory.tau, 3000), rtol=1e-12)
    assert theory.slowest_time == pytest.approx(theory.tau)


def test_with_shear_the_roots_solve_the_stress_free_condition_and_the_weights_sum_to_one():
    from scipy.special import spherical_jn

    K, mu = 0.2, 0.3
    x = surface_roots(K, mu, 2000)
    residual = (K + 4 * mu / 3) * x * spherical_jn(0, x) - 4 * mu * spherical_jn(1, x)
    assert np.abs(residual[:50]).max() < 1e-12
    n = np.arange(1, x.size + 1)
    assert np.all((x > (n - 1) * np.pi) & (x < n * np.pi))
    assert x[0] < 0.7 * np.pi  # the network holds the surface back: a slower first mode
    weights = mode_weights(x)
    assert weights.sum() == pytest.approx(1.0, abs=6 / (np.pi**2 * x.size) * 1.5)  # the tail of sum c_n
    theory = LinearSwelling(K=K, mu=mu, friction=1.0, radius=1.0)
    assert theory.relaxation(theory.half_time()) == pytest.approx(0.5, abs=1e-12)


def test_the_bulk_modulus_is_the_curvature_of_the_energy_at_the_free_equilibrium():
    reference = so.meshgen.ball(radius=1.0, h=0.5, seed=0)
    gel = _gel(reference, 1.5)
    K, mu, J = equilibrium_moduli(gel)
    assert mu == 0.0 and J == pytest.approx(1.5, rel=1e-10)

    def e(J):  # energy per reference volume at volume ratio J
        return energy_per_reference_measure(gel.phi0 / J, gel.a, gel.b, gel.c, gel.d, gel.phiref, gel.phi0)

    step = 1e-4 * J
    curvature = (e(J + step) - 2 * e(J) + e(J - step)) / step**2
    assert K == pytest.approx(J * curvature, rel=1e-5)  # d2(e(J j) / J)/dj2 at j = 1


def test_the_shear_modulus_is_the_networks_at_the_swollen_state():
    """Shear a uniformly swollen cube a little: the network's energy per current volume is
    ``mu gamma^2 / 2``."""
    cube = so.meshgen.box([0, 0, 0], [1, 1, 1], 0.5)
    gel = _gel(cube, 2.0)
    network = NetworkShear.for_gel(gel)
    K, mu, J = equilibrium_moduli(gel, network.modulus)
    stretch = np.cbrt(J)
    gamma = 1e-3
    F = stretch * np.array([[1.0, gamma, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    sheared = cube.with_vertices(cube.vertices @ F.T)
    energy_density = network.total(sheared) / J  # the cube's current volume is J
    assert energy_density == pytest.approx(mu * gamma**2 / 2, rel=1e-3)


# -- the flow against the theory ------------------------------------------------------------
@pytest.mark.parametrize("shear", [False, True], ids=["Tanaka-Fillmore", "with the network's shear"])
def test_a_little_swelling_follows_the_linear_theory(shear):
    """r_sw 1.03 (1 % in radius): (V(t) - V_inf) / (V(0) - V_inf) against the series, from
    0.3 to 3 Tanaka-Fillmore times, within 0.012 (measured 0.001-0.008 on this mesh: its P1
    error and the steps' rtol 0.01).  Without the network's shear the series is Tanaka and
    Fillmore's; with it the shifted roots slow the approach 2.3-fold, which the uncorrected
    series misses by 0.3."""
    problem, mesh, reference, gel, modulus = _swelling_ball(1.03, h=0.3, surface_h=0.3, shear=shear)
    theory = linear_swelling(gel, 1.0, 1.0, shear_modulus=modulus)
    checks = theory.tau * np.array([0.3, 1.0, 2.0, 3.0])
    V0 = so.Volume().total(mesh)
    V_inf = 1.03 * V0  # free swelling is a uniform dilation, which P1 represents exactly
    times, volumes, result = _volume_curve(problem, mesh, reference, 3 * theory.tau, 1e-3 * theory.tau,
                                           rtol=0.01, times=checks)
    assert result.converged and result.monotone and result.retried == 0
    simulated = (volumes[np.searchsorted(times, checks)] - V_inf) / (V0 - V_inf)
    assert np.abs(simulated - theory.relaxation(checks)).max() < 0.012
    if shear:
        assert np.abs(simulated - tanaka_fillmore(checks, theory.tau)).max() > 0.2


def test_the_time_step_error_shrinks_at_first_order():
    """Fixed steps of tau/4, tau/8, tau/16 to t = tau: successive differences of the volume
    halve (implicit Euler)."""
    volumes = []
    for n in (4, 8, 16):
        problem, mesh, reference, gel, modulus = _swelling_ball(1.03)
        tau = linear_swelling(gel, 1.0, 1.0, shear_modulus=modulus).tau
        so.GradientFlow(problem, so.Friction(1.0, reference=reference), mesh).run(tau, tau / n, steps="geometric",
                                                                                 growth=1.0)
        volumes.append(so.Volume().total(mesh))
    order = np.log2((volumes[0] - volumes[1]) / (volumes[1] - volumes[2]))
    assert 0.9 < order < 1.1


def test_the_half_time_grows_as_the_size_squared():
    half_times = []
    for radius in (1.0, 2.0):
        problem, mesh, reference, gel, modulus = _swelling_ball(1.03, radius=radius)
        times, volumes, _ = _volume_curve(problem, mesh, reference, 0.5 * radius**2, 1e-4 * radius**2)
        relative = (volumes - 1.03 * volumes[0]) / (volumes[0] - 1.03 * volumes[0])
        i = np.flatnonzero(relative < 0.5)[0]
        half_times.append(np.interp(0.5, relative[[i, i - 1]], times[[i, i - 1]]))
    assert half_times[1] / half_times[0] == pytest.approx(4.0, rel=0.01)


@pytest.mark.parametrize("swelling_ratio", [3.0, 9.9], ids=["r_sw 3", "stiff start r_sw 9.9"])
def test_at_large_swelling_the_flow_ends_at_the_equilibrium(swelling_ratio):
    """From the reference state to equilibrium (the force of the energy below 1e-8 of its
    start) without a failed step, at the volume V_i r_sw that the static solve reaches."""
    problem, mesh, reference, gel, modulus = _swelling_ball(swelling_ratio)
    V0 = so.Volume().total(mesh)
    times, volumes, result = _volume_curve(problem, mesh, reference, 1e4, 1e-4, until_equilibrium=True)
    assert result.equilibrium and result.converged and result.monotone
    assert result.retried == 0
    assert volumes[-1] / (V0 * swelling_ratio) == pytest.approx(1.0, abs=1e-6)
    assert np.all(np.diff(volumes) > -1e-9 * volumes[-1])  # a free gel swells without overshoot
