"""The linear theory of a gel sphere's swelling kinetics (Tanaka and Fillmore, with the shear
of the free surface): what a gradient flow of the gel must reproduce when it swells a little.

A gel whose network rubs on its solvent with friction ``f`` per unit volume relaxes by
``f du/dt = div(sigma)`` (the gradient flow of its free energy through
:class:`shapeopt.Friction`).  Linearised about the swollen equilibrium (radius ``a``, bulk
modulus ``K``, shear modulus ``mu`` there), a radial displacement ``w`` from it obeys the
diffusion equation ``dw/dt = D d/dr (r^-2 d(r^2 w)/dr)`` with ``D = (K + 4 mu / 3) / f``, and the
free surface is stress free: ``sigma_rr(a) = 0``.  Its modes are ``j1(x_n r / a)`` decaying
as ``exp(-x_n^2 D t / a^2)`` (``j0``, ``j1`` spherical Bessel functions), where the stress-free
condition reads

    (K + 4 mu / 3) x j0(x) = 4 mu j1(x).

Without shear in that condition (``mu << K``) its roots are ``x_n = n pi`` and the radius
follows Tanaka and Fillmore's series

    (a(t) - a) / (a(0) - a) = (6 / pi^2) sum_n n^-2 exp(-n^2 t / tau),   tau = a^2 / (pi^2 D).

A network with shear stiffness holds the surface back: the roots move below ``n pi`` (the
first to ``x_1 < pi``, a slower approach), and the weights of the modes change with them.
:func:`swelling_relaxation` sums the corrected series; with ``mu = 0`` it is Tanaka and
Fillmore's (docs/kinetics.md has the derivation).

The moduli are those of the gel's own energy at its free equilibrium
(:func:`equilibrium_moduli`): ``K = -phi dP/dphi`` of the Flory–Rehner pressure, and
``mu = (2/3) G / lambda`` of a neo-Hookean network of modulus ``G`` per reference volume
(:class:`~shapeopt_hydrogel.shear.NetworkShear`) swollen by ``lambda`` in length.  The
friction per current volume is ``f / J`` for a friction ``f`` per reference volume.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from shapeopt.errors import ParameterError

__all__ = ["LinearSwelling", "surface_roots", "mode_weights", "equilibrium_moduli", "linear_swelling",
           "tanaka_fillmore"]


def _surface_condition(x, K, mu):
    """``x^2 ((K + 4 mu / 3) x j0(x) - 4 mu j1(x))``, free of the poles at ``x = 0``."""
    return (K + 4.0 * mu / 3.0) * x**2 * np.sin(x) - 4.0 * mu * (np.sin(x) - x * np.cos(x))


def surface_roots(K: float, mu: float, terms: int) -> np.ndarray:
    """The first ``terms`` positive roots ``x_n`` of the stress-free condition
    ``(K + 4 mu / 3) x j0(x) = 4 mu j1(x)`` (``n pi`` when ``mu = 0``); one lies in each
    ``((n - 1) pi, n pi]``."""
    from scipy.optimize import brentq

    K, mu = float(K), float(mu)
    if not K > 0 or mu < 0:
        raise ParameterError(f"the moduli must have K > 0 and mu >= 0, got K {K!r}, mu {mu!r}")
    n = np.arange(1, int(terms) + 1)
    if mu == 0.0:
        return n * np.pi
    roots = []
    for k in n:
        # the condition is sign-definite near both ends of ((k-1) pi, k pi]; bracket inside
        lo, hi = (k - 1) * np.pi + 1e-9, k * np.pi
        grid = np.linspace(lo, hi, 64)
        values = _surface_condition(grid, K, mu)
        change = np.flatnonzero(np.sign(values[:-1]) != np.sign(values[1:]))
        if change.size == 0:
            raise ParameterError(f"no root of the surface condition in ({k - 1} pi, {k} pi] for K {K:g}, mu {mu:g}")
        i = change[0]
        roots.append(brentq(_surface_condition, grid[i], grid[i + 1], args=(K, mu), xtol=1e-14, rtol=1e-15))
    return np.array(roots)


def mode_weights(roots: np.ndarray) -> np.ndarray:
    """The weights ``c_n`` of the modes in the radius's relaxation from a uniform dilation:
    ``(a(t) - a) / (a(0) - a) = sum c_n exp(-x_n^2 D t / a^2)``, with
    ``c_n = j1(x_n) <s, j1(x_n s)> / <j1(x_n s), j1(x_n s)>`` in ``<u, v> = int_0^1 s^2 u v ds``
    (the modes are orthogonal in that product for every surface condition of this form).
    Both products in closed form: ``<s, j1(x s)> = j2(x) / x`` (from
    ``d(z^3 j2(z))/dz = z^3 j1(z)``) and ``<j1, j1> = (j1(x)^2 - j0(x) j2(x)) / 2`` (Lommel).
    For ``x_n = n pi`` they are ``6 / (n pi)^2``."""
    from scipy.special import spherical_jn

    x = np.asarray(roots, dtype=float)
    j0, j1, j2 = (spherical_jn(n, x) for n in (0, 1, 2))
    return j1 * (j2 / x) / (0.5 * (j1 * j1 - j0 * j2))


@dataclass(frozen=True)
class LinearSwelling:
    """The linear swelling kinetics of a gel sphere (module docstring).

    Attributes
    ----------
    K, mu : float
        Bulk and shear modulus at the swollen equilibrium (energy per current volume).
    friction : float
        The friction per current volume there.
    radius : float
        The equilibrium radius ``a``.
    terms : int
        Modes summed.
    """

    K: float
    mu: float
    friction: float
    radius: float
    terms: int = 400

    @property
    def diffusion(self) -> float:
        """The collective diffusion constant ``D = (K + 4 mu / 3) / f``."""
        return (self.K + 4.0 * self.mu / 3.0) / self.friction

    @property
    def tau(self) -> float:
        """Tanaka and Fillmore's time ``a^2 / (pi^2 D)`` (the slowest mode's without shear)."""
        return self.radius**2 / (np.pi**2 * self.diffusion)

    @cached_property
    def roots(self) -> np.ndarray:
        return surface_roots(self.K, self.mu, self.terms)

    @cached_property
    def weights(self) -> np.ndarray:
        return mode_weights(self.roots)

    @property
    def slowest_time(self) -> float:
        """The time of the slowest mode, ``a^2 / (x_1^2 D)`` (``tau`` without shear)."""
        return self.radius**2 / (self.roots[0] ** 2 * self.diffusion)

    def relaxation(self, t) -> np.ndarray:
        """``(a(t) - a) / (a(0) - a)`` at the times ``t`` (also the volume's, to first order)."""
        t = np.asarray(t, dtype=float)
        rates = self.roots**2 * self.diffusion / self.radius**2
        return np.exp(-np.multiply.outer(t, rates)) @ self.weights

    def half_time(self) -> float:
        """The time at which half of the radius's change is done."""
        from scipy.optimize import brentq

        hi = self.slowest_time
        while self.relaxation(hi) > 0.5:
            hi *= 2.0
        return float(brentq(lambda t: self.relaxation(t) - 0.5, 0.0, hi, xtol=1e-14 * hi))


def tanaka_fillmore(t, tau: float, terms: int = 400) -> np.ndarray:
    """Tanaka and Fillmore's series ``(6 / pi^2) sum_n n^-2 exp(-n^2 t / tau)``."""
    n = np.arange(1, int(terms) + 1)
    return np.exp(-np.multiply.outer(np.asarray(t, dtype=float), n**2) / tau) @ (6.0 / (np.pi * n) ** 2)


def equilibrium_moduli(gel, shear_modulus: float = 0.0) -> tuple[float, float, float]:
    """``(K, mu, J)`` of a homogeneous :class:`~shapeopt_hydrogel.hydrogel.Hydrogel` at its
    free equilibrium: the bulk modulus ``K = -phi dP/dphi`` of its pressure, the shear
    modulus ``mu = (2/3) G / J^(1/3)`` of a :class:`~shapeopt_hydrogel.shear.NetworkShear`
    of modulus ``G`` per reference volume (0: none), and the volume ratio ``J``."""
    from .thermodynamics import free_swelling_phi, pressure_slope

    values = [getattr(gel, name) for name in ("a", "b", "c", "d", "phiref", "phi0")]
    if any(np.ndim(getattr(v, "values", v)) for v in values) or getattr(gel, "is_ionic", False):
        raise ParameterError("the linear theory is for a homogeneous, neutral gel (one number per parameter)")
    a, b, c, d, phiref, phi0 = (float(v) for v in values)
    phi = free_swelling_phi(a, b, c, d, phiref, phi0)
    K = -phi * float(pressure_slope(phi, a, b, c, d, phiref, phi0))
    J = phi0 / phi
    mu = (2.0 / 3.0) * float(shear_modulus) / np.cbrt(J)
    return K, mu, J


def linear_swelling(gel, friction: float, radius: float, shear_modulus: float = 0.0, terms: int = 400) -> LinearSwelling:
    """The :class:`LinearSwelling` of a ball of ``gel`` with reference ``radius``, a friction
    ``friction`` per reference volume (:class:`shapeopt.Friction`'s coefficient) and a network
    shear modulus ``shear_modulus`` per reference volume (``NetworkShear.modulus`` times its
    prefactor; 0: none), linearised about its free equilibrium."""
    K, mu, J = equilibrium_moduli(gel, shear_modulus)
    if not friction > 0:
        raise ParameterError(f"the friction must be positive, got {friction!r}")
    return LinearSwelling(K=K, mu=mu, friction=float(friction) / J, radius=float(radius) * np.cbrt(J), terms=terms)
