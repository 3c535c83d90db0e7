"""The scalar thermodynamics of a Flory-Rehner hydrogel: pressures, energy density and free swelling.

Per element with current measure ``V``, reference measure ``V0`` and polymer fraction
``phi = phi0 V0 / V`` (Morpho's coefficient form, DESIGN.md section 5), the energy is

    E = (a phi ln phi + b (1-phi) ln(1-phi) + c phi (1-phi)) V
        + d (ln(phiref/phi)/3 - (phiref/phi)^(2/3) + 1) V0

and its element pressure (at fixed polymer content ``n = phi0 V0``)

    P = dE/dV = -a phi + b (phi + ln(1-phi)) + c phi^2
                + (d / phi0) (phi/3 - (2/3) phiref^(2/3) phi^(1/3))

(``P = -Pi``, minus the osmotic pressure of the paper's Appendix), with
``dP/dV = -(phi/V) dP/dphi``.

An ionic gel (fixed charge fraction ``f`` per monomer, in a bath of salt concentration
``c_s``; both per lattice site, the units of the mixing terms) adds the ideal Donnan term
(mobile ions at Donnan equilibrium with the bath, electroneutral inside the gel):

    E_ion = V P_ion + n f L,    P_ion = 2 c_s - R,    R = sqrt((f phi)^2 + (2 c_s)^2)

with ``L = asinh(f phi / (2 c_s))`` (``ln(f phi)`` for ``c_s = 0``, the counterions alone):
``-P_ion = R - 2 c_s`` is the excess osmotic pressure of the mobile ions, ``f phi`` without
salt, ``(f phi)^2 / (4 c_s)`` in excess salt.  See docs/hydrogel.md.

The physical form (paper section 2) is ``a = 0, b = 1, c = chi, d = -elastic,
phi0 = phi_initial, phiref = phi_ref``.

Everything here is vectorized over ``phi`` and knows nothing of meshes.  The
:class:`~shapeopt_hydrogel.hydrogel.Hydrogel` functional builds its element kernels from the
same pieces (:func:`pressure_from_shared_terms`, :func:`pressure_slope`,
:func:`donnan_pressure`, :func:`donnan_log`), so the pressure, its slope and the Donnan
terms are written once, and validates its parameters with :func:`check_parameter` and
:func:`check_parameter_values`.

Scalar helpers of a homogeneous gel: :func:`element_pressure_of_phi`,
:func:`energy_per_reference_measure`, :func:`osmotic_pressure`, :func:`free_swelling_phi`,
:func:`equilibrium_phi`, :func:`phi0_for_swelling_ratio`, :func:`swelling_ratio`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Union

import numpy as np
from numpy.typing import ArrayLike, NDArray

from shapeopt.errors import ParameterError, ShapeOptError

if TYPE_CHECKING:
    # what the vectorized scalar helpers take and return: a number, or an array of them
    _Real = Union[float, NDArray[np.float64]]

__all__ = [
    "NoEquilibriumError",
    "PAPER_PARAMETERS",
    "element_pressure_of_phi",
    "energy_per_reference_measure",
    "equilibrium_phi",
    "free_swelling_phi",
    "osmotic_pressure",
    "phi0_for_swelling_ratio",
    "swelling_ratio",
]

#: The paper's parameters in the physical form (Table 1; phi_initial = 0.6 for Fig. 2).
PAPER_PARAMETERS: dict[str, float] = {"chi": 0.499, "phi_ref": 0.0359465, "elastic": 1.0}


class NoEquilibriumError(ShapeOptError, ValueError):
    """A homogeneous gel with these parameters has no stable free-swelling state."""


# --------------------------------------------------------------------------------------
# parameter validation
# --------------------------------------------------------------------------------------
def check_parameter(name, value, low=None, high=None, low_open=True, high_open=True, valid=None):
    """``value`` as a finite float in the range ``low``..``high`` (open ends unless
    ``low_open``/``high_open`` say otherwise; ``valid`` words the range in the message), or a
    :class:`~shapeopt.errors.ParameterError` naming the Hydrogel parameter ``name``."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"Hydrogel parameter {name} must be a number, got {value!r}") from None
    rng = valid or _range_text(low, high, low_open, high_open)
    if not np.isfinite(v):
        raise ParameterError(f"Hydrogel parameter {name} is {value!r}; it must be a finite number {rng}")
    if low is not None and (v < low or (low_open and v == low)):
        raise ParameterError(f"Hydrogel parameter {name} = {v!r} is outside its valid range {rng}")
    if high is not None and (v > high or (high_open and v == high)):
        raise ParameterError(f"Hydrogel parameter {name} = {v!r} is outside its valid range {rng}")
    return v


def _range_text(low, high, low_open, high_open):
    if low is None and high is None:
        return "(any finite value)"
    lo = "(-inf" if low is None else ("(" if low_open else "[") + f"{low:g}"
    hi = "inf)" if high is None else f"{high:g}" + (")" if high_open else "]")
    return f"{lo}, {hi}"


def check_parameter_values(name, values, low=None, high=None):
    """Raise a :class:`~shapeopt.errors.ParameterError` naming the first element where the
    per-element ``values`` of ``name`` are not finite or not inside the open range
    ``(low, high)``."""
    values = np.asarray(values, dtype=float)
    bad = ~np.isfinite(values)
    if low is not None:
        bad |= values <= low
    if high is not None:
        bad |= values >= high
    if np.any(bad):
        e = int(np.flatnonzero(bad)[0])
        rng = _range_text(low, high, True, True)
        raise ParameterError(
            f"Hydrogel parameter {name} is {float(values[e])!r} on element {e} ({int(bad.sum())} bad value(s)); "
            f"it must be finite and in {rng} on every element"
        )


# --------------------------------------------------------------------------------------
# scalar physics (vectorized over phi; coefficient form)
# --------------------------------------------------------------------------------------
def _mixing_pressure_of(phi, log_solvent, a, b, c):
    """d(f(phi) V)/dV at fixed polymer content, c phi^2 + b (phi + ln(1-phi)) - a phi, from
    ``log_solvent = ln(1-phi)``."""
    P = c * phi * phi + b * (phi + log_solvent)
    if isinstance(a, np.ndarray) or a != 0.0:
        P = P - a * phi
    return P


def is_ionic(charge_fraction):
    """Whether a Donnan term is present (per-element values or a nonzero number)."""
    return isinstance(charge_fraction, np.ndarray) or charge_fraction != 0.0


def donnan_pressure(phi, charge_fraction, salt):
    """``P_ion = 2 c_s - sqrt((f phi)^2 + (2 c_s)^2)``, written as ``-(f phi)^2 / (R + 2 c_s)``
    so that excess salt (``f phi << c_s``) loses no digits to cancellation."""
    x = np.asarray(charge_fraction * phi, dtype=float)
    denominator = np.hypot(x, 2.0 * salt) + 2.0 * salt
    return -np.divide(x * x, denominator, out=np.zeros_like(denominator), where=denominator > 0)


def _donnan_slope(phi, charge_fraction, salt):
    """``dP_ion/dphi = -f^2 phi / R``."""
    x = np.asarray(charge_fraction * phi, dtype=float)
    R = np.hypot(x, 2.0 * salt)
    return -np.divide(charge_fraction * x, R, out=np.zeros_like(R), where=R > 0)


def donnan_log(phi, charge_fraction, salt):
    """``L = asinh(f phi / (2 c_s))``, or ``ln(f phi)`` without salt (0 where ``f = 0``):
    ``E_ion = V P_ion + n f L``, ``dE_ion/dphi = V f L`` at fixed ``V``, ``dE_ion/df = n L``."""
    x = np.asarray(charge_fraction * phi, dtype=float)
    if salt > 0.0:
        return np.arcsinh(x / (2.0 * salt))
    return np.log(x, out=np.zeros_like(x), where=x > 0)


def pressure_from_shared_terms(phi, log_solvent, cbrt_phi, a, b, c, d, c23, phi0, charge_fraction=0.0, salt=0.0):
    """``P = dE/dV`` from the transcendental values the energy shares with it:
    ``log_solvent = ln(1-phi)``, ``cbrt_phi = phi^(1/3)`` and ``c23 = phiref^(2/3)``.

    The one place the pressure is written: the fused energy-and-gradient kernel, the
    Hessians and the scalar helpers all evaluate it here, in this order of operations
    (a neutral gel's pressure never touches the Donnan term)."""
    P = _mixing_pressure_of(phi, log_solvent, a, b, c) + (d / phi0) * (phi / 3.0 - (2.0 / 3.0) * c23 * cbrt_phi)
    if is_ionic(charge_fraction):
        P = P + donnan_pressure(phi, charge_fraction, salt)
    return P


def _mixing_pressure(phi, a, b, c):
    """d(f(phi) V)/dV at fixed polymer content: -a phi + b (phi + ln(1-phi)) + c phi^2."""
    return _mixing_pressure_of(phi, np.log1p(-phi), a, b, c)


def element_pressure_of_phi(
    phi: ArrayLike, a: float, b: float, c: float, d: _Real, phiref: float, phi0: _Real, charge_fraction: _Real = 0.0, salt: float = 0.0
) -> _Real:
    """``P = dE/dV`` of one element as a function of its polymer fraction (coefficient form).

    ``P < 0`` means the element wants to grow.  Vectorized over ``phi`` (and over ``phi0``,
    ``d``, ``charge_fraction`` when they are arrays).  The osmotic pressure of the paper's
    Appendix is ``-P``; an ionic gel (``charge_fraction`` f, bath ``salt`` c_s) adds the
    Donnan term ``2 c_s - sqrt((f phi)^2 + (2 c_s)^2)``.
    """
    phi = np.asarray(phi, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        return pressure_from_shared_terms(phi, np.log1p(-phi), np.cbrt(phi), a, b, c, d, np.cbrt(phiref * phiref),
                                          phi0, charge_fraction, salt)


def pressure_slope(phi, a, b, c, d, phiref, phi0, charge_fraction=0.0, salt=0.0):
    """dP/dphi (coefficient form)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        elastic = (d / phi0) * (1.0 / 3.0 - (2.0 / 9.0) * np.cbrt(phiref * phiref) / np.cbrt(phi * phi))
        slope = -a - b * phi / (1.0 - phi) + 2.0 * c * phi + elastic
        if is_ionic(charge_fraction):
            slope = slope + _donnan_slope(phi, charge_fraction, salt)
        return slope


def energy_per_reference_measure(
    phi: ArrayLike, a: float, b: float, c: float, d: _Real, phiref: float, phi0: _Real, charge_fraction: _Real = 0.0, salt: float = 0.0
) -> _Real:
    """``E / V0`` of a homogeneous element at polymer fraction ``phi`` (uses ``V = phi0 V0/phi``)."""
    phi = np.asarray(phi, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        mixing = phi0 * (a * np.log(phi) + b * (1.0 / phi - 1.0) * np.log1p(-phi) + c * (1.0 - phi))
        ratio = phiref / phi
        elastic = d * (np.log(ratio) / 3.0 - np.cbrt(ratio * ratio) + 1.0)
        energy = mixing + elastic
        if is_ionic(charge_fraction):
            energy = energy + phi0 * (donnan_pressure(phi, charge_fraction, salt) / phi
                                      + charge_fraction * donnan_log(phi, charge_fraction, salt))
    return energy


def osmotic_pressure(
    phi: ArrayLike, chi: float = PAPER_PARAMETERS["chi"], phi_initial: _Real | None = None,
    phi_ref: float = PAPER_PARAMETERS["phi_ref"], elastic: float = PAPER_PARAMETERS["elastic"],
    charge_fraction: float = 0.0, salt: float = 0.0,
) -> _Real:
    """Osmotic pressure in units of ``k_B T / nu_s`` (the paper's Appendix).

    Without ``phi_initial``: the mixing part ``Pi_mix = -(phi + ln(1-phi) + chi phi^2)``.
    With ``phi_initial`` (the fraction at which the element has its reference measure): the
    total ``Pi = Pi_mix + Pi_el`` with
    ``Pi_el = (elastic/phi_initial) (phi/3 - (2/3) phi_ref^(2/3) phi^(1/3))``, i.e. minus the
    element pressure ``P = dE/dV`` of :meth:`Hydrogel.flory_rehner`.  Free swelling stops where
    ``Pi = 0``.  An ionic gel (``charge_fraction``, ``salt``) adds the Donnan pressure
    ``Pi_ion = sqrt((f phi)^2 + (2 c_s)^2) - 2 c_s`` to either.
    """
    charge_fraction, salt = _donnan_numbers(charge_fraction, salt)
    phi = np.asarray(phi, dtype=float)
    if phi_initial is None:
        P = _mixing_pressure(phi, 0.0, 1.0, chi)
        if is_ionic(charge_fraction):
            P = P + donnan_pressure(phi, charge_fraction, salt)
        return -P
    return -element_pressure_of_phi(phi, 0.0, 1.0, chi, -elastic, phi_ref, phi_initial, charge_fraction, salt)


def _donnan_numbers(charge_fraction, salt):
    """Validated scalar ``(charge_fraction, salt)``: ``f`` in [0, 1), ``c_s >= 0``."""
    f = check_parameter("charge_fraction", charge_fraction, low=0.0, high=1.0, low_open=False, valid="[0, 1)")
    s = check_parameter("salt", salt, low=0.0, low_open=False, valid="[0, inf)")
    return f, s


def _scan_grid():
    # log-spaced towards both ends of (0, 1): roots near 0 (huge swelling) and near 1
    # (collapse) are bracketed as well as those in between
    low = np.logspace(-14, np.log10(0.5), 1400)
    high = 1.0 - np.logspace(np.log10(0.5), -15, 1000)[1:]
    return np.concatenate([low, high])


_GRID = _scan_grid()


def _stable_roots(a, b, c, d, phiref, phi0, f=0.0, s=0.0):
    """Stable roots of P(phi) = 0 on (0, 1), as (phi, energy per V0) pairs."""
    from scipy.optimize import brentq

    P = element_pressure_of_phi(_GRID, a, b, c, d, phiref, phi0, f, s)
    sign = np.sign(P)
    roots = []
    for i in np.flatnonzero(sign[:-1] * sign[1:] < 0):
        lo, hi = np.log(_GRID[i]), np.log(_GRID[i + 1])
        # bracket on log(phi): scale-free near phi -> 0
        u = brentq(lambda t: float(element_pressure_of_phi(np.exp(t), a, b, c, d, phiref, phi0, f, s)), lo, hi,
                   xtol=1e-15, rtol=4 * np.finfo(float).eps, maxiter=200)
        roots.append(float(np.exp(u)))
    roots += [float(p) for p in _GRID[sign == 0]]
    # stable: d2E/dV2 = -(phi/V) dP/dphi > 0  <=>  dP/dphi < 0
    stable = [(p, float(energy_per_reference_measure(p, a, b, c, d, phiref, phi0, f, s))) for p in roots
              if pressure_slope(p, a, b, c, d, phiref, phi0, f, s) < 0]
    return stable


def free_swelling_phi(
    a: float, b: float, c: float, d: float, phiref: float, phi0: float, charge_fraction: float = 0.0, salt: float = 0.0
) -> float:
    """Equilibrium polymer fraction of a freely swelling homogeneous gel (coefficient form).

    The stable root (``d2E/dV2 > 0``) of ``dE/dV = 0`` on ``(0, 1)`` of lowest energy, found
    by scanning a log-spaced grid for sign changes and refining each with Brent's method on
    ``log(phi)``.  Raises :class:`NoEquilibriumError` when there is none (e.g. ``d > 0``,
    where elasticity drives unbounded swelling).  ``charge_fraction`` and ``salt`` add the
    Donnan term of an ionic gel.
    """
    a, b, c, d = (check_parameter(n, v) for n, v in zip("abcd", (a, b, c, d)))
    phiref = check_parameter("phiref", phiref, low=0.0)
    phi0 = check_parameter("phi0", phi0, low=0.0, high=1.0)
    f, s = _donnan_numbers(charge_fraction, salt)
    stable = _stable_roots(a, b, c, d, phiref, phi0, f, s)
    if not stable:
        ionic = f", charge_fraction={f}, salt={s}" if f else ""
        raise NoEquilibriumError(
            f"a free gel with a={a}, b={b}, c={c}, d={d}, phiref={phiref}, phi0={phi0}{ionic} has no stable "
            "swelling equilibrium with 0 < phi < 1 (dE/dV has no root where d2E/dV2 > 0); the physical "
            "form needs d = -elastic < 0"
        )
    return min(stable, key=lambda pe: pe[1])[0]


def equilibrium_phi(
    phi_initial: float, chi: float = PAPER_PARAMETERS["chi"], phi_ref: float = PAPER_PARAMETERS["phi_ref"],
    elastic: float = PAPER_PARAMETERS["elastic"], swollen: bool = False, charge_fraction: float = 0.0,
    salt: float = 0.0,
) -> float:
    """Free-swelling polymer fraction ``phi_eq`` of the physical form (see :func:`free_swelling_phi`).

    Parameters
    ----------
    phi_initial : float
        Polymer fraction of the initial (reference) state, in (0, 1).
    chi : float
        Flory-Huggins parameter.  Default: the paper's value, as for the next two.
    phi_ref : float
        Reference fraction of the network.
    elastic : float
        Relative elastic strength ``N_c alpha^3 / V0``.
    swollen : bool
        If True, demand a swollen state (``phi_eq < phi_initial``) and raise
        :class:`NoEquilibriumError` past the collapse transition, where the stable state of
        lowest energy is denser than the initial gel.
    charge_fraction, salt : float
        An ionic gel: fixed charges per monomer ``f`` in [0, 1) and the bath's salt
        concentration ``c_s >= 0`` per lattice site (ideal Donnan term; default neutral).

    Notes
    -----
    The swelling ratio is ``V_f / V_i = phi_initial / phi_eq``; for the paper's parameters and
    ``phi_initial = 0.6`` it is 5.961254451 (``phi_eq = 0.1006499563``).
    """
    phi_initial = check_parameter("phi_initial", phi_initial, low=0.0, high=1.0)
    elastic = check_parameter("elastic", elastic, low=0.0)
    chi = check_parameter("chi", chi)
    phi = free_swelling_phi(0.0, 1.0, chi, -elastic, phi_ref, phi_initial, charge_fraction, salt)
    if swollen and phi >= phi_initial:
        raise NoEquilibriumError(
            f"chi = {chi} is past the collapse transition for phi_initial = {phi_initial}: the stable state "
            f"of lowest energy has phi = {phi:.6g} >= phi_initial (the gel shrinks instead of swelling); "
            "lower chi or raise the elastic strength"
        )
    return phi


def swelling_ratio(
    phi_initial: float, chi: float = PAPER_PARAMETERS["chi"], phi_ref: float = PAPER_PARAMETERS["phi_ref"],
    elastic: float = PAPER_PARAMETERS["elastic"], charge_fraction: float = 0.0, salt: float = 0.0,
) -> float:
    """Free volumetric swelling ratio ``r_sw = V_f / V_i = phi_initial / phi_eq``."""
    return float(phi_initial) / equilibrium_phi(phi_initial, chi, phi_ref, elastic,
                                                charge_fraction=charge_fraction, salt=salt)


def phi0_for_swelling_ratio(
    r_sw: float, chi: float = PAPER_PARAMETERS["chi"], phi_ref: float = PAPER_PARAMETERS["phi_ref"],
    elastic: float = PAPER_PARAMETERS["elastic"], charge_fraction: float = 0.0, salt: float = 0.0,
) -> float:
    """The initial polymer fraction ``phi_initial`` whose free swelling ratio is ``r_sw``.

    Solves ``P(phi_initial / r_sw; phi_initial) = 0`` for the swollen fraction (the elastic
    term scales with ``V0``, so ``phi_eq`` itself depends on ``phi_initial``) and checks that
    this root is the stable equilibrium :func:`equilibrium_phi` picks (an ionic gel's Donnan
    term included).
    """
    from scipy.optimize import brentq

    r = check_parameter("r_sw", r_sw, low=1.0, valid="(1, inf)")
    chi = check_parameter("chi", chi)
    phi_ref = check_parameter("phi_ref", phi_ref, low=0.0)
    elastic = check_parameter("elastic", elastic, low=0.0)
    f, s = _donnan_numbers(charge_fraction, salt)
    c23 = np.cbrt(phi_ref * phi_ref)

    def residual(t):  # r * phi * P(phi; phi0 = r phi), in terms of t = log(phi)
        phi = np.exp(t)
        P = _mixing_pressure(phi, 0.0, 1.0, chi)
        if f:
            P = P + donnan_pressure(phi, f, s)
        return float(r * phi * P - elastic * (phi / 3 - (2 / 3) * c23 * np.cbrt(phi)))

    grid = np.log(np.logspace(-14, np.log10((1.0 - 1e-15) / r), 2000))
    values = np.array([residual(t) for t in grid])
    found = []
    for i in np.flatnonzero(np.sign(values[:-1]) * np.sign(values[1:]) < 0):
        phi = float(np.exp(brentq(residual, grid[i], grid[i + 1], xtol=1e-15, rtol=4 * np.finfo(float).eps)))
        phi0 = r * phi
        try:
            if abs(equilibrium_phi(phi0, chi, phi_ref, elastic, charge_fraction=f, salt=s) / phi - 1.0) < 1e-8:
                found.append(phi0)
        except NoEquilibriumError:
            continue
    if not found:
        largest: float | str
        try:
            largest = swelling_ratio(1.0 - 1e-12, chi, phi_ref, elastic, charge_fraction=f, salt=s)
            largest = f"; the largest reachable ratio (phi_initial -> 1) is about {largest:.6g}"
        except NoEquilibriumError:
            largest = ""
        raise NoEquilibriumError(
            f"no initial fraction phi_initial in (0, 1) swells freely by r_sw = {r} with chi = {chi}, "
            f"phi_ref = {phi_ref}, elastic = {elastic}{largest}; a lower elastic strength or phi_ref swells more"
        )
    return min(found)
