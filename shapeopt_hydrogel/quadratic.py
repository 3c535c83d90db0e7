"""The hydrogel on quadratic tetrahedra: Flory–Rehner and the network's shear, point by point.

:class:`~shapeopt_hydrogel.hydrogel.Hydrogel` charges each linear element by its volume
alone, ``E(V, V0)``.  That law is homogeneous of degree one in ``(V, V0)`` (an element twice
as large has twice the energy at the same swelling), so the same law read at a quadrature
point of a quadratic element, with the point's current and reference measures

    V_q = weight_q * det G_q,     V0_q = weight_q * |det G0_q|,

is the continuum energy density ``e(J) dV0`` with ``J = det F`` integrated by the rule: the
mixing and the isotropic network of the paper, on curved elements whose deformation is
quadratic.  The network's shear (:class:`~shapeopt_hydrogel.shear.NetworkShear`) becomes
``mu V0_q (|F|^2 / 3 - J^(2/3))`` with ``F = G G0^-1``, zero for pure swelling.

Both are in one functional so that the convex model of the Hessian (each element's block
projected onto the positive semidefinite cone) is taken of their sum, as the linear elements'
blocks of gel and shear are summed before their projection.
"""

from __future__ import annotations

import numpy as np

from shapeopt.errors import ParameterError
from shapeopt.field import Field
from shapeopt.functionals.quadratic import QuadraticFunctional
from shapeopt.mesh.quadratic import QuadraticTetrahedra, cofactor3, det3, det3_hessian

from .hydrogel import Hydrogel

__all__ = ["QuadraticHydrogel"]


class _Points:
    """The quadrature points in the form the gel's pointwise law reads them."""

    fields = ()

    def __init__(self, V0):
        self.data = {"V0": V0}


class QuadraticHydrogel(QuadraticFunctional):
    """A :class:`~shapeopt_hydrogel.hydrogel.Hydrogel`'s energy on quadratic tetrahedra, with
    the network's shear stiffness (see the module docstring).

    Parameters
    ----------
    gel : Hydrogel
        The gel whose coefficients (numbers, not Fields) define the law.
    elements : QuadraticTetrahedra
    shear_modulus : float
        The network's shear modulus per reference volume (0: none;
        ``NetworkShear.for_gel(gel).modulus`` for the paper's network, times the study's
        ``network_scale``).
    """

    def __init__(self, gel: Hydrogel, elements: QuadraticTetrahedra, shear_modulus: float = 0.0) -> None:
        super().__init__(elements)
        if not isinstance(gel, Hydrogel):
            raise ParameterError(f"QuadraticHydrogel needs a Hydrogel for its law, got {type(gel).__name__}")
        fields = [name for name in ("phi0", "d", "charge_fraction") if isinstance(getattr(gel, name), Field)]
        if fields:
            raise ParameterError(f"QuadraticHydrogel takes a gel of uniform coefficients; {', '.join(fields)} "
                                 "vary by element (use the linear Hydrogel for a graded gel)")
        mu = float(shear_modulus)
        if not (np.isfinite(mu) and mu >= 0.0):
            raise ParameterError(f"shear_modulus must be finite and >= 0, got {shear_modulus!r}")
        self.gel = gel
        self.shear_modulus = mu
        q = elements
        self._V0 = q.reference_measures
        self._points = _Points(q.reference_measures.ravel())
        self._signed_weights = q.weights * q.sign[:, None]  # (n, q)
        G0inv = q.reference_inverses
        self._G0inv = G0inv
        self._A = np.einsum("nqjb,nqlb->nqjl", G0inv, G0inv)  # G0^-1 G0^-T

    def _state(self, G):
        cof = cofactor3(G)
        detG = det3(G)
        V = self._signed_weights * detG
        with np.errstate(divide="ignore", invalid="ignore"):
            phi = self.gel.phi0 * self._V0 / V
        ok = (V > 0) & (phi < 1.0)
        return cof, detG, V, phi, ok

    def _shear_parts(self, G, V):
        with np.errstate(divide="ignore", invalid="ignore"):
            F = np.einsum("nqij,nqjk->nqik", G, self._G0inv)
            J23 = np.cbrt(V / self._V0) ** 2
        return F, J23

    def point_gradients(self, G):
        cof, detG, V, phi, ok = self._state(G)
        shape = V.shape
        E, P = self.gel._energy(self._points, V.ravel(), phi.ravel(), ok.ravel(), with_pressure=True)
        E, P = E.reshape(shape), P.reshape(shape)
        dW = (P * self._signed_weights)[:, :, None, None] * cof
        mu = self.shear_modulus
        if mu:
            F, J23 = self._shear_parts(G, V)
            with np.errstate(divide="ignore", invalid="ignore"):
                E = E + mu * self._V0 * (np.einsum("nqij,nqij->nq", F, F) / 3.0 - J23)
                GinvT = cof / detG[:, :, None, None]
                dW = dW + (2.0 / 3.0) * (mu * self._V0)[:, :, None, None] * (
                    np.einsum("nqik,nqjk->nqij", F, self._G0inv) - J23[:, :, None, None] * GinvT)
            E = np.where(ok, E, np.inf)
        return E, dW

    def point_hessians(self, G):
        cof, detG, V, phi, ok = self._state(G)
        shape = V.shape
        P, dPdV = self.gel._pressure_and_slope(self._points, V.ravel(), phi.ravel(), ok.ravel())
        P, dPdV = P.reshape(shape), dPdV.reshape(shape)
        w = self._signed_weights
        H = (dPdV * w * w)[:, :, None, None, None, None] * np.einsum("nqij,nqkl->nqijkl", cof, cof)
        H += (P * w)[:, :, None, None, None, None] * det3_hessian(G)
        mu = self.shear_modulus
        if mu:
            F, J23 = self._shear_parts(G, V)
            with np.errstate(divide="ignore", invalid="ignore"):
                Ginv = np.swapaxes(cof, -1, -2) / detG[:, :, None, None]
            m = mu * self._V0
            eye = np.eye(3)
            H += (2.0 / 3.0) * m[:, :, None, None, None, None] * np.einsum("ik,nqjl->nqijkl", eye, self._A)
            H -= (4.0 / 9.0) * (m * J23)[:, :, None, None, None, None] * np.einsum("nqji,nqlk->nqijkl", Ginv, Ginv)
            H += (2.0 / 3.0) * (m * J23)[:, :, None, None, None, None] * np.einsum("nqjk,nqli->nqijkl", Ginv, Ginv)
        return H
