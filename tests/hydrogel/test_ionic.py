"""Ionic gels: the ideal Donnan term of the Hydrogel functional against its formula, exact
derivatives, and the swelling physics against an independently written Donnan-Flory-Rehner
equation and its limits (no salt, excess salt)."""

import math

import numpy as np
import pytest
from conftest import cube_mesh, mixed_orientation, one_tetrahedron
from scipy.optimize import brentq

import shapeopt as so
from shapeopt.errors import ParameterError
from shapeopt.testing import random_perturbation
from shapeopt_hydrogel import Hydrogel
from shapeopt_hydrogel.thermodynamics import (
    element_pressure_of_phi,
    energy_per_reference_measure,
    equilibrium_phi,
    osmotic_pressure,
    phi0_for_swelling_ratio,
    swelling_ratio,
)

CHI, PHI_REF = 0.499, 0.0359465
PAPER = dict(a=0.0, b=1.0, c=CHI, d=-1.0, phiref=PHI_REF)


def donnan_energy_by_hand(V, V0, phi0, f, salt):
    """The ideal Donnan grand potential of one element, written out with math."""
    phi = phi0 * V0 / V
    R = math.sqrt((f * phi) ** 2 + (2 * salt) ** 2)
    L = math.asinh(f * phi / (2 * salt)) if salt > 0 else math.log(f * phi)
    return V * (2 * salt - R) + phi0 * V0 * f * L


def donnan_flory_rehner_phi(phi0, f, salt, chi=CHI, elastic=1.0):
    """The swollen root of Pi_mix + Pi_el + Pi_ion = 0, written from the textbook terms
    (independent of the package's helpers): the largest swelling with a sign change."""
    c23 = PHI_REF ** (2 / 3)

    def Pi(phi):
        mixing = -(math.log1p(-phi) + phi + chi * phi * phi)
        network = (elastic / phi0) * (phi / 3 - (2 / 3) * c23 * phi ** (1 / 3))
        ions = math.sqrt((f * phi) ** 2 + 4 * salt ** 2) - 2 * salt
        return mixing + network + ions

    grid = np.logspace(-9, math.log10(0.99), 4000)
    values = np.array([Pi(p) for p in grid])
    i = np.flatnonzero(np.sign(values[:-1]) != np.sign(values[1:]))[0]
    return brentq(Pi, grid[i], grid[i + 1], xtol=1e-16, rtol=1e-15)


# -- the energy against its formula -----------------------------------------------------
@pytest.mark.parametrize("salt", [0.0, 1e-3, 0.2])
def test_one_tetrahedron_energy_is_the_formula(salt):
    ref = one_tetrahedron()
    cur = ref.with_vertices(ref.vertices * 1.7)
    V0, V = ref.measures().sum(), cur.measures().sum()
    neutral = Hydrogel(ref, phi0=0.4, **PAPER)
    ionic = Hydrogel(ref, phi0=0.4, charge_fraction=0.05, salt=salt, **PAPER)
    expected = neutral.total(cur) + donnan_energy_by_hand(V, V0, 0.4, 0.05, salt)
    assert ionic.total(cur) == pytest.approx(expected, rel=1e-13)


@pytest.mark.parametrize("salt", [0.0, 1e-4, 0.05])
def test_the_pressure_is_dE_dV_and_the_osmotic_pressure_its_negative(salt):
    phi0, f = 0.3, 0.1
    for phi in (0.02, 0.1, 0.25):
        # E(V) of a homogeneous element (V0 = 1) differentiated numerically
        def E(V):
            return float(energy_per_reference_measure(phi0 / V, charge_fraction=f, salt=salt, phi0=phi0, **PAPER))

        # a fourth-order stencil with a step of 1e-3 V: truncation ~1e-12 relative, round-off
        # ~1e-13 (the central difference with h = 1e-6 had round-off ~1e-10 |E|, 3e-7 of P
        # here, more than the tolerance on some processors' log)
        V = phi0 / phi
        h = 1e-3 * V
        numeric = (8 * (E(V + h) - E(V - h)) - (E(V + 2 * h) - E(V - 2 * h))) / (12 * h)
        P = float(element_pressure_of_phi(phi, charge_fraction=f, salt=salt, phi0=phi0, **PAPER))
        assert P == pytest.approx(numeric, rel=1e-7, abs=1e-11)
        Pi = osmotic_pressure(phi, chi=CHI, phi_initial=phi0, phi_ref=PHI_REF, charge_fraction=f, salt=salt)
        assert float(Pi) == pytest.approx(-P, rel=1e-14)
        # the ions' share: f phi with counterions only, (f phi)^2 / 4 c_s in excess salt
        ions = float(element_pressure_of_phi(phi, **dict(PAPER, d=0.0), phi0=phi0, charge_fraction=f, salt=salt)
                     - element_pressure_of_phi(phi, **dict(PAPER, d=0.0), phi0=phi0))
        if salt == 0.0:
            assert -ions == pytest.approx(f * phi, rel=1e-14)
        else:
            assert -ions == pytest.approx(math.sqrt((f * phi) ** 2 + 4 * salt ** 2) - 2 * salt, rel=1e-12)


def test_a_neutral_gel_is_untouched_by_the_donnan_code():
    ref = random_perturbation(mixed_orientation(cube_mesh(2)), 0.1, seed=2)
    cur = random_perturbation(ref.with_vertices(ref.vertices * 1.5), 0.05, seed=3)
    neutral = Hydrogel(ref, phi0=0.4, **PAPER)
    zero = Hydrogel(ref, phi0=0.4, charge_fraction=0.0, salt=0.1, **PAPER)
    assert zero.total(cur) == neutral.total(cur)
    np.testing.assert_array_equal(zero.gradient(cur), neutral.gradient(cur))
    assert "charge_fraction" not in repr(zero)


# -- exact derivatives ------------------------------------------------------------------------
@pytest.mark.parametrize("salt", [0.0, 1e-3])
def test_gradient_and_hessian_on_random_meshes(any_dim_mesh, salt):
    ref, cur = any_dim_mesh
    cur = cur.with_vertices(cur.vertices * 1.6)
    gel = Hydrogel(ref, phi0=0.5, charge_fraction=0.08, salt=salt, **PAPER)
    assert np.isfinite(gel.total(cur))
    assert so.check_gradient(gel, cur) < 1e-7
    assert so.check_hessian(gel, cur) < 1e-6


def test_charge_fraction_field_and_its_field_gradient():
    ref = random_perturbation(mixed_orientation(cube_mesh(2)), 0.1, seed=4)
    cur = random_perturbation(ref.with_vertices(ref.vertices * 1.7), 0.05, seed=5)
    n = ref.count(3)
    rng = np.random.default_rng(1)
    f = so.Field(ref, rng.uniform(0.0, 0.2, n), grade=3)
    phi0 = so.Field(ref, rng.uniform(0.3, 0.5, n), grade=3)
    gel = Hydrogel(ref, phi0=phi0, charge_fraction=f, salt=2e-3, **PAPER)
    per_element = gel.integrand(cur)
    for e in (0, n // 2, n - 1):
        one_ref = so.Mesh(ref.vertices, ref.cells(3)[[e]])
        one = Hydrogel(one_ref, phi0=phi0.values[e], charge_fraction=f.values[e], salt=2e-3, **PAPER)
        assert per_element[e] == pytest.approx(one.total(so.Mesh(cur.vertices, ref.cells(3)[[e]])), rel=1e-13)
    assert so.check_gradient(gel, cur) < 1e-7
    assert so.check_hessian(gel, cur) < 1e-6
    assert so.check_field_gradient(gel, cur, f) < 1e-7
    assert so.check_field_gradient(gel, cur, phi0) < 1e-7


# -- swelling physics ----------------------------------------------------------------------------
@pytest.mark.parametrize("f, salt", [(0.02, 0.0), (0.05, 1e-3), (0.1, 1e-2), (0.01, 1e-5)])
def test_free_swelling_ratio_is_the_donnan_flory_rehner_root(f, salt):
    phi0 = 0.3
    phi = donnan_flory_rehner_phi(phi0, f, salt)
    assert equilibrium_phi(phi0, CHI, PHI_REF, charge_fraction=f, salt=salt) == pytest.approx(phi, rel=1e-10)
    assert swelling_ratio(phi0, CHI, PHI_REF, charge_fraction=f, salt=salt) == pytest.approx(phi0 / phi, rel=1e-10)


def test_a_mesh_swells_freely_to_the_donnan_ratio():
    ref = random_perturbation(mixed_orientation(cube_mesh(2)), 0.15, seed=3)
    phi0, f, salt = 0.3, 0.03, 1e-3
    r_sw = phi0 / donnan_flory_rehner_phi(phi0, f, salt)
    gel = Hydrogel.flory_rehner(ref, chi=CHI, phi_initial=phi0, phi_ref=PHI_REF, charge_fraction=f, salt=salt)
    assert gel.free_swelling_ratio() == pytest.approx(r_sw, rel=1e-10)
    mesh = ref.copy()
    problem = so.OptimizationProblem(mesh)
    problem.add_energy(gel)
    opt = so.ShapeOptimizer(problem, mesh)
    opt.quiet = True
    opt.etol = 0.0  # converged means the force test, not a small energy change
    result = opt.newton(100)
    assert result.converged
    assert mesh.measures().sum() / ref.measures().sum() == pytest.approx(r_sw, rel=1e-8)
    assert r_sw > swelling_ratio(phi0, CHI, PHI_REF)  # the counterions swell it past the neutral gel


def test_salt_free_swells_most_and_excess_salt_recovers_the_neutral_gel():
    phi0, f = 0.3, 0.05
    neutral = swelling_ratio(phi0, CHI, PHI_REF)
    salts = [0.0, 1e-5, 1e-4, 1e-3, 1e-2, 1e-1, 10.0]
    ratios = [swelling_ratio(phi0, CHI, PHI_REF, charge_fraction=f, salt=s) for s in salts]
    # the paper's network is stiff (elastic = 1): 5 % charges swell it by ~7 % without salt
    assert ratios[0] > 1.05 * neutral
    assert all(a > b for a, b in zip(ratios, ratios[1:]))  # salt screens the counterions' pressure
    # excess salt: Pi_ion ~ (f phi)^2 / (4 c_s) -> 0, the neutral gel to that order
    assert ratios[-1] == pytest.approx(neutral, rel=1e-5)
    assert ratios[-1] > neutral
    # more charge swells more
    assert swelling_ratio(phi0, CHI, PHI_REF, charge_fraction=2 * f, salt=1e-3) > ratios[3]


@pytest.mark.parametrize("r_sw", [3.0, 8.0])
def test_phi0_for_swelling_ratio_includes_the_ions(r_sw):
    f, salt = 0.04, 1e-3
    phi0 = phi0_for_swelling_ratio(r_sw, CHI, PHI_REF, charge_fraction=f, salt=salt)
    assert swelling_ratio(phi0, CHI, PHI_REF, charge_fraction=f, salt=salt) == pytest.approx(r_sw, rel=1e-10)
    assert phi0 != pytest.approx(phi0_for_swelling_ratio(r_sw, CHI, PHI_REF), rel=1e-3)


@pytest.mark.parametrize("kwargs, message", [
    (dict(charge_fraction=1.0), "charge_fraction = 1.0 is outside its valid range [0, 1)"),
    (dict(charge_fraction=-0.1), "charge_fraction = -0.1 is outside"),
    (dict(salt=-1e-3), "salt = -0.001 is outside its valid range [0, inf)"),
    (dict(salt="lots"), "salt must be a number"),
])
def test_bad_ionic_parameters_raise_at_construction(kwargs, message):
    with pytest.raises(ParameterError, match=message.replace("[", r"\[").replace("(", r"\(").replace(")", r"\)")):
        Hydrogel(one_tetrahedron(), phi0=0.4, **PAPER, **kwargs)
    with pytest.raises(ParameterError):
        swelling_ratio(0.3, CHI, PHI_REF, **{"charge_fraction": 0.05, "salt": 1e-3, **kwargs})


def test_the_ionic_example_runs_and_its_mesh_check_holds(tmp_path):
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "examples" / "ionic_swelling.py"
    spec = importlib.util.spec_from_file_location("ionic_swelling", path)
    example = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(example)
    curves, meshed, exact = example.main(["--out", str(tmp_path)])
    assert (tmp_path / "ionic_swelling.png").stat().st_size > 10_000
    assert meshed == pytest.approx(exact, rel=1e-8)
    assert np.all(np.diff(curves[0.1]) < 0) and np.allclose(curves[0.0], curves[0.0][0])
