"""Physical energies built from geometry: surface tension and gravity."""

from __future__ import annotations

import numbers

import numpy as np
from numpy.typing import ArrayLike

from .._typing import FloatArray

from ..errors import ParameterError
from ..mesh import measure as _m
from .base import Functional

__all__ = ["SurfaceTension", "Gravity"]


def _finite(name, value):
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a number, got {value!r}") from None
    if not np.isfinite(v):
        raise ParameterError(f"{name} must be finite, got {value!r}")
    return v


class SurfaceTension(Functional):
    """``sigma`` times the measure of the boundary (area of a body's surface in 3D, perimeter
    of a region in 2D).

    Acts on the faces of the top grade; without a selection it takes the boundary faces,
    so ``prob.add_energy(SurfaceTension(0.1))`` on a tetrahedral gel is its surface energy.
    """

    def __init__(self, sigma: float = 1.0) -> None:
        self.sigma: float = _finite("sigma", sigma)

    def element_grade(self, mesh):
        return max(mesh.max_grade - 1, 0)

    def prepare(self, mesh, grade):
        """The boundary selection, the default one."""
        from ..selection import Selection

        return {"boundary": Selection(mesh, boundary=True)}

    def default_selection(self, mesh):
        return self.prepared(mesh)["boundary"]

    def element_values(self, el):
        return self.sigma * _m.measure_T(el.scratch_XT())

    def element_gradients(self, el):
        value, GT = _m.measure_gradient_T(el.scratch_XT())
        return self.sigma * value, (self.sigma * GT).transpose(2, 1, 0)

    def element_hessians(self, el):
        return self.sigma * _m.measure_hessian(el.X)


class Gravity(Functional):
    """Gravitational potential energy ``integral of density * g . x`` over the top grade.

    Parameters
    ----------
    density : float
        Mass per unit measure (volume in 3D, area in 2D).
    g : float or array_like
        A number is the strength of gravity pulling towards -x_last (the energy is
        ``density * g * height``).  A vector is the gravitational acceleration itself
        (e.g. ``(0, 0, -9.81)``) and the energy is ``-density * g . x``.
    """

    def __init__(self, density: float = 1.0, g: float | ArrayLike = 9.81) -> None:
        self.g: float | FloatArray
        self._up: FloatArray | None
        self.density: float = _finite("density", density)
        if isinstance(g, numbers.Number):
            self.g = _finite("g", g)
            self._up = None
        else:
            vec = np.asarray(g, dtype=float)
            if vec.ndim != 1 or not np.all(np.isfinite(vec)):
                raise ParameterError(f"g must be a number or a finite vector, got {g!r}")
            self.g = vec
            self._up = -vec

    def _weight(self, dim):
        """The vector w with energy density ``density * w . x``."""
        if self._up is None:
            w = np.zeros(dim)
            w[-1] = self.g
            return self.density * w
        if self._up.shape[0] != dim:
            raise ParameterError(f"g has {self._up.shape[0]} components, the mesh is {dim}D")
        return self.density * self._up

    def element_values(self, el):
        w = self._weight(el.X.shape[2])
        return _m.measure(el.X) * (el.X.mean(axis=1) @ w)

    def element_gradients(self, el):
        w = self._weight(el.X.shape[2])
        kp1 = el.X.shape[1]
        m, dm = _m.measure_gradient(el.X)
        h = el.X.mean(axis=1) @ w
        grad = dm * h[:, None, None] + (m / kp1)[:, None, None] * w[None, None, :]
        return m * h, grad

    def element_hessians(self, el):
        w = self._weight(el.X.shape[2])
        kp1 = el.X.shape[1]
        _, dm = _m.measure_gradient(el.X)
        h = el.X.mean(axis=1) @ w
        H = _m.measure_hessian(el.X) * h[:, None, None, None, None]
        # d2(m h) = h d2m + dm (x) dh + dh (x) dm, with dh/dx_bj = w_j / (k+1) for every b
        H += np.einsum("nai,j->naij", dm, w / kp1)[:, :, :, None, :]
        H += np.einsum("i,nbj->nibj", w / kp1, dm)[:, None, :, :, :]
        return H
