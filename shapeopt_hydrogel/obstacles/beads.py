"""Equal hard beads as one obstacle: the union of spheres as one level set (each point against
its nearest bead, found in a KD-tree), every bead a part of the geometry, measured exactly."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from shapeopt.errors import ParameterError
from shapeopt.geometry.obstacle import as_simplices

from .base import Obstacle, check_positive, point_sphere_contact, sphere_proximity, unit
from .ellipsoids import Sphere

if TYPE_CHECKING:
    from shapeopt.constraints import Constraint
    from shapeopt.selection import Selection

__all__ = ["Beads"]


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
        r = check_positive("radius", radius, "Beads")
        if r.size != 1:
            raise ParameterError("Beads need one common radius; add Sphere constraints for beads of other sizes")
        self.centers = C
        self.radius = float(r[0])
        self._tree = cKDTree(C)
        super().__init__()

    def placed(self, positions: ArrayLike) -> Beads:
        """The same beads with their centres at ``positions`` ``(n_beads, dim)`` (kept until
        other positions are asked): what a constraint whose parts move, or whose positions are
        parameters of a sensitivity, measures against."""
        P = np.asarray(positions, dtype=float)
        key = P.tobytes()
        if getattr(self, "_placed_key", None) != key:
            self._placed, self._placed_key = Beads(P, self.radius), key
        return self._placed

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
        from ..bead_contacts import BeadContacts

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
        """The (point, bead) pairs within the bead's radius plus ``reach`` of its centre: the
        points within the largest reach of each bead (one KD-tree query per bead: there are
        far fewer beads than points), then each point's own reach."""
        from scipy.spatial import cKDTree

        P = self._points(points)
        self._check_dim(P, self.centers.shape[1])
        reach = np.maximum(np.broadcast_to(np.asarray(reach, dtype=float), (P.shape[0],)), 0.0)
        if P.shape[0] == 0:
            return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
        lists = cKDTree(P).query_ball_point(self.centers, self.radius + float(reach.max()))
        counts = np.fromiter((len(x) for x in lists), dtype=np.int64, count=len(lists))  # one per bead
        if counts.sum() == 0:
            return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
        index = np.concatenate([np.asarray(x, dtype=np.int64) for x in lists])
        parts = np.repeat(np.arange(self.n_parts), counts)
        keep = np.linalg.norm(P[index] - self.centers[parts], axis=1) <= self.radius + reach[index]
        order = np.lexsort((parts[keep], index[keep]))
        return index[keep][order], parts[keep][order]

    def point_proximity(self, points, part=None, hint=None):
        P = self._points(points)
        self._check_dim(P, self.centers.shape[1])
        beads = self.nearest(P) if part is None else np.broadcast_to(np.asarray(part, dtype=np.int64), (P.shape[0],))
        return sphere_proximity(P[:, None, :], self.centers[beads], self.radius, beads.copy())

    def distance_hessian(self, points, part=None):
        """Of the nearest (or the given) bead: ``(I - u u^T) / |x - c|``."""
        P = self._points(points)
        beads = self.nearest(P) if part is None else np.broadcast_to(np.asarray(part, dtype=np.int64), (P.shape[0],))
        offset = P - self.centers[beads]
        r = np.linalg.norm(offset, axis=1)
        u = unit(offset)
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
        X = as_simplices(simplices)
        if part is not None:
            parts = np.broadcast_to(np.asarray(part, dtype=np.int64), (X.shape[0],)).copy()
            return sphere_proximity(X, self.centers[parts], self.radius, parts)
        index, beads = self._candidates(X)
        pairs = sphere_proximity(X[index], self.centers[beads], self.radius, beads)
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
            return point_sphere_contact(A[:, 0], B[:, 0], self.centers[beads], self.radius, gap)
        return super().first_contact(A, B, beads, gap, tolerance)

    def __repr__(self):
        return f"Beads({self.centers.shape[0]} beads, radius={self.radius!r})"
