"""Functionals of fields: ``GradSq`` (Dirichlet energy) and ``NormSq`` (nodal norm squared).

GradSq on a k-simplex with edge vectors ``E = X[1:] - X[0]`` (shape ``(k, dim)``), Gram
matrix ``G = E E^T``, measure ``m`` and field differences ``D = phi[1:] - phi[0]`` (shape
``(k, c)`` over the ``c`` flattened field components): the piecewise-linear field has the
(tangential) gradient ``E^T G^-1 D``, so

    e = m |grad phi|^2 = m tr(D^T G^-1 D) = m q.

Derivatives: ``de/dD = 2 m G^-1 D``; with ``W = G^-1 D D^T G^-1``,
``dq/dE = -2 W E`` and ``dm/dE = m G^-1 E``, hence ``de/dE = q dm/dE - 2 m W E``, spread to
the vertices by ``d/dX_0 = -sum_a d/dE_a``.  The Hessian is
``q d2m + dm (x) dq + dq (x) dm + m d2q`` with ``P = G^-1 E``, ``Pi = E^T P``,
``Q = E^T W E`` and

    d2q / dE_ai dE_bj = -2 [W_ab (delta_ij - Pi_ij) - Ginv_ab Q_ij - P_aj (WE)_bi - (WE)_aj P_bi].  This covers triangles and tetrahedra (as Morpho
does) and also edges and triangles embedded in higher dimensions.
"""

from __future__ import annotations

import numpy as np

from ..errors import FieldError, ParameterError
from ..field import Field
from ..mesh import measure as _m
from .base import Functional

__all__ = ["GradSq", "NormSq"]


def _spread(dE):
    """Derivative w.r.t. edge quantities ``(n, k, ...)`` -> w.r.t. the k+1 vertices."""
    return np.concatenate([-dE.sum(axis=1, keepdims=True), dE], axis=1)


def _spread_hessian(HE):
    """Hessian w.r.t. edge vectors ``(n, k, d, k, d)`` -> w.r.t. vertices, ``D^T HE D`` with
    ``D = [-1 | I]`` the map from vertices to edge vectors."""
    k = HE.shape[1]
    D = np.concatenate([-np.ones((k, 1)), np.eye(k)], axis=1)  # (k, k+1)
    return np.einsum("ca,ncidj,db->naibj", D, HE, D)


def _check_field(field, name):
    if not isinstance(field, Field):
        raise ParameterError(f"{name} needs a shapeopt.Field, got {type(field).__name__}")


class GradSq(Functional):
    """Integral of ``|grad phi|^2`` over the elements of a grade, for a piecewise-linear
    vertex field ``phi`` (scalar, vector or matrix: the squares of all components add up).

    Parameters
    ----------
    field : Field
        A grade-0 (vertex) field.
    grade : int, optional
        Elements to integrate over; by default the top grade of the field's mesh (Morpho's
        default).  Any grade from 1 up works, also for elements embedded in a
        higher-dimensional space (a surface in 3D: the surface gradient).
    """

    def __init__(self, field: Field, grade: int | None = None) -> None:
        _check_field(field, "GradSq")
        if field.grade != 0:
            raise FieldError(f"GradSq needs a vertex field (grade 0) to form a gradient, got a grade-{field.grade} field")
        self.field = field
        self.fields = (field,)
        self.grade = field.mesh.max_grade if grade is None else int(grade)
        if self.grade < 1:
            raise ParameterError(f"GradSq integrates over elements of grade 1 or more, got grade={grade!r}")

    def _parts(self, el):
        n, kp1, dim = el.X.shape
        E = _m.edge_vectors(el.X)  # (n, k, dim)
        phi = el.fields[0].reshape(n, kp1, -1)
        D = phi[:, 1:, :] - phi[:, :1, :]  # (n, k, c)
        Ginv = np.linalg.inv(np.einsum("nai,nbi->nab", E, E))
        GinvD = Ginv @ D  # (n, k, c)
        q = np.einsum("nac,nac->n", D, GinvD)
        return E, D, Ginv, GinvD, q

    def element_values(self, el):
        *_, q = self._parts(el)
        return _m.measure(el.X) * q

    def element_gradients(self, el):
        E, D, Ginv, GinvD, q = self._parts(el)
        m, dm = _m.measure_gradient(el.X)
        WE = np.einsum("nac,nbc,nbi->nai", GinvD, GinvD, E)  # W E with W = G^-1 D D^T G^-1
        grad = q[:, None, None] * dm - 2.0 * m[:, None, None] * _spread(WE)
        return m * q, grad

    def element_hessians(self, el):
        E, D, Ginv, GinvD, q = self._parts(el)
        m, dm = _m.measure_gradient(el.X)
        d = E.shape[2]
        P = Ginv @ E  # (n, k, d)
        Pi = np.einsum("nai,naj->nij", E, P)
        W = np.einsum("nac,nbc->nab", GinvD, GinvD)
        WE = W @ E
        Q = np.einsum("nai,nab,nbj->nij", E, W, E)
        HE = (
            np.einsum("nab,nij->naibj", W, np.eye(d)[None] - Pi)
            - np.einsum("nab,nij->naibj", Ginv, Q)
            - np.einsum("naj,nbi->naibj", P, WE)
            - np.einsum("naj,nbi->naibj", WE, P)
        ) * -2.0
        dq = _spread(-2.0 * WE)
        H = q[:, None, None, None, None] * _m.measure_hessian(el.X)
        H += np.einsum("nai,nbj->naibj", dm, dq) + np.einsum("nai,nbj->naibj", dq, dm)
        H += m[:, None, None, None, None] * _spread_hessian(HE)
        return H

    def element_field_gradients(self, el):
        n, kp1, _ = el.X.shape
        *_, GinvD, _q = self._parts(el)
        m = _m.measure(el.X)
        dphi = _spread(2.0 * m[:, None, None] * GinvD)  # (n, k+1, c)
        return (dphi.reshape((n, kp1) + self.field.shape),)

    def element_field_hessians(self, el):
        # e = m tr(D^T G^-1 D) is quadratic in the field: d2e/dphi_a,c dphi_b,c' =
        # 2 m (S^T G^-1 S)_ab delta_cc' with S = [-1 | I] mapping vertex values to differences
        n, kp1, _ = el.X.shape
        E = _m.edge_vectors(el.X)
        Ginv = np.linalg.inv(np.einsum("nai,nbi->nab", E, E))
        k = kp1 - 1
        S = np.concatenate([-np.ones((k, 1)), np.eye(k)], axis=1)
        K = 2.0 * _m.measure(el.X)[:, None, None] * np.einsum("ca,ncd,db->nab", S, Ginv, S)
        c = int(np.prod(self.field.shape)) if self.field.shape else 1
        return (np.einsum("nab,ij->naibj", K, np.eye(c)),)


class NormSq(Functional):
    """Morpho's ``NormSq``: the squared norm ``|phi|^2`` of a field at every element of the
    field's grade (every vertex for a vertex field), summed without measure weights.

    The integrand does not depend on vertex positions: its gradient and Hessian with respect
    to them are zero.  ``field_gradient`` is ``2 phi``.
    """

    def __init__(self, field: Field) -> None:
        _check_field(field, "NormSq")
        self.field = field
        self.fields = (field,)
        self.grade = field.grade

    def element_values(self, el):
        values = el.fields[0].reshape(el.n, -1)
        return np.einsum("nc,nc->n", values, values)

    def element_gradients(self, el):
        return self.element_values(el), np.zeros_like(el.X)

    def element_hessians(self, el):
        n, kp1, dim = el.X.shape
        return np.zeros((n, kp1, dim, kp1, dim))

    def element_field_gradients(self, el):
        # gathered vertex values are (n, 1, *shape) on grade 0; element values (n, *shape)
        return (2.0 * el.fields[0],)

    def element_field_hessians(self, el):
        c = int(np.prod(self.field.shape)) if self.field.shape else 1
        return (np.broadcast_to(2.0 * np.eye(c), (el.n, c, c)).copy(),)
