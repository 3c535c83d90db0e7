"""Hard obstacles as level-set ScalarPotentials that know their geometry (the paper's beads
and walls).

Each obstacle is a :class:`~shapeopt_hydrogel.potentials.ScalarPotential` ``f`` whose
one-sided local constraint ``f >= 0`` keeps the gel outside it (or, for a plane, on its
positive side), as in the paper's Morpho scripts::

    prob.add_local_constraint(Sphere((0, 0, 1.5), 0.5), onesided=True)

* ``Sphere(center, radius)``:          ``f = |x - c|^2 / r^2 - 1``
* ``Ellipsoid(center, radii)``:        ``f = sum_i ((x_i - c_i) / r_i)^2 - 1``
* ``Superellipsoid(center, radii, n)``: ``f = sum_i |(x_i - c_i) / r_i|^n - 1`` (n >= 2)
* ``Plane(normal, offset)``:           ``f = normal . x - offset`` (not normalized: the
  constraint set is what matters; ``Plane((0, 0, 1), -1)`` is the wall ``z + 1 >= 0``)
* ``Beads(centers, radius)``:          the union of equal spheres as one constraint,
  ``f(x) = min_b |x - c_b|^2 / r^2 - 1``; each vertex looks up only its nearest bead in a
  KD-tree built once, so 40 beads on 10^4 vertices cost one tree query, not 4*10^5
  evaluations.

Values, gradients and Hessians are exact and vectorized, and handed to the ScalarPotential
as its point functions, so nothing is traced with sympy.  ``contains(points)`` says which
points are strictly inside (``f < 0``).

Every obstacle implements the geometry protocol of :class:`shapeopt.geometry.Obstacle`:
signed distances, closest points and normals of points, the proximity of segments and
triangles (the least signed distance over each, where it is attained) and the first contact
of moving ones.  Spheres, beads and planes answer in closed form; an ellipsoid's distance of
a point is exact (the root of one monotone function, bracketed and bisected), and its
proximity of a simplex a converged minimization, which is global because an ellipsoid is
convex; a superellipsoid projects points onto its surface by Newton's method from its radial
projection (:class:`shapeopt.geometry.LevelSetGeometry`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from shapeopt.errors import FunctionalError, ParameterError
from shapeopt.geometry import QUARTER_TURN_SAGITTA, Proximity, closest_barycentric

from .potentials import ScalarPotential

if TYPE_CHECKING:
    from shapeopt.constraints import Constraint
    from shapeopt.selection import Selection

__all__ = ["Obstacle", "Sphere", "Ellipsoid", "Superellipsoid", "Plane", "Beads"]

_NEWTON_STEPS = 100


def _vector(name, value, owner):
    try:
        v = np.array(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ParameterError(f"{owner} {name} must be a vector of numbers, got {value!r}") from None
    if not 1 <= v.size <= 3 or not np.all(np.isfinite(v)):
        raise ParameterError(f"{owner} {name} must be a finite vector of 1 to 3 numbers, got {value!r}")
    return v


def _positive(name, value, owner, size=None):
    v = np.array(value, dtype=float).reshape(-1) if np.ndim(value) else np.array([float(value)])
    if not np.all(np.isfinite(v)) or np.any(v <= 0):
        raise ParameterError(f"{owner} {name} must be finite and > 0, got {value!r}")
    if size is not None and v.size not in (1, size):
        raise ParameterError(f"{owner} {name} must have 1 or {size} entries (one per coordinate), got {v.size}")
    return v


def _unit(vectors):
    length = np.linalg.norm(vectors, axis=-1, keepdims=True)
    return np.divide(vectors, length, out=np.zeros_like(vectors), where=length > 0)


def _sphere_proximity(X, centers, radius, parts):
    """Exact proximity of simplices ``X`` to spheres of one radius, ``centers`` ``(n, dim)``
    one per simplex: the closest point of the simplex to the centre."""
    lam = closest_barycentric(centers, X)
    x = np.einsum("nk,nkd->nd", lam, X)
    offset = x - centers
    dist = np.linalg.norm(offset, axis=1)
    direction = _unit(offset)
    direction[dist == 0, -1] = 1.0  # a simplex through the centre: any direction is as deep
    return Proximity(dist - radius, x, centers + radius * direction, direction, lam, parts, dist - radius)


def _point_sphere_contact(A, B, centers, radius, gap):
    """The first ``t`` in [0, 1] at which the point moving from ``A`` to ``B`` comes within
    ``gap`` of a sphere: the smaller root of ``|A + t (B - A) - c| = R + gap`` (0 if it starts
    within, inf if it never comes)."""
    D = B - A
    E = A - centers
    reach = radius + gap
    a = np.einsum("ni,ni->n", D, D)
    b = np.einsum("ni,ni->n", E, D)
    c = np.einsum("ni,ni->n", E, E) - reach * reach
    disc = b * b - a * c
    t = np.full(A.shape[0], np.inf)
    with np.errstate(invalid="ignore", divide="ignore"):
        root = np.where(b < 0, c / (-b + np.sqrt(np.maximum(disc, 0.0))), np.inf)  # the smaller root, stably
    hits = (c > 0) & (a > 0) & (disc >= 0) & (b < 0) & (root <= 1.0)
    t[hits] = root[hits]
    t[c <= 0] = 0.0
    return t


class Obstacle(ScalarPotential):
    """Base of the analytic level sets: subclasses implement ``_level(P)``,
    ``_level_gradient(P)`` and ``_level_hessian(P)`` on points ``(n, dim)``, and the
    ScalarPotential evaluates them as given (nothing is traced); the geometry protocol
    (:class:`shapeopt.geometry.Obstacle`) comes from the level set unless a subclass has
    closed forms."""

    _level: Callable[[NDArray[np.float64]], NDArray[np.float64]]
    _level_gradient: Callable[[NDArray[np.float64]], NDArray[np.float64]]
    _level_hessian: Callable[[NDArray[np.float64]], NDArray[np.float64]]

    def __init__(self) -> None:
        super().__init__(self._level, gradient=self._level_gradient, hessian=self._level_hessian)

    def _check_dim(self, P, size):
        if P.shape[1] != size:
            raise FunctionalError(f"{type(self).__name__} is {size}-dimensional; the points are {P.shape[1]}-dimensional")

    def contains(self, points: ArrayLike, tol: float = 0.0) -> NDArray[np.bool_]:
        """Boolean mask of points strictly inside the obstacle (``f < -tol``)."""
        return self.values_at(points) < -tol



class Superellipsoid(Obstacle):
    """``sum_i |(x_i - c_i) / r_i|^n - 1 >= 0`` outside; ``n = 2`` is an ellipsoid."""

    kind = "superellipsoid"
    convex = True

    def __init__(self, center: ArrayLike, radii: ArrayLike, n: float = 4) -> None:
        self.center = _vector("center", center, type(self).__name__)
        self.radii = np.broadcast_to(_positive("radii", radii, type(self).__name__, self.center.size),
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
        return Proximity.at_points(P, distance, Q, _unit((Q - self.center) / self.radii ** 2))

    def __repr__(self):
        return f"Ellipsoid(center={self.center.tolist()}, radii={self.radii.tolist()})"


class Sphere(Ellipsoid):
    """``|x - c|^2 / r^2 - 1 >= 0`` outside the sphere (a disk in 2D)."""

    kind = "sphere"
    exact = True

    def __init__(self, center: ArrayLike, radius: float) -> None:
        r = _positive("radius", radius, "Sphere")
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
        return _sphere_proximity(P[:, None, :], np.broadcast_to(self.center, P.shape), self.radius,
                                 np.zeros(P.shape[0], dtype=np.int64))

    def proximity(self, simplices, part=None, start=None):
        X = np.asarray(simplices, dtype=float).reshape(len(simplices), -1, self.center.size)
        C = np.broadcast_to(self.center, (X.shape[0], X.shape[2]))
        return _sphere_proximity(X, C, self.radius, np.zeros(X.shape[0], dtype=np.int64))

    def first_contact(self, start, end, part=None, gap=0.0, tolerance=None):
        A, B = np.asarray(start, dtype=float), np.asarray(end, dtype=float)
        if A.ndim == 3 and A.shape[1] == 1:
            return _point_sphere_contact(A[:, 0], B[:, 0], self.center, self.radius, gap)
        return super().first_contact(A, B, part, gap, tolerance)

    def __repr__(self):
        return f"Sphere(center={self.center.tolist()}, radius={self.radius!r})"


class Plane(Obstacle):
    """``normal . x - offset >= 0``: the gel stays on the side the normal points to."""

    kind = "plane"
    exact = True
    convex = True

    def __init__(self, normal: ArrayLike, offset: float = 0.0) -> None:
        self.normal = _vector("normal", normal, "Plane")
        if not np.any(self.normal != 0):
            raise ParameterError("Plane normal must not be the zero vector")
        offset = float(offset)
        if not np.isfinite(offset):
            raise ParameterError(f"Plane offset must be finite, got {offset!r}")
        self.offset = offset
        self._unit_normal = self.normal / float(np.linalg.norm(self.normal))
        super().__init__()

    def _level(self, P):
        self._check_dim(P, self.normal.size)
        return P @ self.normal - self.offset

    def _level_gradient(self, P):
        self._check_dim(P, self.normal.size)
        return np.broadcast_to(self.normal, P.shape).copy()

    def _level_hessian(self, P):
        self._check_dim(P, self.normal.size)
        return np.zeros(P.shape + (P.shape[1],))

    # -- geometry ---------------------------------------------------------------------------
    @property
    def dim(self) -> int:
        return int(self.normal.size)

    @property
    def curvature_radius(self) -> float:
        return np.inf

    def point_proximity(self, points, part=None, hint=None):
        P = self._points(points)
        d = self.values_at(P) / float(np.linalg.norm(self.normal))
        return Proximity.at_points(P, d, P - d[:, None] * self._unit_normal, np.broadcast_to(self._unit_normal, P.shape))

    def near(self, points, reach):
        """Every point: its exact distance costs no more than a broad phase would."""
        n = self._points(points).shape[0]
        return np.arange(n), np.zeros(n, dtype=np.int64)

    def proximity(self, simplices, part=None, start=None):
        """A simplex comes closest to a plane (or goes deepest behind it) at a vertex."""
        X = np.asarray(simplices, dtype=float).reshape(len(simplices), -1, self.normal.size)
        d = (self.values_at(X.reshape(-1, X.shape[2])) / float(np.linalg.norm(self.normal))).reshape(X.shape[:2])
        j = np.argmin(d, axis=1)
        rows = np.arange(X.shape[0])
        lam = np.zeros(X.shape[:2])
        lam[rows, j] = 1.0
        x = X[rows, j]
        return Proximity(d[rows, j], x, x - d[rows, j, None] * self._unit_normal,
                         np.broadcast_to(self._unit_normal, x.shape).copy(), lam, np.zeros(X.shape[0], dtype=np.int64),
                         d[rows, j])

    def first_contact(self, start, end, part=None, gap=0.0, tolerance=None):
        """Exact: each vertex's distance is linear along the step; the first vertex to come
        within ``gap`` decides."""
        A, B = np.asarray(start, dtype=float), np.asarray(end, dtype=float)
        shape = A.shape
        dA = self.signed_distance(A.reshape(-1, shape[-1])).reshape(shape[:-1]) - gap
        dB = self.signed_distance(B.reshape(-1, shape[-1])).reshape(shape[:-1]) - gap
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.where((dA > 0) & (dB <= 0), dA / (dA - dB), np.inf)
        t = np.where(dA <= 0, 0.0, t)
        return t.min(axis=1)

    def __repr__(self):
        return f"Plane(normal={self.normal.tolist()}, offset={self.offset!r})"


class Beads(Obstacle):
    """Equal hard spheres as one level set: ``f(x) = min_b |x - c_b|^2 / r^2 - 1``.

    ``f >= 0`` exactly when ``x`` is outside every bead.  Each point is tested against its
    nearest bead only (a ``scipy.spatial.cKDTree`` of the centres, built once): the nearest
    centre is the bead of smallest level-set value because the radii are equal.  Gradient
    ``2 (x - c_nearest) / r^2`` and Hessian ``2 I / r^2`` are exact away from points
    equidistant from two centres (a set of measure zero, between beads).  As an obstacle of
    the geometry protocol every bead is a part, measured exactly.

    Parameters
    ----------
    centers : array_like ``(n_beads, dim)``
    radius : float
    """

    kind = "bead"
    exact = True

    def __init__(self, centers: ArrayLike, radius: float) -> None:
        from scipy.spatial import cKDTree

        C = np.array(centers, dtype=float)
        if C.ndim == 1:
            C = C[None, :]
        if C.ndim != 2 or C.shape[0] == 0 or not 1 <= C.shape[1] <= 3 or not np.all(np.isfinite(C)):
            raise ParameterError(f"Beads centers must be a finite (n_beads, dim) array, got shape {np.shape(centers)}")
        r = _positive("radius", radius, "Beads")
        if r.size != 1:
            raise ParameterError("Beads need one common radius; add Sphere constraints for beads of other sizes")
        self.centers = C
        self.radius = float(r[0])
        self._tree = cKDTree(C)
        super().__init__()

    def nearest(self, points: ArrayLike) -> NDArray[np.int_]:
        """Index of the nearest bead of each point ``(n,)``."""
        P = self._points(points)
        self._check_dim(P, self.centers.shape[1])
        return self._tree.query(P, k=1)[1]

    def spheres(self) -> list[Sphere]:
        """The beads as separate :class:`Sphere` obstacles."""
        return [Sphere(c, self.radius) for c in self.centers]

    def constraint(self, selection: Selection | None = None) -> Constraint:
        """One smooth one-sided constraint per bead
        (:class:`~shapeopt_hydrogel.bead_contacts.BeadContacts`): a vertex in the crease
        between overlapping beads has one row per bead, where the union's level set has a kink."""
        from .bead_contacts import BeadContacts

        return BeadContacts(self.centers, self.radius, selection)

    def _offsets(self, P):
        return (P - self.centers[self.nearest(P)]) / self.radius

    def _level(self, P):
        u = self._offsets(P)
        return np.einsum("pi,pi->p", u, u) - 1.0

    def _level_gradient(self, P):
        return 2.0 * self._offsets(P) / self.radius

    def _level_hessian(self, P):
        self._check_dim(P, self.centers.shape[1])
        H = np.zeros(P.shape + (P.shape[1],))
        idx = np.arange(P.shape[1])
        H[:, idx, idx] = 2.0 / self.radius ** 2
        return H

    # -- geometry: every bead a part ------------------------------------------------------------
    @property
    def n_parts(self) -> int:
        return int(self.centers.shape[0])

    @property
    def dim(self) -> int:
        return int(self.centers.shape[1])

    @property
    def scale(self) -> float:
        return self.radius

    @property
    def curvature_radius(self) -> float:
        return self.radius

    def part_of(self, points):
        return self.nearest(points)

    def part_label(self, part):
        return f"bead {int(part)} (radius {self.radius:.3g})"

    def interior_points(self):
        return self.centers.copy(), np.arange(self.n_parts)

    def near(self, points, reach):
        P = self._points(points)
        self._check_dim(P, self.centers.shape[1])
        reach = np.broadcast_to(np.asarray(reach, dtype=float), (P.shape[0],))
        lists = self._tree.query_ball_point(P, self.radius + np.maximum(reach, 0.0))
        counts = np.fromiter((len(x) for x in lists), dtype=np.int64, count=len(lists))  # one per point
        parts = np.concatenate([np.asarray(x, dtype=np.int64) for x in lists]) if counts.sum() else \
            np.zeros(0, dtype=np.int64)
        return np.repeat(np.arange(P.shape[0]), counts), parts

    def point_proximity(self, points, part=None, hint=None):
        P = self._points(points)
        self._check_dim(P, self.centers.shape[1])
        beads = self.nearest(P) if part is None else np.broadcast_to(np.asarray(part, dtype=np.int64), (P.shape[0],))
        return _sphere_proximity(P[:, None, :], self.centers[beads], self.radius, beads.copy())

    def distance_hessian(self, points, part=None):
        """Of the nearest (or the given) bead: ``(I - u u^T) / |x - c|``."""
        P = self._points(points)
        beads = self.nearest(P) if part is None else np.broadcast_to(np.asarray(part, dtype=np.int64), (P.shape[0],))
        offset = P - self.centers[beads]
        r = np.linalg.norm(offset, axis=1)
        u = _unit(offset)
        with np.errstate(divide="ignore", invalid="ignore"):
            return (np.eye(P.shape[1])[None] - u[:, :, None] * u[:, None, :]) / r[:, None, None]

    def _candidates(self, X):
        """(simplex, bead) pairs that may be nearest: every bead whose centre is within the
        nearest centre's distance plus twice the simplex's reach of its centroid."""
        centroids = X.mean(axis=1)
        reach = np.linalg.norm(X - centroids[:, None], axis=2).max(axis=1)
        nearest = self._tree.query(centroids, k=1)[0]
        lists = self._tree.query_ball_point(centroids, nearest + 2.0 * reach + 1e-12 * self.radius)
        counts = np.fromiter((len(x) for x in lists), dtype=np.int64, count=len(lists))  # one per simplex
        return np.repeat(np.arange(X.shape[0]), counts), np.concatenate([np.asarray(x, dtype=np.int64) for x in lists])

    def proximity(self, simplices, part=None, start=None):
        X = np.asarray(simplices, dtype=float).reshape(len(simplices), -1, self.centers.shape[1])
        if part is not None:
            parts = np.broadcast_to(np.asarray(part, dtype=np.int64), (X.shape[0],)).copy()
            return _sphere_proximity(X, self.centers[parts], self.radius, parts)
        index, beads = self._candidates(X)
        pairs = _sphere_proximity(X[index], self.centers[beads], self.radius, beads)
        order = np.lexsort((pairs.distance, index))
        first = order[np.r_[True, index[order][1:] != index[order][:-1]]]
        return pairs.take(first)

    def first_contact(self, start, end, part=None, gap=0.0, tolerance=None):
        """Per bead that the moving simplex may reach (its sweep's reach from the start), the
        sphere's first contact; the earliest over those beads."""
        A, B = np.asarray(start, dtype=float), np.asarray(end, dtype=float)
        if part is not None:
            parts = np.broadcast_to(np.asarray(part, dtype=np.int64), (A.shape[0],))
            return self._pair_contact(A, B, parts, gap, tolerance)
        centroids = A.mean(axis=1)
        reach = np.linalg.norm(A - centroids[:, None], axis=2).max(axis=1) + np.linalg.norm(B - A, axis=2).max(axis=1)
        lists = self._tree.query_ball_point(centroids, self.radius + gap + reach + 1e-12 * self.radius)
        counts = np.fromiter((len(x) for x in lists), dtype=np.int64, count=len(lists))  # one per simplex
        if counts.sum() == 0:
            return np.full(A.shape[0], np.inf)
        index = np.repeat(np.arange(A.shape[0]), counts)
        beads = np.concatenate([np.asarray(x, dtype=np.int64) for x in lists])
        t = self._pair_contact(A[index], B[index], beads, gap, tolerance)
        out = np.full(A.shape[0], np.inf)
        np.minimum.at(out, index, t)
        return out

    def _pair_contact(self, A, B, beads, gap, tolerance):
        if A.shape[1] == 1:
            return _point_sphere_contact(A[:, 0], B[:, 0], self.centers[beads], self.radius, gap)
        return super().first_contact(A, B, beads, gap, tolerance)

    def __repr__(self):
        return f"Beads({self.centers.shape[0]} beads, radius={self.radius!r})"
