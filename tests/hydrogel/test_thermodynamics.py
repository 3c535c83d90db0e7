"""The scalar thermodynamics of a homogeneous gel, without meshes: the free-swelling root
against the hand-written pressure, the swelling ratio and its inverse, clear errors where no
equilibrium exists, and the package's public names."""

import math
import subprocess
import sys

import numpy as np
import pytest

import shapeopt as so
import shapeopt_hydrogel
from shapeopt_hydrogel import thermodynamics
from shapeopt_hydrogel.thermodynamics import (
    NoEquilibriumError,
    element_pressure_of_phi,
    equilibrium_phi,
    free_swelling_phi,
    phi0_for_swelling_ratio,
    swelling_ratio,
)

PAPER = dict(a=0.0, b=1.0, c=0.499, d=-1.0, phiref=0.0359465)


def pressure_by_hand(phi, phi0, a, b, c, d, phiref):
    """MORPHO.md's dE/dV (the formula of Morpho's C code)."""
    return (-a * phi + b * (phi + math.log(1 - phi)) + c * phi ** 2
            + d * (phiref / phi0) * ((phi / phiref) / 3 - (2 / 3) * (phi / phiref) ** (1 / 3)))


def test_the_papers_free_swelling_ratio_is_the_true_root():
    # shared/data/README.md: V_f/V_i = 5.961254451, phi_eq = 0.1006499563 for phi0 = 0.6
    phi = equilibrium_phi(0.6, chi=0.499, phi_ref=0.0359465, elastic=1.0)
    assert phi == pytest.approx(0.1006499563, abs=1e-10)
    assert swelling_ratio(0.6) == pytest.approx(5.961254451, abs=1e-9)
    assert pressure_by_hand(phi, 0.6, **PAPER) == pytest.approx(0.0, abs=1e-15)
    # the paper's script prints 6.000: its helper drops the 1/phi0 factor of the elastic
    # pressure, i.e. it solves the equation of a gel with phi0 = 1
    from scipy.optimize import brentq

    dropped = brentq(lambda p: pressure_by_hand(p, 1.0, **PAPER), 0.05, 0.3)
    assert 0.6 / dropped == pytest.approx(6.000, abs=5e-4)


@pytest.mark.parametrize("r_sw", [2, 3, 6])
def test_phi0_for_swelling_ratio_inverts_the_swelling_ratio(r_sw):
    phi0 = phi0_for_swelling_ratio(r_sw)
    assert 0 < phi0 < 1
    assert swelling_ratio(phi0) == pytest.approx(r_sw, rel=1e-10)
    if r_sw == 3:
        assert phi0 == pytest.approx(0.303443, abs=1e-6)  # the confined case of shared/data/README.md


def test_no_equilibrium_is_a_clear_error():
    # no network (d = 0) in a good solvent: dE/dV = phi + ln(1-phi) + c phi^2 < 0 for all phi,
    # the gel dissolves (swells without bound)
    with pytest.raises(NoEquilibriumError, match="no stable"):
        free_swelling_phi(0, 1, 0.3, 0.0, 0.0359465, 0.6)
    # a weak network and a poor solvent: the lowest stable state is denser than the gel
    with pytest.raises(NoEquilibriumError, match="collapse"):
        equilibrium_phi(0.05, chi=0.9, elastic=0.01, swollen=True)


def test_helpers_validate_their_parameters():
    with pytest.raises(so.ParameterError, match="phi_initial"):
        equilibrium_phi(1.5)
    with pytest.raises(so.ParameterError, match="r_sw"):
        phi0_for_swelling_ratio(0.5)
    assert np.isnan(element_pressure_of_phi(np.nan, 0, 1, 0.5, -1, 0.03, 0.5))


def test_the_package_exports_the_thermodynamics_and_stays_light():
    for name in thermodynamics.__all__:
        assert getattr(shapeopt_hydrogel, name) is getattr(thermodynamics, name)
    code = ("import sys, shapeopt_hydrogel; "
            "print(sorted(m for m in ('sympy', 'pyvista', 'matplotlib', 'dask') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
