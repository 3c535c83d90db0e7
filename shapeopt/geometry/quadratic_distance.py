"""The least distance from a sphere to a curved (quadratic) point, edge or triangle, with its
gradient and Hessian in the nodes.

The boundary of quadratic tetrahedra (:mod:`shapeopt.mesh.quadratic`) is made of curved
triangles, six nodes each, ``x(xi) = sum_a N_a(xi) x_a``, meeting along curved edges of three
nodes and at corner nodes.  Their *features* are those three kinds:

* kind 0, a corner node: ``x = x_0``;
* kind 1, an edge, nodes ``(a, b, ab)``: ``N = ((1-s)(1-2s), s(2s-1), 4s(1-s))``, ``s`` in [0, 1];
* kind 2, a triangle, nodes ``(0, 1, 2, 01, 12, 02)``: ``N = (l(2l-1)`` per corner, ``4 l_i l_j``
  per edge node) with ``xi = (l1, l2)``, ``l0 = 1 - l1 - l2``.

A feature's distance to a sphere of centre ``c`` and radius ``R`` is ``min_xi |x(xi) - c| - R``,
found by Newton's method on ``|x(xi) - c|^2 / 2`` from the best of a few sample points and kept
in the parameter domain.  Where the minimum lies inside the feature (not on its rim) it is
smooth in the nodes: its gradient is ``N_a(xi*) n`` (the envelope theorem, ``n`` the unit
normal from ``c``), its Hessian the fixed-point part ``N_a N_b (I - n n^T) / rho`` minus the
coupling through the moving minimiser, ``M_xX^T M_xx^-1 M_xX`` (the implicit function
theorem on the stationarity condition).  Where it lies on the rim the lower feature (an edge,
a corner) has the same contact and its own smooth row.
"""

from __future__ import annotations

import numpy as np

from .._typing import FloatArray

__all__ = ["feature_shape", "feature_distances", "feature_derivatives", "RIM"]

#: a minimiser within this of the parameter domain's rim (in barycentric weight) is on the rim
RIM = 1e-9
#: the samples each kind's minimisation starts from (barycentric-like parameters)
_SAMPLES = {
    1: np.linspace(0.0, 1.0, 7)[:, None],
    2: np.array([(i / 4, j / 4) for i in range(5) for j in range(5 - i)], dtype=float),
}
#: Newton steps of one minimisation, at most (a converged pair stops sooner)
_NEWTON_STEPS = 40
#: how many of the best samples each minimisation starts from
_STARTS = 3
#: halvings of a Newton step that does not descend before the pair stops
_HALVINGS = 12


_DL = np.array([[-1.0, -1.0], [1.0, 0.0], [0.0, 1.0]])  # d l_i / d xi of a triangle
_TRIANGLE_EDGES = ((0, 1), (1, 2), (0, 2))


def _second_derivatives():
    edge = np.array([4.0, 4.0, -8.0])[:, None, None]
    face = np.empty((6, 2, 2))
    for a in range(3):
        face[a] = 4.0 * np.outer(_DL[a], _DL[a])
    for e, (i, j) in enumerate(_TRIANGLE_EDGES):
        face[3 + e] = 4.0 * (np.outer(_DL[i], _DL[j]) + np.outer(_DL[j], _DL[i]))
    return {1: edge, 2: face}


_D2N = _second_derivatives()


def feature_shape(kind: int, xi: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """``(N (m, nn), dN (m, nn, k), d2N (nn, k, k))`` of a kind-1 or kind-2 feature at ``xi``
    ``(m, k)`` (``d2N`` is constant: the shape functions are quadratic)."""
    m = xi.shape[0]
    if kind == 1:
        s = xi[:, 0]
        N = np.empty((m, 3))
        N[:, 0], N[:, 1], N[:, 2] = (1 - s) * (1 - 2 * s), s * (2 * s - 1), 4 * s * (1 - s)
        dN = np.empty((m, 3, 1))
        dN[:, 0, 0], dN[:, 1, 0], dN[:, 2, 0] = 4 * s - 3, 4 * s - 1, 4 - 8 * s
        return N, dN, _D2N[1]
    lam = np.empty((m, 3))
    lam[:, 1:] = xi
    lam[:, 0] = 1.0 - xi[:, 0] - xi[:, 1]
    N = np.empty((m, 6))
    N[:, :3] = lam * (2 * lam - 1)
    dN = np.empty((m, 6, 2))
    dN[:, :3] = (4 * lam - 1)[:, :, None] * _DL
    for e, (i, j) in enumerate(_TRIANGLE_EDGES):
        N[:, 3 + e] = 4 * lam[:, i] * lam[:, j]
        dN[:, 3 + e] = 4 * (lam[:, i, None] * _DL[j] + lam[:, j, None] * _DL[i])
    return N, dN, _D2N[2]


def _project(kind, xi):
    """``xi`` moved into the feature's parameter domain."""
    if kind == 1:
        return np.clip(xi, 0.0, 1.0)
    xi = np.maximum(xi, 0.0)
    excess = xi.sum(axis=1) - 1.0
    over = excess > 0
    xi[over] -= 0.5 * excess[over, None]
    xi = np.maximum(xi, 0.0)
    total = xi.sum(axis=1)
    xi[total > 1.0] /= total[total > 1.0, None]
    return xi


def _rim_weight(kind, xi):
    if kind == 1:
        return np.minimum(xi[:, 0], 1.0 - xi[:, 0])
    return np.minimum(np.minimum(xi[:, 0], xi[:, 1]), 1.0 - xi[:, 0] - xi[:, 1])


def _half_square(kind, X, centers, xi):
    N, _, _ = feature_shape(kind, xi)
    u = np.einsum("ma,mai->mi", N, X) - centers
    return 0.5 * np.einsum("mi,mi->m", u, u)


def feature_distances(kind: int, X: FloatArray, centers: FloatArray, radii: FloatArray,
                      start: FloatArray | None = None) -> tuple[FloatArray, FloatArray, np.ndarray]:
    """Least distances of features to spheres, pair by pair.

    Parameters
    ----------
    kind : int
        0, 1 or 2 (see the module docstring).
    X : array ``(m, nn, 3)``
        Each pair's feature nodes.
    centers, radii : arrays ``(m, 3)`` and ``(m,)``
        Each pair's sphere.
    start : array ``(m, k)``, optional
        A minimiser from before (a nearby state's), tried besides the best samples.

    Returns
    -------
    distance : ``(m,)``
        ``min |x(xi) - c| - R``.
    xi : ``(m, k)``
        The minimisers (``(m, 0)`` for corners).
    inside : ``(m,)`` bool
        Whether the minimiser lies off the rim (always True for corners).
    """
    m = X.shape[0]
    if kind == 0:
        return np.linalg.norm(X[:, 0] - centers, axis=1) - radii, np.zeros((m, 0)), np.ones(m, dtype=bool)
    samples = _SAMPLES[kind]
    Ns, _, _ = feature_shape(kind, samples)
    points = np.einsum("sa,mai->msi", Ns, X) - centers[:, None]
    order = np.argsort(np.einsum("msi,msi->ms", points, points), axis=1)[:, :_STARTS]
    # a curved feature can have two local minima near a sphere: Newton from the best few
    # samples, the lowest result kept
    first = samples[order]  # (m, starts, k)
    if start is not None:
        first = np.concatenate([np.asarray(start, dtype=float).reshape(m, 1, -1), first[:, :-1]], axis=1)
    starts = first.shape[1]
    xi_all, f_all = _descend(kind, np.repeat(X, starts, axis=0), np.repeat(centers, starts, axis=0),
                             first.reshape(m * starts, -1))
    pick = np.argmin(f_all.reshape(m, starts), axis=1)
    xi = xi_all.reshape(m, starts, -1)[np.arange(m), pick]
    N, _, _ = feature_shape(kind, xi)
    u = np.einsum("ma,mai->mi", N, X) - centers
    return np.linalg.norm(u, axis=1) - radii, xi, _rim_weight(kind, xi) > RIM


def _descend(kind, X, centers, xi):
    """Newton's method on ``|x(xi) - c|^2 / 2`` from ``xi``, kept in the domain, pair by pair
    until each pair's step vanishes: ``(xi, f)``."""
    xi = xi.copy()
    f = _half_square(kind, X, centers, xi)
    active = np.arange(X.shape[0])
    k = xi.shape[1]
    for _ in range(_NEWTON_STEPS):
        if active.size == 0:
            break
        Xa, ca, xa = X[active], centers[active], xi[active]
        N, dN, d2N = feature_shape(kind, xa)
        u = np.einsum("ma,mai->mi", N, Xa) - ca
        J = np.einsum("mai,mak->mik", Xa, dN)
        g = np.einsum("mik,mi->mk", J, u)
        GN = np.einsum("mik,mil->mkl", J, J)
        H = GN + np.einsum("mai,mi,akl->mkl", Xa, u, d2N)
        scale = np.maximum(np.abs(GN).reshape(active.size, -1).max(axis=1), 1e-300)
        low = np.linalg.eigvalsh(H)[:, 0] <= 1e-10 * scale
        H[low] = GN[low] + 1e-10 * scale[low, None, None] * np.eye(k)  # far from a minimum: Gauss-Newton
        step = -np.linalg.solve(H, g[:, :, None])[:, :, 0]
        step *= np.minimum(1.0, 0.5 / np.maximum(np.abs(step).max(axis=1), 1e-300))[:, None]
        # a small Newton step near a minimum is taken whole (|x - c|^2 is flat there to
        # round-off); a larger one halved until it descends, or until it vanishes
        whole = ~low & (np.abs(step).max(axis=1) < 1e-4)
        done = np.zeros(active.size, dtype=bool)
        todo = np.arange(active.size)
        for attempt in range(_HALVINGS):
            trial = _project(kind, xa[todo] + step[todo])
            f_trial = _half_square(kind, Xa[todo], ca[todo], trial)
            moved = np.abs(trial - xa[todo]).max(axis=1)
            take = (f_trial <= f[active[todo]]) | whole[todo]
            ids = active[todo[take]]
            xi[ids], f[ids] = trial[take], f_trial[take]
            done[todo[take & (moved < 1e-14)]] = True
            # (no descent within a few halvings: a minimum on the rim, or flat to round-off)
            stuck = ~take & ((moved < 1e-14) | (attempt == _HALVINGS - 1))
            done[todo[stuck]] = True
            todo = todo[~take & ~stuck]
            if todo.size == 0:
                break
            step[todo] *= 0.5
        active = active[~done]
    return xi, f


def feature_derivatives(kind: int, X: FloatArray, centers: FloatArray, xi: FloatArray
                        ) -> tuple[FloatArray, FloatArray]:
    """The gradient ``(m, nn, 3)`` and Hessian ``(m, nn, 3, nn, 3)`` in the feature's nodes of
    its distance to the sphere, at an interior minimiser ``xi`` (see the module docstring)."""
    m, nn = X.shape[0], X.shape[1]
    if kind == 0:
        u = X[:, 0] - centers
        rho = np.linalg.norm(u, axis=1)
        n = u / rho[:, None]
        P = (np.eye(3) - n[:, :, None] * n[:, None, :]) / rho[:, None, None]
        return n[:, None, :], P[:, None, :, None, :]
    N, dN, d2N = feature_shape(kind, xi)
    u = np.einsum("ma,mai->mi", N, X) - centers
    rho = np.linalg.norm(u, axis=1)
    n = u / rho[:, None]
    P = (np.eye(3) - n[:, :, None] * n[:, None, :]) / rho[:, None, None]
    grad = N[:, :, None] * n[:, None, :]
    HXX = np.einsum("ma,mb,mij->maibj", N, N, P)
    J = np.einsum("mai,mak->mik", X, dN)
    PJ = np.einsum("mij,mjk->mik", P, J)
    Mxx = np.einsum("mik,mil->mkl", J, PJ) + np.einsum("mai,mi,akl->mkl", X, n, d2N)
    MxX = np.einsum("mb,mjp->mpbj", N, PJ) + np.einsum("mbp,mj->mpbj", dN, n)
    k = xi.shape[1]
    sol = np.linalg.solve(Mxx, MxX.reshape(m, k, nn * 3)).reshape(m, k, nn, 3)
    H = HXX - np.einsum("mpai,mpbj->maibj", MxX, sol)
    return grad, H
