"""The geometry of a level set: the region ``{f < 0}`` of a function known by its value,
gradient and Hessian at points, as an :class:`~shapeopt.geometry.Obstacle`.

The closest point of the surface ``f = 0`` to a point ``x`` is a converged closest-point
projection: Newton steps onto the surface along the gradient (``p <- p - f grad f / |grad
f|^2``) give a start, and Newton's method on the stationarity conditions ``x - p = mu grad
f(p)``, ``f(p) = 0`` (with the Hessian of ``f``; a backtracking search on their residual)
converges to the closest point.  The signed distance is ``|x - p|`` with the sign of ``f(x)``,
the normal ``grad f(p) / |grad f(p)|``.  From a point inside, where the distance to the surface
has stationary points besides its minimum, the projection also starts where rays along the axes
and the gradient leave the region (a shape that knows better starting points, such as a
superellipsoid's radial projection, offers them by :meth:`LevelSetGeometry.projection_starts`);
the nearest converged answer is kept.  A projection started from a hint (the closest points of
nearby points) keeps its answer without the other starts where that is safe, or where no other
start is tried: outside the region (outside a region not known to be convex no start is
certified, and the hint is the likeliest), within round-off of the point, or inside a convex
region where the point is shallow for the surface's curvature there (every stationary point is
at least as far as the closest, so the depth errs only towards too deep, and its tangent plane
still bounds the convex signed distance from below).  Where no start converges the best
estimate is used and a :class:`~shapeopt.ShapeOptWarning` says how many points, and why that
may be.
"""

from __future__ import annotations

import warnings

import numpy as np
from numpy.typing import ArrayLike

from .._typing import FloatArray
from ..errors import ShapeOptWarning
from .obstacle import Obstacle, Proximity, as_points

__all__ = ["LevelSetGeometry"]

_SURFACE_STEPS = 40
_NEWTON_STEPS = 40
_BACKTRACKS = 12
_RAY_DOUBLINGS = 40
_RAY_BISECTIONS = 30
#: a hint's stationary point this near its point (times its coordinates) is kept wherever
#: the point is
_SHALLOW = 1e-9
#: inside a convex region, a stationary point is kept as the closest where the point lies
#: less than this fraction of the local radius of curvature below it
_LOCAL_DEPTH = 0.25
_LOCAL_LIMIT = 1e-2


class LevelSetGeometry(Obstacle):
    """Obstacle geometry of the region ``{f < 0}`` of a level set (module docstring).

    A subclass (or a mixin partner) provides the point functions ``values_at(points)`` ``(n,)``,
    ``gradient_at(points)`` ``(n, dim)`` and ``hessian_at(points)`` ``(n, dim, dim)``.
    """

    kind = "level set"

    def values_at(self, points: ArrayLike) -> FloatArray:
        raise NotImplementedError(f"{type(self).__name__} does not implement values_at")

    def gradient_at(self, points: ArrayLike) -> FloatArray:
        raise NotImplementedError(f"{type(self).__name__} does not implement gradient_at")

    def hessian_at(self, points: ArrayLike) -> FloatArray:
        raise NotImplementedError(f"{type(self).__name__} does not implement hessian_at")

    def projection_starts(self, points: FloatArray) -> list[FloatArray]:
        """Points ``(n, dim)`` near the surface from which the projection of ``points`` (inside
        the region, where stationary points other than the closest exist) starts besides the
        points themselves; each start is projected and the nearest converged result kept.
        Default: where rays along the coordinate axes (both ways) and along the gradient leave
        the region."""
        f = self.values_at(points)
        inside = f < 0
        if not inside.any():
            return []
        P = points[inside]
        g = self.gradient_at(P)
        dim = P.shape[1]
        directions = [np.divide(g, np.linalg.norm(g, axis=1, keepdims=True), out=np.zeros_like(g),
                                where=np.linalg.norm(g, axis=1, keepdims=True) > 0)]
        for i in range(dim):  # the axes, not the points
            e = np.zeros_like(P)
            e[:, i] = 1.0
            directions += [e, -e]
        with np.errstate(divide="ignore", invalid="ignore"):
            first = np.abs(f[inside]) / np.linalg.norm(g, axis=1)  # the first-order distance to the surface
        first = np.where(np.isfinite(first) & (first > 0), first, 1e-3 * np.maximum(1.0, np.abs(P).max(axis=1)))
        k = len(directions)
        exits = self._ray_exit(np.tile(P, (k, 1)), np.concatenate(directions), np.tile(first, k))  # every ray at once
        starts = []
        for e in np.split(exits, k):
            start = points.copy()
            start[inside] = e
            starts.append(start)
        return starts

    def _ray_exit(self, P, d, first):
        """Where rays ``P + t d`` from inside leave the region (``f`` turns non-negative):
        steps doubling from ``first``, then bisection; a ray that never leaves stays at ``P``."""
        lo, hi = np.zeros(P.shape[0]), first.copy()
        open_ = self.values_at(P + hi[:, None] * d) < 0
        for _ in range(_RAY_DOUBLINGS):
            if not open_.any():
                break
            lo[open_], hi[open_] = hi[open_], 2.0 * hi[open_]
            open_[open_] = self.values_at(P[open_] + hi[open_, None] * d[open_]) < 0
        for _ in range(_RAY_BISECTIONS):  # bisection rounds, each over every ray
            mid = 0.5 * (lo + hi)
            outside = self.values_at(P + mid[:, None] * d) >= 0
            hi, lo = np.where(outside, mid, hi), np.where(outside, lo, mid)
        return np.where(open_[:, None], P, P + hi[:, None] * d)

    # -- the protocol -------------------------------------------------------------------------
    def point_proximity(self, points: ArrayLike, part: ArrayLike | None = None,
                        hint: ArrayLike | None = None) -> Proximity:
        P = as_points(points)
        f = self.values_at(P)
        Q = self._project(P, None if hint is None else np.asarray(hint, dtype=float), f)
        g = self.gradient_at(Q)
        distance = np.sign(f) * np.linalg.norm(P - Q, axis=1)
        length = np.linalg.norm(g, axis=1, keepdims=True)
        return Proximity.at_points(P, distance, Q, np.divide(g, length, out=np.zeros_like(g), where=length > 0))

    def distance_hessian(self, points: ArrayLike, part: ArrayLike | None = None) -> FloatArray:
        """``S (I + d S)^-1`` with ``S = P H P / |grad f|`` the shape operator at the closest
        point (``H`` the Hessian of ``f`` there, ``P`` the projection onto the tangent plane)
        and ``d`` the signed distance."""
        return self.proximity_hessian(self.point_proximity(as_points(points), part))

    def proximity_hessian(self, near: Proximity) -> FloatArray:
        """:meth:`distance_hessian` from the closest points, normals and distances ``near``
        holds: no projection."""
        Q, n = near.on_obstacle, near.normal
        dim = Q.shape[1]
        g = self.gradient_at(Q)
        tangent = np.eye(dim)[None] - n[:, :, None] * n[:, None, :]
        with np.errstate(divide="ignore", invalid="ignore"):
            shape = tangent @ self.hessian_at(Q) @ tangent / np.linalg.norm(g, axis=1)[:, None, None]
        return shape @ np.linalg.inv(np.eye(dim)[None] + near.distance[:, None, None] * shape)

    def depth(self, points: ArrayLike) -> FloatArray:
        P = as_points(points)
        out = np.zeros(P.shape[0])
        inside = self.values_at(P) < 0  # the others are at depth 0: nothing to project
        if inside.any():
            out[inside] = np.maximum(-self.signed_distance(P[inside]), 0.0)
        return out

    # -- the projection -----------------------------------------------------------------------
    def _project(self, P: FloatArray, hint: FloatArray | None, f: FloatArray) -> FloatArray:
        """Closest points of the surface to ``P``.  The projection starts from ``hint`` when given
        (the closest points of nearby points, e.g. a descent's previous iterate), else
        from the points themselves; its answer is kept where the distance has one
        stationary point (:meth:`_one_stationary_point`), outside the region (the other
        starts are for points inside; outside a region not known to be convex no start
        certifies the closest point, and a nearby point's is the likeliest), where it
        lies within round-off of the point (the distance is no larger, so it errs by
        less than that), and inside a convex region where the point is shallow for the
        surface's curvature there (:meth:`_locally_single`).  Elsewhere, and where the
        projection does not converge, every start of :meth:`projection_starts` is tried
        (:meth:`_search`).  ``f``: the level set's values at ``P``."""
        single = self._one_stationary_point(P, f)
        first = P if hint is None else np.array(hint, dtype=float)
        Q, converged = self._stationary_point(P, self._onto_surface(first))
        shallow = np.linalg.norm(P - Q, axis=1) <= _SHALLOW * np.maximum(1.0, np.abs(P).max(axis=1))
        # outside a region not known to be convex one start is all there is (the others are
        # for points inside): the hint's where given, else the point's own
        single = single | (f >= 0)
        keep = converged & (single | shallow)
        local = np.flatnonzero(converged & ~keep)
        if local.size and self.convex:
            keep[local] = self._locally_single(P[local], Q[local])
        again = ~keep
        if again.any():
            Q[again] = self._search(P[again], single[again], f[again], P.shape[0])
        return Q

    def _locally_single(self, P, Q):
        """Whether stationary points ``Q`` of points ``P`` inside a convex region are their
        closest: ``P`` no deeper below ``Q`` than :data:`_LOCAL_DEPTH` of the smallest
        radius of curvature there.  A nearer surface point would lie within twice that depth
        of ``Q`` and curve away from the tangent plane faster than that radius; a smooth
        surface's curvature changes little so near.  Where it errs, the depth it gives is too
        large (every stationary point is at least as far as the closest), never too small."""
        g = self.gradient_at(Q)
        length = np.linalg.norm(g, axis=1)
        n = np.divide(g, length[:, None], out=np.zeros_like(g), where=length[:, None] > 0)
        tangent = np.eye(P.shape[1])[None] - n[:, :, None] * n[:, None, :]
        with np.errstate(divide="ignore", invalid="ignore"):
            shape = tangent @ self.hessian_at(Q) @ tangent / length[:, None, None]
        curvature = np.abs(np.linalg.eigvalsh(0.5 * (shape + shape.transpose(0, 2, 1)))).max(axis=1)
        depth = np.linalg.norm(P - Q, axis=1)
        shallow = depth <= _LOCAL_LIMIT * np.maximum(1.0, np.abs(P).max(axis=1))
        return shallow & np.isfinite(curvature) & (depth * curvature <= _LOCAL_DEPTH)

    def _search(self, P, single, f, asked):
        """Closest points from every start: the points themselves, and where they lie inside
        with other stationary points (not ``single``) those of :meth:`projection_starts`; the
        nearest converged answer is kept, a warning says where none converged (of the
        ``asked`` points projected).  ``f``: the level set's values at ``P``."""
        best = np.full(P.shape, np.nan)
        best_distance = np.full(P.shape[0], np.inf)
        found = np.zeros(P.shape[0], dtype=bool)
        starts = [(np.arange(P.shape[0]), P)]
        more = np.flatnonzero(~single & (f < 0))  # inside, where other stationary points are
        if more.size:
            starts += [(more, start) for start in self.projection_starts(P[more])]
        # every start's projection at once, then the nearest converged one per point
        rows = np.concatenate([r for r, _ in starts])
        Q, converged = self._stationary_point(P[rows], self._onto_surface(
            np.concatenate([np.array(start, dtype=float) for _, start in starts])))
        d = np.linalg.norm(P[rows] - Q, axis=1)
        for chunk in np.split(np.arange(rows.size), np.cumsum([r.size for r, _ in starts])[:-1]):
            r, c, dc = rows[chunk], converged[chunk], d[chunk]
            was = found[r]
            better = (c & (~was | (dc < best_distance[r]))) | (~was & ~c & (dc < best_distance[r]))
            best[r[better]], best_distance[r[better]] = Q[chunk][better], dc[better]
            found[r] |= c
        if not found.all():
            warnings.warn(
                f"{self!r}: the closest-point projection did not converge for {np.count_nonzero(~found)} of "
                f"{asked} points (the gradient of the level set vanishes or changes too fast near them); their "
                f"distances are estimates: give the level set a nonzero gradient near its zero set, or use an "
                f"obstacle with a closed-form distance", ShapeOptWarning, stacklevel=4)
        return best

    def _one_stationary_point(self, P, f):
        """The points whose distance to the surface has no stationary point but the closest:
        outside a convex region, and inside it nearer (to first order) than half its smallest
        radius of curvature, where no point has two closest ones (``f``: the level set's
        values at ``P``)."""
        if not self.convex:
            return np.zeros(P.shape[0], dtype=bool)
        single = f > 0
        radius = self.curvature_radius
        if radius is not None and np.isfinite(radius):
            with np.errstate(divide="ignore", invalid="ignore"):
                depth = -f / np.linalg.norm(self.gradient_at(P), axis=1)
            single |= depth < 0.5 * radius
        return single

    def _tolerance(self, P):
        return 1e-12 * np.maximum(1.0, np.abs(P).max(axis=1))

    def _onto_surface(self, start):
        """Newton steps along the gradient onto ``f = 0``."""
        p = start.copy()
        tol = self._tolerance(p)
        active = np.ones(p.shape[0], dtype=bool)
        for _ in range(_SURFACE_STEPS):
            idx = np.flatnonzero(active)
            if idx.size == 0:
                break
            f = self.values_at(p[idx])
            g = self.gradient_at(p[idx])
            g2 = np.einsum("ni,ni->n", g, g)
            with np.errstate(divide="ignore", invalid="ignore"):
                step = np.where(g2[:, None] > 0, (f / g2)[:, None] * g, 0.0)
            p[idx] -= step
            active[idx[np.linalg.norm(step, axis=1) <= tol[idx]]] = False
        return p

    def _residual(self, x, p, mu):
        g = self.gradient_at(p)
        stationary = p - x + mu[:, None] * g
        on_surface = self.values_at(p)
        length = np.linalg.norm(g, axis=1)
        with np.errstate(divide="ignore", invalid="ignore"):
            height = np.where(length > 0, on_surface / length, np.inf)
        return stationary, on_surface, g, np.sqrt(np.einsum("ni,ni->n", stationary, stationary) + height ** 2)

    def _stationary_point(self, x, p0):
        """Newton on ``x - p = mu grad f(p)``, ``f(p) = 0`` from ``p0``: ``(p, converged)``."""
        n, dim = x.shape
        p = p0.copy()
        g0 = self.gradient_at(p)
        g2 = np.einsum("ni,ni->n", g0, g0)
        with np.errstate(divide="ignore", invalid="ignore"):
            mu = np.where(g2 > 0, np.einsum("ni,ni->n", x - p, g0) / g2, 0.0)
        tol = self._tolerance(x)
        stationary, on_surface, g, size = self._residual(x, p, mu)
        converged = size <= tol
        active = ~converged & np.isfinite(size)
        eye = np.eye(dim)
        for _ in range(_NEWTON_STEPS):
            idx = np.flatnonzero(active)
            if idx.size == 0:
                break
            H = self.hessian_at(p[idx])
            J = np.zeros((idx.size, dim + 1, dim + 1))
            J[:, :dim, :dim] = eye + mu[idx, None, None] * H
            J[:, :dim, dim] = g[idx]
            J[:, dim, :dim] = g[idx]
            rhs = -np.concatenate([stationary[idx], on_surface[idx, None]], axis=1)
            try:
                delta = np.linalg.solve(J, rhs[..., None])[..., 0]
            except np.linalg.LinAlgError:  # a singular system among them: least squares for all
                delta = np.einsum("nij,nj->ni", np.linalg.pinv(J), rhs)
            step = np.ones(idx.size)
            pending = np.ones(idx.size, dtype=bool)
            for _ in range(_BACKTRACKS):
                k = np.flatnonzero(pending)
                pt = p[idx[k]] + step[k, None] * delta[k, :dim]
                mt = mu[idx[k]] + step[k] * delta[k, dim]
                st, ft, gt, sz = self._residual(x[idx[k]], pt, mt)
                better = sz < size[idx[k]]
                j = idx[k[better]]
                p[j], mu[j], stationary[j], on_surface[j], g[j], size[j] = (pt[better], mt[better], st[better],
                                                                             ft[better], gt[better], sz[better])
                pending[k[better]] = False
                step[k[~better]] *= 0.5
                if not pending.any():
                    break
            converged[idx] = size[idx] <= tol[idx]
            active[idx[converged[idx] | pending]] = False  # converged, or no step reduced the residual
        converged |= size <= 1e3 * tol  # stalled at round-off
        return p, converged
