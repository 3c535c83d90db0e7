"""The least signed distance over simplices, for obstacles that know only their points.

:func:`least_signed_distance` minimizes ``f(lambda) = sd(sum_k lambda_k x_k)`` over each
simplex's barycentric coordinates, vectorized over simplices:

1. the best points of a small barycentric lattice start it (the best one for a convex
   obstacle, the best three otherwise);
2. projected gradient descent with backtracking (the obstacle's normal is the gradient of its
   signed distance) converges where the signed distance is smooth at the minimum: always
   outside a convex obstacle, and inside it near its surface;
3. for a convex obstacle the signed distance is a convex function, so each evaluated point's
   tangent plane bounds it from below everywhere: the least value of the largest of these
   planes over the simplex (a small linear program, solved by enumerating the vertices of
   its arrangement) is a certified lower bound.  Where it is not yet within tolerance of the
   best value found (the minimum sits on a kink, deep inside a body where two surface points
   are equally near) Kelley's cutting-plane method adds the plane at the model's minimizer
   until it is, or until a budget of planes is spent.

The result is attained (a point of the simplex at that signed distance), and comes with the
bound: equal to it for a smooth minimum, below it by what remains of the gap otherwise, and,
for an obstacle that is not convex, the value itself (uncertified).
"""

from __future__ import annotations

from itertools import combinations
from typing import Callable

import numpy as np

from .._typing import FloatArray, IntArray
from .primitives import barycentric_lattice, project_to_simplex

__all__ = ["least_signed_distance"]

#: lattice divisions per edge where the descent starts
START_DIVISIONS = 3
#: most descent iterations, and most planes added by the cutting-plane method
MAX_DESCENT = 200
MAX_CUTS = 24
#: most Newton steps of the polish on the answer's face
POLISH_STEPS = 6
#: relative tolerance of the result (times the simplex's size and coordinates)
TOLERANCE = 1e-13
#: relative tolerance of the descent where Newton's polish follows it: the descent finds the
#: face that holds the minimum, the polish converges on it quadratically
DESCENT_BEFORE_POLISH = 1e-8


def _sizes(X):
    edges = X[:, :, None, :] - X[:, None, :, :]
    size = np.sqrt(np.einsum("nabd,nabd->nab", edges, edges).max(axis=(1, 2)))
    return np.where(size > 0, size, 1.0)


def least_signed_distance(point_proximity: Callable, X: FloatArray, parts: IntArray, convex: bool,
                          curvature_radius: float | None, start: FloatArray | None = None,
                          distance_hessian: Callable | None = None) -> tuple[FloatArray, FloatArray, FloatArray]:
    """``(barycentric (n, k+1), value (n,), lower (n,))`` of the least signed distance over
    each simplex ``X`` ``(n, k+1, dim)`` (``k >= 1``), measured by ``point_proximity(points,
    parts, hint=None)`` (an obstacle's; see the module docstring).  ``start``: barycentric
    coordinates to descend from instead of the lattice's best points (the answer for nearby
    simplices: a moving simplex's previous position).  ``distance_hessian(points, parts)``:
    where given, Newton's method on the face that holds the descent's answer polishes it to
    round-off (the derivatives of the distance, which are taken there, need it so)."""
    n, kp1, dim = X.shape
    if start is not None:
        return _from_start(point_proximity, X, parts, convex, curvature_radius, np.array(start, dtype=float),
                           distance_hessian)
    L = barycentric_lattice(kp1, START_DIVISIONS)
    s = L.shape[0]
    at = point_proximity(np.einsum("sk,nkd->nsd", L, X).reshape(-1, dim), np.repeat(parts, s))
    d = at.distance.reshape(n, s)
    starts = 1 if convex else min(3, s)
    order = np.argsort(d, axis=1)[:, :starts]
    rows = np.repeat(np.arange(n), starts)
    picked = rows * s + order.ravel()
    lam = _descend(point_proximity, X[rows], parts[rows], L[order.ravel()].copy(), at.distance[picked].copy(),
                   at.normal[picked].copy(), at.on_obstacle[picked].copy(), curvature_radius,
                   _descent_tolerance(distance_hessian))
    # the descent followed each start's closest points: the answers are measured afresh
    final = point_proximity(np.einsum("nk,nkd->nd", lam, X[rows]), parts[rows])
    value = final.distance.reshape(n, starts)
    best = np.argmin(value, axis=1)
    pick = np.arange(n) * starts + best
    lam, value = lam[pick], value[np.arange(n), best]
    if not convex:
        return _polished(point_proximity, distance_hessian, X, parts, lam, value, value.copy())
    lam, value, normal = _polished_answer(point_proximity, distance_hessian, X, parts, lam, value,
                                          final.normal[pick])
    # tangent planes of the convex signed distance: the lattice's, and the answer's
    slopes = np.concatenate([np.einsum("nkd,nsd->nsk", X, at.normal.reshape(n, s, dim)),
                             np.einsum("nkd,nd->nk", X, normal)[:, None]], axis=1)
    points = np.concatenate([np.broadcast_to(L, (n, s, kp1)), lam[:, None]], axis=1)
    heights = np.concatenate([d, value[:, None]], axis=1) - np.einsum("njk,njk->nj", slopes, points)
    return _certified(point_proximity, X, parts, lam, value, slopes, heights)


def _polished(point_proximity, distance_hessian, X, parts, lam, value, lower):
    """``(lam, value, lower)`` with the answer polished by :func:`_polish` where a distance
    Hessian is given (the bound stays: it holds for the minimum, wherever that is)."""
    if distance_hessian is None:
        return lam, value, lower
    lam, value = _polish(point_proximity, distance_hessian, X, parts, lam, value)
    return lam, value, np.minimum(lower, value)


def _polished_answer(point_proximity, distance_hessian, X, parts, lam, value, normal):
    """``(lam, value, normal)`` of a convex obstacle's answer polished by :func:`_polish`
    before its tangent plane joins the bound: the plane at the exact minimizer is flat along
    the face, so the bound is tight at once, where the plane at the descent's answer leaves a
    gap that Kelley's method closes only slowly."""
    if distance_hessian is None:
        return lam, value, normal
    lam, value = _polish(point_proximity, distance_hessian, X, parts, lam, value)
    at = point_proximity(np.einsum("nk,nkd->nd", lam, X), parts)
    return lam, np.minimum(value, at.distance), at.normal


def _from_start(point_proximity, X, parts, convex, curvature_radius, lam, distance_hessian):
    """The descent from given barycentric coordinates, with the answer's tangent plane alone
    as the model of a convex obstacle's signed distance."""
    at = point_proximity(np.einsum("nk,nkd->nd", lam, X), parts)
    lam = _descend(point_proximity, X, parts, lam, at.distance.copy(), at.normal.copy(), at.on_obstacle.copy(),
                   curvature_radius, _descent_tolerance(distance_hessian))
    final = point_proximity(np.einsum("nk,nkd->nd", lam, X), parts)
    value = final.distance.copy()
    if not convex:
        return _polished(point_proximity, distance_hessian, X, parts, lam, value, value.copy())
    lam, value, normal = _polished_answer(point_proximity, distance_hessian, X, parts, lam, value, final.normal)
    slopes = np.einsum("nkd,nd->nk", X, normal)[:, None]
    heights = (value - np.einsum("nk,nk->n", slopes[:, 0], lam))[:, None]
    return _certified(point_proximity, X, parts, lam, value, slopes, heights)


def _certified(point_proximity, X, parts, lam, value, slopes, heights):
    """The lower bound of the tangent-plane model, tightened by Kelley's method where it is not
    yet within tolerance of the best value found: ``(barycentric, value, lower)``."""
    n, kp1, _ = X.shape
    lower, at_lower = _model_minimum(slopes, heights)
    tol = TOLERANCE * np.maximum(_sizes(X), np.abs(X).max(axis=(1, 2))) * 1e3
    open_ = np.flatnonzero(value - lower > tol)
    for _ in range(MAX_CUTS):  # Kelley's method on the simplices whose bound is not yet tight
        if open_.size == 0:
            break
        trial = point_proximity(np.einsum("nk,nkd->nd", at_lower[open_], X[open_]), parts[open_])
        g = np.einsum("nkd,nd->nk", X[open_], trial.normal)
        better = trial.distance < value[open_]
        value[open_[better]], lam[open_[better]] = trial.distance[better], at_lower[open_[better]]
        h = trial.distance - np.einsum("nk,nk->n", g, at_lower[open_])
        sl = np.concatenate([slopes[open_], g[:, None]], axis=1)
        ht = np.concatenate([heights[open_], h[:, None]], axis=1)
        lo, where = _model_minimum(sl, ht)
        lower[open_], at_lower[open_] = np.maximum(lower[open_], lo), where
        keep = value[open_] - lower[open_] > tol[open_]
        # the planes of the simplices still open go on; the closed ones are done
        slopes = np.concatenate([slopes, np.zeros((n, 1, kp1))], axis=1)
        heights = np.concatenate([heights, np.full((n, 1), -np.inf)], axis=1)
        slopes[open_, -1], heights[open_, -1] = g, h
        open_ = open_[keep]
    return lam, value, np.minimum(lower, value)


def _descent_tolerance(distance_hessian):
    return TOLERANCE if distance_hessian is None else DESCENT_BEFORE_POLISH


def _descend(point_proximity, X, parts, lam, value, normal, closest, curvature_radius, tolerance=TOLERANCE):
    """Projected gradient descent of the signed distance over simplices, with backtracking:
    the step doubles after a success and shrinks fourfold after a failure; each trial's
    projection starts from the accepted iterate's closest point."""
    n = X.shape[0]
    size = _sizes(X)
    radius = curvature_radius
    step = size if radius is None or not np.isfinite(radius) else np.minimum(size, radius)
    alpha = step / size ** 2  # a first move of about the curvature radius (or the simplex's size)
    tol = tolerance * np.maximum(size, np.abs(X).max(axis=(1, 2)))
    x = np.einsum("nk,nkd->nd", lam, X)
    active = np.ones(n, dtype=bool)
    for _ in range(MAX_DESCENT):
        idx = np.flatnonzero(active)
        if idx.size == 0:
            break
        Xa, la = X[idx], lam[idx]
        g = np.einsum("nkd,nd->nk", Xa, normal[idx])
        trial = project_to_simplex(la - alpha[idx, None] * g)
        xt = np.einsum("nk,nkd->nd", trial, Xa)
        move = np.linalg.norm(xt - x[idx], axis=1)
        at = point_proximity(xt, parts[idx], hint=closest[idx])
        accept = at.distance <= value[idx] + 1e-4 * np.einsum("nk,nk->n", g, trial - la)
        ok = idx[accept]
        lam[ok], x[ok], value[ok] = trial[accept], xt[accept], at.distance[accept]
        normal[ok], closest[ok] = at.normal[accept], at.on_obstacle[accept]
        alpha[ok] *= 2.0
        alpha[idx[~accept]] *= 0.25
        done = (move <= tol[idx]) | (alpha[idx] * size[idx] ** 2 <= tol[idx])
        active[idx[done]] = False
    return lam


def _polish(point_proximity, distance_hessian, X, parts, lam, value):
    """Newton's method on the face of each simplex that holds ``lam`` (its free weights):
    ``mu <- mu - (E H E^T)^-1 E n`` along the face's edges ``E``, a step kept inside the
    simplex and taken only where it lowers the distance."""
    n, kp1, dim = X.shape
    for _ in range(POLISH_STEPS):
        free = lam > 1e-12
        counts = free.sum(axis=1)
        moved = False
        for m in range(2, kp1 + 1):  # the faces' sizes (an edge, a triangle), not the simplices
            rows = np.flatnonzero(counts == m)
            if rows.size == 0:
                continue
            x = np.einsum("nk,nkd->nd", lam[rows], X[rows])
            at = point_proximity(x, parts[rows])
            H = distance_hessian(x, parts[rows])
            order = np.argsort(~free[rows], axis=1, kind="stable")[:, :m]
            r = np.arange(rows.size)
            E = X[rows[:, None], order[:, 1:]] - X[rows, order[:, 0]][:, None]  # (r, m-1, dim)
            A = np.einsum("nja,nab,nib->nji", E, H, E)
            scale = np.abs(A).max(axis=(1, 2), keepdims=True)
            A = A + 1e-14 * np.where(scale > 0, scale, 1.0) * np.eye(m - 1)[None]
            dmu = -np.linalg.solve(A, np.einsum("nja,na->nj", E, at.normal)[..., None])[..., 0]
            step = np.zeros((rows.size, kp1))
            step[r[:, None], order[:, 1:]] = dmu
            step[r, order[:, 0]] = -dmu.sum(axis=1)
            trial = lam[rows] + step
            # stay in the simplex: shorten the step where a weight would turn negative
            with np.errstate(divide="ignore", invalid="ignore"):
                limit = np.where(step < 0, -lam[rows] / step, np.inf).min(axis=1)
            trial = lam[rows] + np.minimum(1.0, limit)[:, None] * step
            trial = np.maximum(trial, 0.0)
            trial /= trial.sum(axis=1, keepdims=True)
            after = point_proximity(np.einsum("nk,nkd->nd", trial, X[rows]), parts[rows])
            # near the minimum the distance changes by round-off while its slope along the
            # face still falls: the slope decides there, so the weights converge, not only the value
            slope = np.abs(np.einsum("nja,na->nj", E, at.normal)).max(axis=1)
            slope_after = np.abs(np.einsum("nja,na->nj", E, after.normal)).max(axis=1)
            flat = np.abs(after.distance - value[rows]) <= 1e-12 * np.maximum(1.0, np.abs(value[rows]))
            better = (after.distance < value[rows]) | (flat & (slope_after < slope))
            lam[rows[better]], value[rows[better]] = trial[better], np.minimum(after.distance[better], value[rows[better]])
            moved |= bool(better.any())
        if not moved:
            break
    return lam, value


def _model_minimum(slopes, heights):
    """The least value over each simplex of ``max_j (heights_j + slopes_j . lambda)`` and where
    it is attained: ``(value (n,), barycentric (n, k+1))``.  The minimum of a convex piecewise
    affine function over a simplex lies at a vertex of its pieces' arrangement: a vertex of the
    simplex, a point of an edge where two pieces meet, or (on a triangle) a point where three do."""
    n, J, kp1 = slopes.shape
    k = kp1 - 1
    # free coordinates mu = lambda[1:], lambda_0 = 1 - sum(mu): piece j is c_j + d_j . mu
    c = heights + slopes[:, :, 0]
    d = slopes[:, :, 1:] - slopes[:, :, :1]
    candidates = [np.broadcast_to(m, (n, 1, k)) for m in np.vstack([np.zeros(k), np.eye(k)])]
    i, j = np.triu_indices(J, 1)
    dc, dd = c[:, j] - c[:, i], d[:, i] - d[:, j]  # pieces i and j meet where dd . mu = dc
    with np.errstate(divide="ignore", invalid="ignore"):
        if k == 1:
            candidates.append(dc[:, :, None] / dd)  # (n, pairs, 1)
        else:
            # on the edges mu_2 = 0, mu_1 = 0 and mu_1 + mu_2 = 1
            on1 = dc / dd[:, :, 0]
            on2 = dc / dd[:, :, 1]
            t = (dc - dd[:, :, 1]) / (dd[:, :, 0] - dd[:, :, 1])
            candidates += [np.stack([on1, np.zeros_like(on1)], axis=2), np.stack([np.zeros_like(on2), on2], axis=2),
                           np.stack([t, 1.0 - t], axis=2)]
            if J >= 3:  # where three pieces meet
                a, b, e = (np.array(v) for v in zip(*combinations(range(J), 3)))
                A = np.stack([d[:, a] - d[:, b], d[:, a] - d[:, e]], axis=2)  # (n, triples, 2, 2)
                rhs = np.stack([c[:, b] - c[:, a], c[:, e] - c[:, a]], axis=2)
                det = A[..., 0, 0] * A[..., 1, 1] - A[..., 0, 1] * A[..., 1, 0]
                mu1 = (rhs[..., 0] * A[..., 1, 1] - A[..., 0, 1] * rhs[..., 1]) / det
                mu2 = (A[..., 0, 0] * rhs[..., 1] - rhs[..., 0] * A[..., 1, 0]) / det
                candidates.append(np.stack([mu1, mu2], axis=2))
    mu = np.concatenate(candidates, axis=1)  # (n, m, k)
    eps = 1e-12
    inside = np.all(np.isfinite(mu), axis=2) & np.all(mu >= -eps, axis=2) & (mu.sum(axis=2) <= 1 + eps)
    mu = np.clip(np.where(inside[..., None], mu, 0.0), 0.0, 1.0)
    total = mu.sum(axis=2, keepdims=True)
    mu = np.where(total > 1, mu / np.where(total > 1, total, 1.0), mu)
    model = (c[:, None, :] + np.einsum("nmk,njk->nmj", mu, d)).max(axis=2)
    model = np.where(inside, model, np.inf)
    best = np.argmin(model, axis=1)
    rows = np.arange(n)
    m = mu[rows, best]
    return model[rows, best], np.c_[1.0 - m.sum(axis=1), m]
