"""The magnetic energy of a weakly magnetizable body in an applied field.

A body of volume susceptibility ``chi`` (``|chi| << 1``: water and hydrogels are diamagnetic,
``chi ~ -9e-6``; paramagnetic salts have ``chi > 0``) placed in an applied field ``B(x)``
magnetizes to ``M = chi B / mu0`` and has, to first order in ``chi``, the energy

    E = -chi / (2 mu0) * integral over the body of |B(x)|^2 dV.

A paramagnetic body (``chi > 0``) is pulled towards strong field, a diamagnetic one pushed
away from it: the force density is ``f = (chi / (2 mu0)) grad |B|^2``.

The applied field is affine, ``B(x) = B0 + G (x - origin)``: a uniform field plus a uniform
gradient, the field near the centre of a magnet's gap or of an anti-Helmholtz pair.  Outside
the currents that make it, ``curl B = 0`` and ``div B = 0``, so ``G`` is symmetric and
traceless; the constructor checks both.

Per element (a k-simplex with vertices ``x_a`` and measure ``V``) ``|B|^2`` is a quadratic
polynomial, integrated exactly by

    integral of |B|^2 dV = V / ((k+1)(k+2)) * (sum_a |B_a|^2 + |sum_a B_a|^2),   B_a = B(x_a),

so the energy of a mesh is exact for its polyhedron, and its gradient and Hessian are the
derivatives of this closed form.
"""

import numpy as np

from shapeopt.errors import FunctionalError, ParameterError
from shapeopt.functionals.base import Functional
from shapeopt.mesh import measure

__all__ = ["MU0", "MagneticEnergy"]

#: The magnetic constant in SI units (T m / A); pass ``mu0=1.0`` for reduced units.
MU0 = 4e-7 * np.pi


def _finite_number(name, value):
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"MagneticEnergy {name} must be a number, got {value!r}") from None
    if not np.isfinite(number):
        raise ParameterError(f"MagneticEnergy {name} must be finite, got {value!r}")
    return number


def _finite_array(name, value, ndim):
    array = np.array(value, dtype=float)
    if array.ndim != ndim or not np.all(np.isfinite(array)):
        shape = "a vector" if ndim == 1 else "a square matrix"
        raise ParameterError(f"MagneticEnergy {name} must be {shape} of finite numbers, got {value!r}")
    return array


class MagneticEnergy(Functional):
    """``-chi / (2 mu0) * integral of |B0 + G (x - origin)|^2`` over the top-grade elements.

    Parameters
    ----------
    susceptibility : float
        The body's volume susceptibility ``chi`` (dimensionless; negative for a diamagnet).
    field : array_like, shape (dim,)
        ``B0``, the applied field at ``origin``.
    field_gradient : array_like, shape (dim, dim), optional
        ``G[i, j] = dB_i / dx_j``, symmetric and traceless; zero (a uniform field) by default.
    origin : array_like, shape (dim,), optional
        Where the field equals ``B0``; the coordinate origin by default.
    mu0 : float
        The magnetic constant in the units of the field and the lengths (SI by default).
    """

    def __init__(self, susceptibility, field, field_gradient=None, origin=None, mu0=MU0):
        self.susceptibility = _finite_number("susceptibility", susceptibility)
        self.mu0 = _finite_number("mu0", mu0)
        if self.mu0 <= 0.0:
            raise ParameterError(f"MagneticEnergy mu0 must be positive, got {mu0!r}")
        self.field = _finite_array("field", field, ndim=1)
        dim = self.field.shape[0]
        if field_gradient is None:
            field_gradient = np.zeros((dim, dim))
        self.field_gradient = _finite_array("field_gradient", field_gradient, ndim=2)
        self.origin = np.zeros(dim) if origin is None else _finite_array("origin", origin, ndim=1)
        if self.field_gradient.shape != (dim, dim) or self.origin.shape != (dim,):
            raise ParameterError(
                f"MagneticEnergy field has {dim} components, so field_gradient must be ({dim}, {dim}) and origin "
                f"({dim},); got {self.field_gradient.shape} and {self.origin.shape}"
            )
        G = self.field_gradient
        tolerance = 1e-10 * max(float(np.max(np.abs(G))), 1e-300)
        if np.max(np.abs(G - G.T)) > tolerance:
            raise ParameterError("MagneticEnergy field_gradient must be symmetric: an applied field has curl B = 0")
        if abs(np.trace(G)) > tolerance:
            raise ParameterError("MagneticEnergy field_gradient must be traceless: a magnetic field has div B = 0")

    # -- the field ------------------------------------------------------------------------
    def field_at(self, points):
        """The applied field ``B(x)`` at ``points`` ``(..., dim)``."""
        return self.field + (np.asarray(points, dtype=float) - self.origin) @ self.field_gradient.T

    def force_density(self, points):
        """The magnetic force per unit volume ``(chi / (2 mu0)) grad |B|^2 = (chi / mu0) G^T B``
        at ``points`` ``(..., dim)``."""
        return (self.susceptibility / self.mu0) * (self.field_at(points) @ self.field_gradient)

    # -- the kernels ----------------------------------------------------------------------
    def _check_dimension(self, el):
        if el.X.shape[2] != self.field.shape[0]:
            raise FunctionalError(
                f"MagneticEnergy has a {self.field.shape[0]}-component field, the mesh is {el.X.shape[2]}-dimensional"
            )

    def _scale(self, el):
        """``-chi / (2 mu0)`` times the quadrature weight ``1 / ((k+1)(k+2))``."""
        vertices_per_element = el.X.shape[1]
        return -self.susceptibility / (2.0 * self.mu0) / (vertices_per_element * (vertices_per_element + 1))

    def _field_sums(self, el):
        """The field at every vertex of every element ``(n, k+1, dim)``, the sum
        ``sum_a |B_a|^2 + |sum_a B_a|^2`` ``(n,)`` and its gradient ``(n, k+1, dim)``."""
        B = self.field_at(el.X)
        field_sum = B.sum(axis=1)
        squares = np.einsum("nai,nai->n", B, B) + np.einsum("ni,ni->n", field_sum, field_sum)
        squares_gradient = 2.0 * (B + field_sum[:, None, :]) @ self.field_gradient
        return squares, squares_gradient

    def element_values(self, el):
        self._check_dimension(el)
        squares, _ = self._field_sums(el)
        return self._scale(el) * measure.measure(el.X) * squares

    def element_gradients(self, el):
        self._check_dimension(el)
        squares, squares_gradient = self._field_sums(el)
        size, size_gradient = measure.measure_gradient(el.X)
        scale = self._scale(el)
        gradients = scale * (size_gradient * squares[:, None, None] + size[:, None, None] * squares_gradient)
        return scale * size * squares, gradients

    def element_hessians(self, el):
        self._check_dimension(el)
        squares, squares_gradient = self._field_sums(el)
        size, size_gradient = measure.measure_gradient(el.X)
        vertices_per_element = el.X.shape[1]
        G = self.field_gradient
        # d2(V S) = S d2V + dV (x) dS + dS (x) dV + V d2S, with d2S / dx_a dx_b = 2 (1 + delta_ab) G^T G
        H = measure.measure_hessian(el.X) * squares[:, None, None, None, None]
        H += np.einsum("naj,nbl->najbl", size_gradient, squares_gradient)
        H += np.einsum("naj,nbl->najbl", squares_gradient, size_gradient)
        vertex_coupling = 1.0 + np.eye(vertices_per_element)
        H += np.einsum("n,ab,jl->najbl", size, vertex_coupling, 2.0 * G.T @ G)
        return self._scale(el) * H
