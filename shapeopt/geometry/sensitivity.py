"""The derivatives of a simplex's least signed distance with respect to its vertices.

The least signed distance ``d(X) = min over lambda in the simplex of sd(sum_k lambda_k x_k)``
is attained at ``lambda*`` (the :class:`~shapeopt.geometry.Proximity`'s barycentric
coordinates).  By the envelope theorem its gradient is ``dd/dx_k = lambda*_k n`` (``n`` the
obstacle's normal at the attaining point).  Its Hessian is that of a minimum over the face of
the simplex that holds ``lambda*`` in its relative interior (a vertex, an edge or the whole
triangle), in coordinates ``mu`` along that face's edges ``e_j = x_{f_j} - x_{f_0}``::

    d2d/dX2 = phi_XX - phi_Xmu phi_mumu^-1 phi_muX

with ``phi(X, mu) = sd(x_{f_0} + sum_j mu_j e_j)`` and ``H`` the Hessian of the signed
distance at the attaining point:

    phi_XX[k, l]  = lambda_k lambda_l H
    phi_mumu      = E H E^T
    phi_Xmu[k, j] = (delta(k, f_j) - delta(k, f_0)) n + lambda_k H e_j

On a vertex (no free direction) only the first term remains: ``H`` on that vertex.  The
formula holds wherever the attaining point lies in the relative interior of one face and the
signed distance is smooth there; across a change of face the Hessian jumps (the distance
itself is continuously differentiable outside a convex obstacle).
"""

from __future__ import annotations

import numpy as np

from .._typing import FloatArray

__all__ = ["least_distance_derivatives", "FREE_WEIGHT"]

#: barycentric weights above this are the attaining point's face's vertices
FREE_WEIGHT = 1e-12


def least_distance_derivatives(X: FloatArray, barycentric: FloatArray, normal: FloatArray,
                               hessian: FloatArray) -> tuple[FloatArray, FloatArray]:
    """``(gradient (n, k+1, dim), hessian (n, k+1, dim, k+1, dim))`` of each simplex's least
    signed distance, from where it is attained (``barycentric`` ``(n, k+1)``) and the obstacle's
    ``normal`` ``(n, dim)`` and distance Hessian ``hessian`` ``(n, dim, dim)`` there."""
    n, kp1, dim = X.shape
    lam = np.asarray(barycentric, dtype=float)
    grad = lam[:, :, None] * normal[:, None, :]
    H = lam[:, :, None, None, None] * lam[:, None, None, :, None] * hessian[:, None, :, None, :]  # (n, k, dim, l, dim)
    free = lam > FREE_WEIGHT
    counts = free.sum(axis=1)
    for m in range(2, kp1 + 1):  # the faces' sizes (an edge, a triangle), not the simplices
        rows = np.flatnonzero(counts == m)
        if rows.size:
            H[rows] -= _face_correction(X[rows], lam[rows], free[rows], normal[rows], hessian[rows], m)
    return grad, H


def _face_correction(X, lam, free, normal, hessian, m):
    """``phi_Xmu phi_mumu^-1 phi_muX`` for simplices whose attaining point has ``m`` free
    barycentric weights (see the module docstring)."""
    n, kp1, dim = X.shape
    order = np.argsort(~free, axis=1, kind="stable")[:, :m]  # the free vertices first
    rows = np.arange(n)[:, None]
    f0 = order[:, 0]
    E = X[rows, order[:, 1:]] - X[np.arange(n), f0][:, None]  # (n, m-1, dim)
    HE = np.einsum("nab,njb->nja", hessian, E)  # H e_j, (n, m-1, dim)
    A = np.einsum("nja,nia->nji", E, HE)  # E H E^T
    # phi_Xmu: (n, k+1, dim, m-1)
    C = lam[:, :, None, None] * HE.transpose(0, 2, 1)[:, None, :, :]
    C[np.arange(n), f0] -= normal[:, :, None]
    for j in range(m - 1):  # the face's edges, at most two
        C[np.arange(n), order[:, j + 1], :, j] += normal
    scale = np.abs(A).max(axis=(1, 2), keepdims=True)
    A_reg = A + 1e-14 * np.where(scale > 0, scale, 1.0) * np.eye(m - 1)[None]
    sol = np.linalg.solve(A_reg, C.reshape(n, kp1 * dim, m - 1).transpose(0, 2, 1))  # (n, m-1, k+1 dim)
    return np.einsum("nkj,njl->nkl", C.reshape(n, kp1 * dim, m - 1), sol).reshape(n, kp1, dim, kp1, dim)
