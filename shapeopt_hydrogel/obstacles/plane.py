"""A wall: the half-space ``normal . x - offset >= 0``, with its geometry in closed form."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from shapeopt.errors import ParameterError
from shapeopt.geometry import Proximity
from shapeopt.geometry.obstacle import as_simplices

from .base import Obstacle, check_vector

__all__ = ["Plane"]


class Plane(Obstacle):
    """``normal . x - offset >= 0``: the gel stays on the side the normal points to."""

    kind = "plane"
    exact = True
    convex = True

    def __init__(self, normal: ArrayLike, offset: float = 0.0) -> None:
        self.normal = check_vector("normal", normal, "Plane")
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
        X = as_simplices(simplices)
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
        gaps = np.broadcast_to(np.asarray(gap, dtype=float), (shape[0],))[:, None]  # one per simplex
        dA = self.signed_distance(A.reshape(-1, shape[-1])).reshape(shape[:-1]) - gaps
        dB = self.signed_distance(B.reshape(-1, shape[-1])).reshape(shape[:-1]) - gaps
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.where((dA > 0) & (dB <= 0), dA / (dA - dB), np.inf)
        t = np.where(dA <= 0, 0.0, t)
        return t.min(axis=1)

    def __repr__(self):
        return f"Plane(normal={self.normal.tolist()}, offset={self.offset!r})"
