"""The (super)ellipsoids: ``sum_i |(x_i - c_i) / r_i|^n >= 1`` outside (``n = 2`` an
ellipsoid, equal radii a sphere), with their geometry: a superellipsoid's by closest-point
projection from its radial and axial starts, an ellipsoid's point distance exact (one monotone
root by Newton's method from the left), a sphere's in closed form."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from shapeopt.errors import ParameterError
from shapeopt.geometry import QUARTER_TURN_SAGITTA, Proximity
from shapeopt.geometry.obstacle import as_simplices

from .base import Obstacle, check_positive, check_vector, point_sphere_contact, sphere_proximity, unit

__all__ = ["Superellipsoid", "Ellipsoid", "Sphere"]

_NEWTON_STEPS = 100


class Superellipsoid(Obstacle):
    """``sum_i |(x_i - c_i) / r_i|^n - 1 >= 0`` outside; ``n = 2`` is an ellipsoid."""

    kind = "superellipsoid"
    convex = True

    def __init__(self, center: ArrayLike, radii: ArrayLike, n: float = 4) -> None:
        self.center = check_vector("center", center, type(self).__name__)
        self.radii = np.broadcast_to(check_positive("radii", radii, type(self).__name__, self.center.size),
                                     self.center.shape).copy()
        try:
            n = float(n)
        except (TypeError, ValueError):
            raise ParameterError(f"{type(self).__name__} exponent n must be a number >= 2, got {n!r}") from None
        if not (np.isfinite(n) and n >= 2):
            raise ParameterError(f"{type(self).__name__} exponent n must be a finite number >= 2 "
                                 f"(smooth level set with a bounded Hessian), got {n!r}")
        self.n = n
        super().__init__()

    def _scaled(self, P):
        self._check_dim(P, self.center.size)
        return (P - self.center) / self.radii

    def _level(self, P):
        u = self._scaled(P)
        if self.n == 2:
            return np.einsum("pi,pi->p", u, u) - 1.0
        return np.sum(np.abs(u) ** self.n, axis=1) - 1.0

    def _level_gradient(self, P):
        u = self._scaled(P)
        if self.n == 2:
            return 2.0 * u / self.radii
        return self.n * np.abs(u) ** (self.n - 1) * np.sign(u) / self.radii

    def _level_hessian(self, P):
        u = self._scaled(P)
        diag = self.n * (self.n - 1) * np.abs(u) ** (self.n - 2) / self.radii ** 2
        H = np.zeros(u.shape + (u.shape[1],))
        idx = np.arange(u.shape[1])
        H[:, idx, idx] = diag
        return H

    # -- geometry ---------------------------------------------------------------------------
    @property
    def dim(self) -> int:
        return int(self.center.size)

    @property
    def scale(self) -> float:
        return float(self.radii.min())

    @property
    def curvature_radius(self) -> float:
        """The smallest radius of curvature of the surface, which the chord error of flat faces
        on it is measured with: for ``sum |u_i|^n = 1`` (``n > 2``) the rounded edges,
        ``a sqrt 2 / ((n - 1) 2^(1/n))`` for the smallest radius ``a`` (0.40 a for n = 4)."""
        a, n = float(self.radii.min()), float(self.n)
        return a * np.sqrt(2.0) / ((n - 1.0) * 2.0 ** (1.0 / n))

    @property
    def tunnel_depth(self) -> float:
        """A straight step that dips deeper than the sagitta of a quarter turn of the smallest
        half-width went through the body (its flat sides allow deeper dips than the rounded
        edges' curvature would)."""
        return QUARTER_TURN_SAGITTA * float(self.radii.min())

    def interior_points(self):
        return self.center[None, :].copy(), np.zeros(1, dtype=np.int64)

    def near(self, points, reach):
        """The points within ``reach`` of the box ``|x_i - c_i| <= r_i`` that holds the body
        (no projection needed to rule the others out)."""
        P = self._points(points)
        outside = np.maximum(np.abs(P - self.center) - self.radii, 0.0)
        index = np.flatnonzero(np.linalg.norm(outside, axis=1) <= np.broadcast_to(reach, (P.shape[0],)))
        return index, np.zeros(index.size, dtype=np.int64)

    def projection_starts(self, points):
        # the surface point on the ray from the centre (in the obstacle's scaled axes), and
        # the surface points straight along each axis: one of them is near the closest point
        # from inside, where stationary points other than the closest exist
        u = self._scaled(points)
        norm = np.sum(np.abs(u) ** self.n, axis=1) ** (1.0 / self.n)
        radial = self.center + self.radii * np.divide(u, norm[:, None], out=np.zeros_like(u),
                                                      where=norm[:, None] > 0)
        starts = [radial]
        for i in range(u.shape[1]):  # the axes, not the points
            others = np.clip(np.sum(np.abs(np.delete(u, i, axis=1)) ** self.n, axis=1), 0.0, 1.0)
            reach = (1.0 - others) ** (1.0 / self.n)
            for sign in (1.0, -1.0):
                s = points.copy()
                s[:, i] = self.center[i] + sign * self.radii[i] * reach
                starts.append(s)
        return starts

    def __repr__(self):
        return f"Superellipsoid(center={self.center.tolist()}, radii={self.radii.tolist()}, n={self.n:g})"


class Ellipsoid(Superellipsoid):
    """``sum_i ((x_i - c_i) / r_i)^2 - 1 >= 0`` outside."""

    kind = "ellipsoid"

    def __init__(self, center: ArrayLike, radii: ArrayLike) -> None:
        super().__init__(center, radii, n=2)

    @property
    def curvature_radius(self) -> float:
        """The smallest radius of curvature of the surface: ``c^2 / a`` for the smallest and
        largest radii ``c`` and ``a``, at the ends of the longest axis."""
        return float(self.radii.min() ** 2 / self.radii.max())

    def projection_starts(self, points):
        return []

    def _closest(self, P):
        """Exact closest points of the surface: ``p_i = r_i^2 y_i / (r_i^2 + t)`` with ``t`` the
        root in ``(-r_min^2, inf)`` of ``sum (r_i y_i / (r_i^2 + t))^2 = 1`` (convex and
        decreasing there: Newton's method converges to it from the left),
        in the octant of ``y = |x - c|``; a point on the principal plane of the smallest axis whose
        root is not there has its closest point off that plane."""
        self._check_dim(P, self.center.size)
        y = P - self.center
        sign = np.where(y < 0, -1.0, 1.0)
        z = np.abs(y)
        r = self.radii
        r2 = r * r
        rmin = float(r.min())
        smallest = r == rmin  # the axes of the smallest radius
        zs = np.linalg.norm(z[:, smallest], axis=1)
        rz = r * z

        def excess(t):
            with np.errstate(divide="ignore", invalid="ignore"):
                # a zero component adds nothing, even at its pole
                return np.sum(np.where(rz == 0, 0.0, rz / (t[:, None] + r2)) ** 2, axis=1) - 1.0

        # off the principal plane the function has a pole at -r_min^2; on it, it is finite there
        lo = np.where(zs > 0, -rmin * rmin + rmin * zs, -rmin * rmin)
        plane = (zs == 0) & (excess(lo) <= 0)
        # Newton from the left of the root: the function is convex and decreasing, so every
        # tangent meets zero short of the root and the iterates rise to it
        t = np.where(plane, lo, lo + 1e-300)
        active = ~plane
        scale = float(r2.max())
        for _ in range(_NEWTON_STEPS):
            idx = np.flatnonzero(active)
            if idx.size == 0:
                break
            q = np.where(rz[idx] == 0, 0.0, rz[idx] / (t[idx, None] + r2))
            value = np.sum(q * q, axis=1) - 1.0
            slope = -2.0 * np.sum(q * q / (t[idx, None] + r2), axis=1)
            with np.errstate(divide="ignore", invalid="ignore"):
                step = np.where(slope < 0, -value / slope, 0.0)
            step = np.where(np.isfinite(step), np.maximum(step, 0.0), 0.0)
            t[idx] += step
            active[idx[step <= 4 * np.finfo(float).eps * (np.abs(t[idx]) + scale)]] = False
        with np.errstate(divide="ignore", invalid="ignore"):
            p = np.where(plane[:, None], 0.0, r2 * z / (t[:, None] + r2))
        if plane.any():
            q = z[plane]
            others = ~smallest
            pp = np.zeros_like(q)
            pp[:, others] = r2[others] * q[:, others] / (r2[others] - rmin * rmin)
            height = np.sqrt(np.clip(1.0 - np.sum((pp[:, others] / r[others]) ** 2, axis=1), 0.0, None))
            pp[:, np.flatnonzero(smallest)[0]] = rmin * height
            p[plane] = pp
        return self.center + sign * p

    def point_proximity(self, points, part=None, hint=None):
        P = self._points(points)
        Q = self._closest(P)
        distance = np.sign(self.values_at(P)) * np.linalg.norm(P - Q, axis=1)
        return Proximity.at_points(P, distance, Q, unit((Q - self.center) / self.radii ** 2))

    def __repr__(self):
        return f"Ellipsoid(center={self.center.tolist()}, radii={self.radii.tolist()})"


class Sphere(Ellipsoid):
    """``|x - c|^2 / r^2 - 1 >= 0`` outside the sphere (a disk in 2D)."""

    kind = "sphere"
    exact = True

    def __init__(self, center: ArrayLike, radius: float) -> None:
        r = check_positive("radius", radius, "Sphere")
        if r.size != 1:
            raise ParameterError(f"Sphere radius must be one number, got {radius!r}; use Ellipsoid for several radii")
        self.radius = float(r[0])
        super().__init__(center, self.radius)

    @property
    def curvature_radius(self) -> float:
        return self.radius

    def point_proximity(self, points, part=None, hint=None):
        P = self._points(points)
        self._check_dim(P, self.center.size)
        return sphere_proximity(P[:, None, :], np.broadcast_to(self.center, P.shape), self.radius,
                                 np.zeros(P.shape[0], dtype=np.int64))

    def proximity(self, simplices, part=None, start=None):
        X = as_simplices(simplices)
        C = np.broadcast_to(self.center, (X.shape[0], X.shape[2]))
        return sphere_proximity(X, C, self.radius, np.zeros(X.shape[0], dtype=np.int64))

    def first_contact(self, start, end, part=None, gap=0.0, tolerance=None):
        A, B = np.asarray(start, dtype=float), np.asarray(end, dtype=float)
        if A.ndim == 3 and A.shape[1] == 1:
            return point_sphere_contact(A[:, 0], B[:, 0], self.center, self.radius, gap)
        return super().first_contact(A, B, part, gap, tolerance)

    def __repr__(self):
        return f"Sphere(center={self.center.tolist()}, radius={self.radius!r})"
