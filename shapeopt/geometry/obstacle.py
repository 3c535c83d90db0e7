"""The obstacle protocol: what every obstacle knows of its own geometry.

An obstacle is a closed region of space a body must stay out of (a bead, the far side of a
wall, the inside of any level set).  The geometric checks of a solved state, the contact
analysis, the constraints and the optimizers ask an obstacle, never its type:

* of **points** ``(n, dim)``: :meth:`~Obstacle.point_proximity` — the signed distance
  (positive outside, negative inside: minus the depth), the closest point of the surface and
  the outward unit normal there — and its parts :meth:`~Obstacle.signed_distance`,
  :meth:`~Obstacle.closest_point`, :meth:`~Obstacle.normal_at`;
* of **simplices** ``(n, k+1, dim)`` — points, segments, triangles:
  :meth:`~Obstacle.proximity`, the least signed distance over each simplex (its clearance, or
  minus the depth of its deepest point), the simplex point that attains it, its closest point
  on the obstacle and its barycentric coordinates;
* of **moving simplices**: :meth:`~Obstacle.first_contact`, the first fraction of a straight
  step (every vertex moving linearly from ``start`` to ``end``) at which a simplex touches.

An obstacle may consist of several *parts* (the beads of a packing): every query takes an
optional ``part`` per row, and without one answers for the nearest part, which it reports.

A new obstacle implements :meth:`~Obstacle.point_proximity` alone (and
:meth:`~Obstacle.distance_hessian`, for Newton's curvature of constraints built on it); the
base class derives the rest.  Its simplex proximity is a converged minimization of the signed
distance over the simplex (:mod:`shapeopt.geometry.least_distance`), exact at a smooth
minimum and, for a ``convex`` obstacle, certified from below everywhere; its first contact
comes from conservative advancement (no point of a simplex moves faster than its fastest
vertex and the signed distance is 1-Lipschitz, so an advance of ``lower / speed`` cannot
touch), which never reports a contact later than it happens.  Shapes with closed forms
(spheres, planes) override both and say so with ``exact = True``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from .._typing import FloatArray, IntArray
from ..errors import ParameterError
from .least_distance import least_signed_distance
from .sensitivity import least_distance_derivatives

if TYPE_CHECKING:  # annotations only: constraints and problems ask obstacles for their geometry
    from ..constraints import Constraint
    from ..mesh import Mesh
    from ..problem import OptimizationProblem
    from ..selection import Selection

__all__ = ["Obstacle", "Proximity", "QUARTER_TURN_SAGITTA", "as_points", "as_simplices"]

#: a chord across a quarter turn of a unit circle dips this deep below the arc
QUARTER_TURN_SAGITTA = 1.0 - np.sqrt(0.5)

#: most rounds of conservative advancement
_MAX_ADVANCE = 500


def _unit(vectors):
    length = np.linalg.norm(vectors, axis=-1, keepdims=True)
    return np.divide(vectors, length, out=np.zeros_like(vectors), where=length > 0)


@dataclass
class Proximity:
    """Where points or simplices come closest to (or go deepest into) an obstacle.

    Attributes
    ----------
    distance : ndarray (n,)
        The least signed distance over each simplex: its clearance when positive, minus the
        depth of its deepest point when negative.
    on_simplex : ndarray (n, dim)
        The simplex point that attains it.
    on_obstacle : ndarray (n, dim)
        That point's closest point on the obstacle's surface.
    normal : ndarray (n, dim)
        The obstacle's outward unit normal at ``on_obstacle`` (the gradient of the signed
        distance at ``on_simplex``).
    barycentric : ndarray (n, k+1)
        ``on_simplex`` in the simplex's barycentric coordinates.
    part : ndarray of int (n,)
        The part of the obstacle measured (the nearest one, unless a part was asked for).
    lower : ndarray (n,)
        A value the least signed distance cannot be below: ``distance`` itself where that is
        exact (points, closed forms, a smooth minimum); for a convex obstacle, the bound its
        tangent planes give (:mod:`shapeopt.geometry.least_distance`), which stays honest
        where the minimum sits on a kink deep inside a body; for an obstacle that is not
        convex, ``distance`` (uncertified).  First contacts advance by it.
    """

    distance: FloatArray
    on_simplex: FloatArray
    on_obstacle: FloatArray
    normal: FloatArray
    barycentric: FloatArray
    part: IntArray
    lower: FloatArray

    @classmethod
    def at_points(cls, points: ArrayLike, distance: ArrayLike, closest: ArrayLike, normal: ArrayLike | None = None,
                  part: ArrayLike | None = None) -> Proximity:
        """The proximity of points, from their signed distances and closest points (and the
        normals there; default: the direction from the closest point, which a point on the
        surface does not have: give ``normal`` for those)."""
        P = np.asarray(points, dtype=float)
        d = np.asarray(distance, dtype=float)
        Q = np.asarray(closest, dtype=float)
        n = _unit(np.sign(d)[:, None] * (P - Q)) if normal is None else np.asarray(normal, dtype=float)
        parts = np.zeros(P.shape[0], dtype=np.int64) if part is None else np.broadcast_to(
            np.asarray(part, dtype=np.int64), (P.shape[0],)).copy()
        return cls(d, P, Q, n, np.ones((P.shape[0], 1)), parts, d)

    def take(self, rows: IntArray) -> Proximity:
        """The rows ``rows`` of every field."""
        return Proximity(self.distance[rows], self.on_simplex[rows], self.on_obstacle[rows], self.normal[rows],
                         self.barycentric[rows], self.part[rows], self.lower[rows])


def as_points(points: ArrayLike) -> FloatArray:
    """``points`` as a float array ``(n, dim)`` (one point may be given as ``(dim,)``)."""
    P = np.asarray(points, dtype=float)
    if P.ndim == 1:
        P = P[None, :]
    if P.ndim != 2 or not 1 <= P.shape[1] <= 3:
        raise ParameterError(f"points must have shape (n, dim) with dim in 1..3, got {np.shape(points)}")
    return P


def as_simplices(simplices: ArrayLike) -> FloatArray:
    """``simplices`` as a float array ``(n, k+1, dim)`` (points may be given as ``(n, dim)``)."""
    X = np.asarray(simplices, dtype=float)
    if X.ndim == 2:
        X = X[:, None, :]
    if X.ndim != 3 or X.shape[1] not in (1, 2, 3) or not 1 <= X.shape[2] <= 3:
        raise ParameterError(f"simplices must have shape (n, k+1, dim) with k+1 in 1..3 (points, segments, "
                             f"triangles), got {np.shape(simplices)}")
    return X


def _parts(part, n):
    return None if part is None else np.broadcast_to(np.asarray(part, dtype=np.int64), (n,)).copy()


class Obstacle:
    """Base of every obstacle (see the module docstring).

    Class attributes
    ----------------
    kind : str
        What messages call it ("sphere", "bead", "plane", ...).
    exact : bool
        :meth:`proximity` is a closed form, not a converged minimization.
    convex : bool
        The region is convex, so its signed distance is a convex function and a local minimum
        over a simplex is the global one.

    Properties a subclass overrides where it knows better: :attr:`n_parts`,
    :attr:`curvature_radius`, :attr:`scale`, :attr:`dim`.
    """

    kind: str = "obstacle"
    exact: bool = False
    convex: bool = False

    @property
    def n_parts(self) -> int:
        """How many parts it has (a packing of beads: one each)."""
        return 1

    @property
    def curvature_radius(self) -> float | None:
        """The smallest radius of curvature of its surface (``inf`` for a flat one; ``None``:
        unknown): what the chord error of flat faces on it is measured with."""
        return None

    @property
    def scale(self) -> float | None:
        """A length that relative tolerances use (a sphere's radius); ``None`` for an
        unbounded obstacle (a half-space), where the caller's own length serves."""
        return None

    # -- what a subclass provides ------------------------------------------------------------
    def point_proximity(self, points: ArrayLike, part: ArrayLike | None = None,
                        hint: ArrayLike | None = None) -> Proximity:
        """Signed distance, closest point, normal and part of each point (a
        :class:`Proximity` of points: :meth:`Proximity.at_points`).  ``hint``: closest points
        of nearby points found before, from which a converged projection may start."""
        raise NotImplementedError(f"{type(self).__name__} does not implement point_proximity")

    def distance_hessian(self, points: ArrayLike, part: ArrayLike | None = None) -> FloatArray:
        """Optional: the Hessian of the signed distance at each point ``(n, dim, dim)`` (for a
        surface of principal curvatures ``k_i`` at the closest point, ``k_i / (1 + d k_i)``
        along their directions and 0 along the normal).  Newton's curvature of constraints
        built on the obstacle comes from it; an obstacle without it gets none."""
        raise NotImplementedError(f"{type(self).__name__} has no distance Hessian")

    def proximity_hessian(self, near: Proximity) -> FloatArray:
        """The Hessian of the signed distance ``(n, dim, dim)`` at the points ``near.on_simplex``
        of a :class:`Proximity` just measured (their closest points and distances known): a
        converged projection need not be found again.  Default:
        :meth:`distance_hessian` of those points and parts."""
        return self.distance_hessian(near.on_simplex, near.part)

    @property
    def has_distance_hessian(self) -> bool:
        """Whether :meth:`distance_hessian` is implemented."""
        return type(self).distance_hessian is not Obstacle.distance_hessian

    # -- in a problem ---------------------------------------------------------------------------
    def constraint(self, selection: Selection | None = None) -> Constraint:
        """The one-sided constraint that keeps the vertices of ``selection`` (default: all)
        outside: :class:`~shapeopt.constraints.ObstacleConstraint`, one row per vertex whose
        residual is its signed distance.  A shape with a constraint of its own (a level set's
        rows, one row per bead) overrides it."""
        # the constraints ask obstacles for their geometry: imported here, not at the top
        from ..constraints.obstacle import ObstacleConstraint

        return ObstacleConstraint(self, selection)

    def add_to(self, problem: OptimizationProblem, selection: Selection | None = None) -> None:
        """Put the obstacle into ``problem``, acting on the vertices of ``selection``: its
        :meth:`constraint` (an obstacle with unknowns of its own, such as movable beads, adds
        those, their constraints and energies too)."""
        problem.add_constraint(self.constraint(selection))

    def report(self, mesh: Mesh) -> dict:
        """What a solved state says about the obstacle besides its geometry (JSON-ready; where
        movable beads went): empty for an obstacle that does not move."""
        return {}

    # -- points --------------------------------------------------------------------------------
    def signed_distance(self, points: ArrayLike, part: ArrayLike | None = None) -> FloatArray:
        """Signed distance of each point ``(n,)``: positive outside, negative inside."""
        return self.point_proximity(points, part).distance

    def closest_point(self, points: ArrayLike, part: ArrayLike | None = None) -> FloatArray:
        """The closest point of the surface to each point ``(n, dim)``."""
        return self.point_proximity(points, part).on_obstacle

    def normal_at(self, points: ArrayLike, part: ArrayLike | None = None) -> FloatArray:
        """The outward unit normal of the surface at each point's closest point ``(n, dim)``."""
        return self.point_proximity(points, part).normal

    def depth(self, points: ArrayLike) -> FloatArray:
        """How deep each point is inside ``(n,)``: minus its signed distance, 0 outside (a
        level set measures only the points it finds inside)."""
        return np.maximum(-self.signed_distance(points), 0.0)

    # -- parts -------------------------------------------------------------------------------
    def part_of(self, points: ArrayLike) -> IntArray:
        """The part nearest each point ``(n,)``."""
        return np.zeros(as_points(points).shape[0], dtype=np.int64)

    def part_label(self, part: int) -> str | None:
        """What messages call part ``part`` (``None``: the obstacle as a whole)."""
        return None

    def interior_points(self) -> tuple[FloatArray, IntArray]:
        """Points known to lie inside the obstacle, and their parts: ``(points (m, dim),
        parts (m,))`` (a sphere's centre).  A body that contains one covers that part of the
        obstacle, whatever its faces do.  Default: none known."""
        return np.zeros((0, self.dim or 3)), np.zeros(0, dtype=np.int64)

    def near(self, points: ArrayLike, reach: float | ArrayLike) -> tuple[IntArray, IntArray]:
        """``(index, part)``: the (point, part) pairs where the point may lie within ``reach``
        of that part or inside it (a superset: exact tests follow).  ``reach`` is one length
        or one per point."""
        P = as_points(points)
        near = self.point_proximity(P)
        index = np.flatnonzero(near.distance <= np.broadcast_to(reach, (P.shape[0],)))
        return index, near.part[index]

    @property
    def dim(self) -> int | None:
        """The dimension of the space it lives in (``None``: any)."""
        return None

    @property
    def tunnel_depth(self) -> float | None:
        """The depth past which a straight step must have gone *through* the obstacle rather
        than around it: the sagitta ``r (1 - 1/sqrt 2)`` of a chord spanning a quarter turn of
        a surface of curvature radius ``r`` (``inf`` for a flat obstacle, ``None`` when the
        curvature is unknown)."""
        r = self.curvature_radius
        return None if r is None else QUARTER_TURN_SAGITTA * float(r)

    # -- simplices -----------------------------------------------------------------------------
    def proximity(self, simplices: ArrayLike, part: ArrayLike | None = None,
                  start: ArrayLike | None = None) -> Proximity:
        """The least signed distance over each simplex ``(n, k+1, dim)``, the point that
        attains it and that point's closest point on the obstacle (:class:`Proximity`).
        ``part``: the part to measure against, per simplex (default: the nearest).
        ``start``: barycentric coordinates ``(n, k+1)`` a converged minimization may start
        from (the answer for nearby simplices); closed forms ignore it."""
        X = as_simplices(simplices)
        n, kp1, dim = X.shape
        if kp1 == 1:
            return self.point_proximity(X[:, 0], part)
        parts = _parts(part, n)
        if parts is None:
            parts = np.zeros(n, dtype=np.int64) if self.n_parts == 1 else self._nearest_part_of_simplices(X)
        lam, lower, near = least_signed_distance(
            self.point_proximity, X, parts, self.convex, self.curvature_radius,
            None if start is None else np.asarray(start, dtype=float),
            self.proximity_hessian if self.has_distance_hessian else None)
        near.barycentric, near.lower = lam, np.minimum(lower, near.distance)
        return near

    def proximity_derivatives(self, simplices: ArrayLike, part: ArrayLike | None = None,
                              start: ArrayLike | None = None) -> tuple[Proximity, FloatArray, FloatArray]:
        """:meth:`proximity`, and the gradient ``(n, k+1, dim)`` and Hessian ``(n, k+1, dim, k+1,
        dim)`` of each simplex's least signed distance with respect to its vertices
        (:mod:`shapeopt.geometry.sensitivity`: the envelope theorem, and the Hessian of a minimum
        over the face that holds the attaining point), from :meth:`distance_hessian`."""
        X = as_simplices(simplices)
        near = self.proximity(X, part, start)
        hessian = self.proximity_hessian(near)
        gradient, H = least_distance_derivatives(X, near.barycentric, near.normal, hessian)
        return near, gradient, H

    def _nearest_part_of_simplices(self, X):
        """The part nearest each simplex: the part of least proximity among those that may
        come closer than the one nearest its centroid (a subclass with a faster test
        overrides)."""
        centroids = X.mean(axis=1)
        reach = np.linalg.norm(X - centroids[:, None], axis=2).max(axis=1)
        at_centroids = self.point_proximity(centroids)
        best = at_centroids.part.copy()
        # the simplex comes within d(centroid) of the part nearest its centroid, and no part
        # farther than d(centroid) + reach from its centroid comes closer
        index, parts = self.near(centroids, np.maximum(at_centroids.distance + reach, 0.0))
        if index.size:
            d = least_signed_distance(self.point_proximity, X[index], parts, self.convex, self.curvature_radius)[2].distance
            order = np.lexsort((d, index))
            first = np.r_[True, index[order][1:] != index[order][:-1]]
            best[index[order][first]] = parts[order][first]
        return best

    # -- moving simplices ----------------------------------------------------------------------
    def first_contact(self, start: ArrayLike, end: ArrayLike, part: ArrayLike | None = None,
                      gap: float = 0.0, tolerance: float | None = None, rounds: int = _MAX_ADVANCE) -> FloatArray:
        """The first fraction ``t`` in [0, 1] of a straight step at which each simplex comes
        within ``gap`` of the obstacle ``(n,)``: its vertices move linearly from ``start`` to
        ``end`` (both ``(n, k+1, dim)``); ``inf`` where it stays farther.  A simplex that
        starts within ``gap`` gives 0.  ``gap`` is one length or one per simplex (negative:
        how deep inside counts as a contact).

        Conservative advancement (module docstring): never later than the contact, and earlier
        by at most what brings the distance within ``tolerance`` of ``gap`` (default ``1e-9``
        of the obstacle's scale, or of the step's length).  After ``rounds`` of advancement
        a simplex still advancing gives the fraction it reached (a contact is not ruled out
        before it)."""
        A, B = as_simplices(start), as_simplices(end)
        if A.shape != B.shape:
            raise ParameterError(f"first_contact needs start and end of one shape, got {A.shape} and {B.shape}")
        n = A.shape[0]
        parts = _parts(part, n)
        gaps = np.broadcast_to(np.asarray(gap, dtype=float), (n,))
        speed = np.linalg.norm(B - A, axis=2).max(axis=1)
        scale = self.scale
        tol = 1e-9 * (scale if scale is not None else max(float(speed.max(initial=0.0)), 1e-300)) \
            if tolerance is None else float(tolerance)
        t = np.zeros(n)
        result = np.full(n, np.inf)
        active = np.ones(n, dtype=bool)
        # a convex obstacle's minimization starts each round from the last round's answer; any
        # other obstacle's starts afresh, since a local minimum followed may stop being the least
        lam: FloatArray | None = None
        for _ in range(rounds):
            idx = np.flatnonzero(active)
            if idx.size == 0:
                break
            X = A[idx] + t[idx, None, None] * (B[idx] - A[idx])
            near = self.proximity(X, None if parts is None else parts[idx], None if lam is None else lam[idx])
            if self.convex:
                lam = np.zeros((n, A.shape[1])) if lam is None else lam
                lam[idx] = near.barycentric
            d = near.lower - gaps[idx]
            touching = d <= tol
            result[idx[touching]] = t[idx[touching]]
            moving = ~touching & (speed[idx] > 0)
            t[idx[moving]] += d[moving] / speed[idx[moving]]
            active[idx[~moving]] = False
            active[idx[moving][t[idx[moving]] > 1.0]] = False
        # still advancing after the last round: the time reached is before any contact
        result[active] = t[active]
        return result
