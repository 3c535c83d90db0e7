"""A smooth, local barrier that keeps a functional's integrand above a bound.

``Barrier(f, gap, stiffness)`` turns a one-sided constraint ``f_e >= target`` (an obstacle's
level set at each vertex, say) into an energy that is zero wherever ``c = f_e - target`` is
at least ``gap``, grows without bound as ``c -> 0`` and is ``+inf`` at or past the bound:

    stiffness * B(c / gap),   B(s) = -(s - 1)^2 ln s  for 0 < s < 1,  0 for s >= 1

``B`` is twice continuously differentiable (the clamped log barrier of incremental
potential contact), so Newton's method sees a smooth, unconstrained problem whose iterates
never cross the bound: a line search simply rejects the infinite energy.  Only elements
closer than ``gap`` contribute, so the cost is local.  Newton uses it to find which contacts
are active before it enforces them exactly (see :mod:`shapeopt.optimize.contact`); it is
also a functional like any other.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from .._typing import FloatArray

from ..errors import FunctionalError, ParameterError
from .base import Functional

if TYPE_CHECKING:
    from ..mesh.mesh import Mesh
    from ..selection import Selection

__all__ = ["Barrier"]


def barrier_terms(s: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
    """``B(s)``, ``B'(s)`` and ``B''(s)`` (``inf``/``nan`` for ``s <= 0``)."""
    s = np.asarray(s, dtype=float)
    B = np.zeros_like(s)
    dB = np.zeros_like(s)
    d2B = np.zeros_like(s)
    inside = (s > 0) & (s < 1)
    t = s[inside]
    log = np.log(t)
    B[inside] = -((t - 1.0) ** 2) * log
    dB[inside] = -2.0 * (t - 1.0) * log - (t - 1.0) ** 2 / t
    d2B[inside] = -2.0 * log - 4.0 * (t - 1.0) / t + (t - 1.0) ** 2 / (t * t)
    past = ~(s > 0)
    B[past] = np.inf
    dB[past] = np.nan
    d2B[past] = np.nan
    return B, dB, d2B


class Barrier(Functional):
    """Barrier energy keeping ``functional``'s integrand at least ``target`` (see module).

    Parameters
    ----------
    functional : Functional
        Any functional with element kernels (values, gradients; Hessians for Newton), e.g.
        an obstacle's level-set ScalarPotential.
    gap : float
        Distance (in units of the integrand) below which the barrier acts.
    stiffness : float
        Energy scale of the barrier.
    target : float
        The bound (the constraint is ``integrand >= target``).
    """

    def __init__(self, functional: Functional, gap: float = 1e-3, stiffness: float = 1.0, target: float = 0.0) -> None:
        if not isinstance(functional, Functional):
            raise ParameterError(f"Barrier needs a shapeopt Functional, got {type(functional).__name__}")
        for name, value in (("gap", gap), ("stiffness", stiffness)):
            if not (np.isfinite(value) and value > 0):
                raise ParameterError(f"Barrier {name} must be a finite number > 0, got {value!r}")
        self.functional = functional
        self.gap = float(gap)
        self.stiffness = float(stiffness)
        self.target = float(target)
        self.fields = functional.fields

    def element_grade(self, mesh: Mesh) -> int:
        return self.functional.element_grade(mesh)

    def default_selection(self, mesh: Mesh) -> Selection | None:
        return self.functional.default_selection(mesh)

    def element_data(self, mesh, grade):
        return self.functional.element_data(mesh, grade)

    @property
    def has_hessian(self) -> bool:
        return self.functional.has_hessian

    def _scaled(self, values):
        return (values - self.target) / self.gap

    def element_values(self, el):
        B, _, _ = barrier_terms(self._scaled(self.functional.element_values(el)))
        return self.stiffness * B

    def element_gradients(self, el):
        values, grads = self.functional.element_gradients(el)
        B, dB, _ = barrier_terms(self._scaled(values))
        with np.errstate(invalid="ignore"):
            return self.stiffness * B, grads * (self.stiffness * dB / self.gap)[:, None, None]

    def element_hessians(self, el):
        values, grads = self.functional.element_gradients(el)
        _, dB, d2B = barrier_terms(self._scaled(values))
        try:
            H = self.functional.element_hessians(el)
        except FunctionalError:
            raise FunctionalError(f"Barrier of {type(self.functional).__name__} needs its Hessian kernel") from None
        n = grads.shape[0]
        flat = grads.reshape(n, -1)
        outer = (flat[:, :, None] * flat[:, None, :]).reshape(H.shape)
        with np.errstate(invalid="ignore"):
            return self.stiffness * ((d2B / self.gap**2)[:, None, None, None, None] * outer
                                     + (dB / self.gap)[:, None, None, None, None] * H)

    def __repr__(self):
        return f"Barrier({self.functional!r}, gap={self.gap:g}, stiffness={self.stiffness:g})"
