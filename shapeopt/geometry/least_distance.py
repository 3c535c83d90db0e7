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

A minimization restarted from given barycentric coordinates (a nearby simplex's answer: a
moving face's previous position) skips the lattice and, where the obstacle has a distance
Hessian, is polished first on the face that holds the start: where the polished point
satisfies the first-order conditions over the simplex no descent follows; where a vertex off
that face descends it joins the face and the polish goes on; only the rest descend.  Every
projection after a point's first starts from the closest point found before it.

The result is attained (a point of the simplex at that signed distance), and comes with the
bound: equal to it for a smooth minimum, below it by what remains of the gap otherwise, and,
for an obstacle that is not convex, the value itself (uncertified).
"""

from __future__ import annotations

from itertools import combinations
from typing import TYPE_CHECKING, Callable

import numpy as np

from .._typing import FloatArray, IntArray
from .primitives import barycentric_lattice, project_to_simplex

if TYPE_CHECKING:  # the obstacle protocol builds on this module
    from .obstacle import Proximity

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
#: relative tolerance of the first-order conditions by which a polished start is a minimum
STATIONARY = 1e-9
#: faces enlarged by one weight at a time before the descent takes over, and the weight a
#: released vertex starts with
RELEASES = 2
RELEASED_WEIGHT = 1e-6


def _sizes(X):
    edges = X[:, :, None, :] - X[:, None, :, :]
    size = np.sqrt(np.einsum("nabd,nabd->nab", edges, edges).max(axis=(1, 2)))
    return np.where(size > 0, size, 1.0)


def least_signed_distance(point_proximity: Callable, X: FloatArray, parts: IntArray, convex: bool,
                          curvature_radius: float | None, start: FloatArray | None = None,
                          proximity_hessian: Callable | None = None
                          ) -> tuple[FloatArray, FloatArray, Proximity]:
    """``(barycentric (n, k+1), lower (n,), near)`` of the least signed distance over each
    simplex ``X`` ``(n, k+1, dim)`` (``k >= 1``), measured by ``point_proximity(points,
    parts, hint=None)`` (an obstacle's; see the module docstring): ``near`` is the point
    :class:`~shapeopt.geometry.Proximity` of the attaining points (its ``distance`` the
    least value), as last measured.  ``start``: barycentric coordinates to descend from
    instead of the lattice's best points (the answer for nearby simplices: a moving simplex's
    previous position).  ``proximity_hessian(near)`` (the distance Hessian at the points of a
    point :class:`~shapeopt.geometry.Proximity` just measured): where given, Newton's method
    on the face that holds the descent's answer polishes it to round-off (the derivatives of
    the distance, which are taken there, need it so).  Every projection after the first of
    each point starts from the closest point of the one before (``hint``)."""
    n, kp1, dim = X.shape
    if start is not None:
        return _from_start(point_proximity, X, parts, convex, curvature_radius, np.array(start, dtype=float),
                           proximity_hessian)
    L = barycentric_lattice(kp1, START_DIVISIONS)
    s = L.shape[0]
    at = point_proximity(np.einsum("sk,nkd->nsd", L, X).reshape(-1, dim), np.repeat(parts, s))
    d = at.distance.reshape(n, s)
    starts = 1 if convex else min(3, s)
    order = np.argsort(d, axis=1)[:, :starts]
    rows = np.repeat(np.arange(n), starts)
    picked = rows * s + order.ravel()
    lam, closest = _descend(point_proximity, X[rows], parts[rows], L[order.ravel()].copy(),
                            at.distance[picked].copy(), at.normal[picked].copy(), at.on_obstacle[picked].copy(),
                            curvature_radius, _descent_tolerance(proximity_hessian))
    # the descent's trial projections started from nearby closest points: the answers are measured again
    final = point_proximity(np.einsum("nk,nkd->nd", lam, X[rows]), parts[rows], hint=closest)
    value = final.distance.reshape(n, starts)
    best = np.argmin(value, axis=1)
    pick = np.arange(n) * starts + best
    lam, value, final = lam[pick], value[np.arange(n), best], final.take(pick)
    if not convex:
        return _polished(point_proximity, proximity_hessian, X, parts, lam, value, value.copy(), final)
    lam, value, final = _polished_answer(point_proximity, proximity_hessian, X, parts, lam, value, final)
    normal = final.normal
    # tangent planes of the convex signed distance: the lattice's, and the answer's
    slopes = np.concatenate([np.einsum("nkd,nsd->nsk", X, at.normal.reshape(n, s, dim)),
                             np.einsum("nkd,nd->nk", X, normal)[:, None]], axis=1)
    points = np.concatenate([np.broadcast_to(L, (n, s, kp1)), lam[:, None]], axis=1)
    heights = np.concatenate([d, value[:, None]], axis=1) - np.einsum("njk,njk->nj", slopes, points)
    return _certified(point_proximity, X, parts, lam, value, slopes, heights, final)


def _polished(point_proximity, proximity_hessian, X, parts, lam, value, lower, at):
    """``(lam, lower, at)`` with the answer (measured as ``at``) polished by :func:`_polish`
    where a distance Hessian is given (the bound stays: it holds for the minimum, wherever
    that is)."""
    if proximity_hessian is not None:
        lam, value, at = _polish(point_proximity, proximity_hessian, X, parts, lam, value, at)
    return lam, np.minimum(lower, value), at


def _polished_answer(point_proximity, proximity_hessian, X, parts, lam, value, at):
    """``(lam, value, at)`` of a convex obstacle's answer (measured as ``at``) polished by
    :func:`_polish` before its tangent plane joins the bound: the plane at the exact
    minimizer is flat along the face, so the bound is tight at once, where the plane at the
    descent's answer leaves a gap that Kelley's method closes only slowly."""
    if proximity_hessian is None:
        return lam, value, at
    lam, value, at = _polish(point_proximity, proximity_hessian, X, parts, lam, value, at)
    return lam, np.minimum(value, at.distance), at


def _from_start(point_proximity, X, parts, convex, curvature_radius, lam, proximity_hessian):
    """The minimization from given barycentric coordinates, with the answer's tangent plane
    alone as the model of a convex obstacle's signed distance.  With a distance Hessian,
    Newton's polish on the start's face comes first: where its answer is a minimum over the
    simplex (:func:`_is_minimum`; a nearby simplex's answer usually lies on the same face)
    no descent is needed."""
    at = point_proximity(np.einsum("nk,nkd->nd", lam, X), parts)
    value = at.distance.copy()
    again = np.arange(X.shape[0])
    if proximity_hessian is not None:
        for _ in range(RELEASES + 1):
            la, va, aa = _polish(point_proximity, proximity_hessian, X[again], parts[again], lam[again],
                                 value[again], at.take(again))
            lam[again], value[again] = la, va
            _assign(at, again, aa)
            minimum, release = _is_minimum(X[again], la, aa.normal)
            release, again = release[~minimum], again[~minimum]
            if again.size == 0 or np.all(release < 0):
                break
            # the weight whose vertex descends most joins the face (the polish keeps a weight
            # at zero bound); a row with none to release is left to the descent
            r = np.flatnonzero(release >= 0)
            lam[again[r], release[r]] = RELEASED_WEIGHT
            lam[again[r]] /= lam[again[r]].sum(axis=1, keepdims=True)
            _assign(at, again[r], point_proximity(np.einsum("nk,nkd->nd", lam[again[r]], X[again[r]]),
                                                  parts[again[r]], hint=at.on_obstacle[again[r]]))
            value[again[r]] = at.distance[again[r]]
    if again.size:
        Xa, pa = X[again], parts[again]
        la, closest = _descend(point_proximity, Xa, pa, lam[again], value[again], at.normal[again].copy(),
                               at.on_obstacle[again].copy(), curvature_radius, _descent_tolerance(proximity_hessian))
        final = point_proximity(np.einsum("nk,nkd->nd", la, Xa), pa, hint=closest)
        va = final.distance.copy()
        if proximity_hessian is not None:
            la, va, final = _polish(point_proximity, proximity_hessian, Xa, pa, la, va, final)
        lam[again], value[again] = la, va
        _assign(at, again, final)
    if not convex:
        return lam, value.copy(), at
    slopes = np.einsum("nkd,nd->nk", X, at.normal)[:, None]
    heights = (value - np.einsum("nk,nk->n", slopes[:, 0], lam))[:, None]
    return _certified(point_proximity, X, parts, lam, value, slopes, heights, at)


def _is_minimum(X, lam, normal):
    """Whether ``lam`` satisfies the first-order conditions of a minimum of the signed distance
    over each simplex, its gradient in barycentric coordinates being ``g_k = x_k . n``: equal
    on the free weights, and no lower on the weights at zero (moving weight there would not
    descend), within :data:`STATIONARY` of the simplex's size.  ``(minimum (n,), release
    (n,))``: ``release`` is the weight at zero whose vertex descends most, where the face
    itself is stationary and some does (-1 elsewhere)."""
    g = np.einsum("nkd,nd->nk", X, normal)
    free = lam > 1e-12
    low = np.where(free, g, np.inf).min(axis=1)
    high = np.where(free, g, -np.inf).max(axis=1)
    bounded = np.where(free, np.inf, g)
    bound = bounded.min(axis=1)
    tol = STATIONARY * _sizes(X)
    stationary = high - low <= tol
    minimum = stationary & (bound >= low - tol)
    release = np.where(stationary & ~minimum, np.argmin(bounded, axis=1), -1)
    return minimum, release


def _certified(point_proximity, X, parts, lam, value, slopes, heights, at):
    """The lower bound of the tangent-plane model, tightened by Kelley's method where it is not
    yet within tolerance of the best value found: ``(barycentric, lower, at)``, ``at`` the
    proximity of the best points found (updated in place)."""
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
        _assign(at, open_[better], trial.take(np.flatnonzero(better)))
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
    return lam, np.minimum(lower, value), at


def _descent_tolerance(proximity_hessian):
    return TOLERANCE if proximity_hessian is None else DESCENT_BEFORE_POLISH


def _descend(point_proximity, X, parts, lam, value, normal, closest, curvature_radius, tolerance=TOLERANCE):
    """Projected gradient descent of the signed distance over simplices, with backtracking:
    the step doubles after a success and shrinks fourfold after a failure; each trial's
    projection starts from the accepted iterate's closest point.  ``(lam, closest)``."""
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
    return lam, closest


def _polish(point_proximity, proximity_hessian, X, parts, lam, value, at):
    """Newton's method on the face of each simplex that holds ``lam`` (its free weights):
    ``mu <- mu - (E H E^T)^-1 E n`` along the face's edges ``E``, a step kept inside the
    simplex and taken only where it lowers the distance.  ``at``: the proximity of the
    points ``lam`` measured; ``(lam, value, at)`` after the polish."""
    n, kp1, dim = X.shape
    at = at.take(np.arange(n))  # updated in place below
    for _ in range(POLISH_STEPS):
        free = lam > 1e-12
        counts = free.sum(axis=1)
        moved = False
        for m in range(2, kp1 + 1):  # the faces' sizes (an edge, a triangle), not the simplices
            rows = np.flatnonzero(counts == m)
            if rows.size == 0:
                continue
            here = at.take(rows)
            H = proximity_hessian(here)
            order = np.argsort(~free[rows], axis=1, kind="stable")[:, :m]
            r = np.arange(rows.size)
            E = X[rows[:, None], order[:, 1:]] - X[rows, order[:, 0]][:, None]  # (r, m-1, dim)
            A = np.einsum("nja,nab,nib->nji", E, H, E)
            scale = np.abs(A).max(axis=(1, 2), keepdims=True)
            A = A + 1e-14 * np.where(scale > 0, scale, 1.0) * np.eye(m - 1)[None]
            dmu = -np.linalg.solve(A, np.einsum("nja,na->nj", E, here.normal)[..., None])[..., 0]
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
            after = point_proximity(np.einsum("nk,nkd->nd", trial, X[rows]), parts[rows], hint=here.on_obstacle)
            # near the minimum the distance changes by round-off while its slope along the
            # face still falls: the slope decides there, so the weights converge, not only the value
            slope = np.abs(np.einsum("nja,na->nj", E, here.normal)).max(axis=1)
            slope_after = np.abs(np.einsum("nja,na->nj", E, after.normal)).max(axis=1)
            flat = np.abs(after.distance - value[rows]) <= 1e-12 * np.maximum(1.0, np.abs(value[rows]))
            better = (after.distance < value[rows]) | (flat & (slope_after < slope))
            lam[rows[better]], value[rows[better]] = trial[better], np.minimum(after.distance[better], value[rows[better]])
            _assign(at, rows[better], after.take(np.flatnonzero(better)))
            moved |= bool(better.any())
        if not moved:
            break
    return lam, value, at


def _assign(near, rows, other):
    """Rows ``rows`` of every field of ``near`` from ``other``, in place."""
    for name in ("distance", "on_simplex", "on_obstacle", "normal", "barycentric", "part", "lower"):
        getattr(near, name)[rows] = getattr(other, name)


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
    finite = np.all(np.isfinite(mu), axis=2)  # parallel pieces (and the padding of closed simplices) meet nowhere
    mu = np.where(finite[..., None], mu, 0.0)
    inside = finite & np.all(mu >= -eps, axis=2) & (mu.sum(axis=2) <= 1 + eps)
    mu = np.clip(np.where(inside[..., None], mu, 0.0), 0.0, 1.0)
    total = mu.sum(axis=2, keepdims=True)
    mu = np.where(total > 1, mu / np.where(total > 1, total, 1.0), mu)
    model = (c[:, None, :] + np.einsum("nmk,njk->nmj", mu, d)).max(axis=2)
    model = np.where(inside, model, np.inf)
    best = np.argmin(model, axis=1)
    rows = np.arange(n)
    m = mu[rows, best]
    return model[rows, best], np.c_[1.0 - m.sum(axis=1), m]
