"""What the analytic obstacles share: the level-set base class (a ScalarPotential evaluated
through given point functions) and the checks and closed forms of spheres that ellipsoids and
beads both use."""

from __future__ import annotations

from typing import Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from shapeopt.errors import FunctionalError, ParameterError
from shapeopt.geometry import Proximity, closest_barycentric

from ..potentials import ScalarPotential

__all__ = ["Obstacle"]


def check_vector(name, value, owner):
    try:
        v = np.array(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ParameterError(f"{owner} {name} must be a vector of numbers, got {value!r}") from None
    if not 1 <= v.size <= 3 or not np.all(np.isfinite(v)):
        raise ParameterError(f"{owner} {name} must be a finite vector of 1 to 3 numbers, got {value!r}")
    return v


def check_positive(name, value, owner, size=None):
    v = np.array(value, dtype=float).reshape(-1) if np.ndim(value) else np.array([float(value)])
    if not np.all(np.isfinite(v)) or np.any(v <= 0):
        raise ParameterError(f"{owner} {name} must be finite and > 0, got {value!r}")
    if size is not None and v.size not in (1, size):
        raise ParameterError(f"{owner} {name} must have 1 or {size} entries (one per coordinate), got {v.size}")
    return v


def unit(vectors):
    length = np.linalg.norm(vectors, axis=-1, keepdims=True)
    return np.divide(vectors, length, out=np.zeros_like(vectors), where=length > 0)


def sphere_proximity(X, centers, radius, parts):
    """Exact proximity of simplices ``X`` to spheres of one radius, ``centers`` ``(n, dim)``
    one per simplex: the closest point of the simplex to the centre."""
    lam = closest_barycentric(centers, X)
    x = np.einsum("nk,nkd->nd", lam, X)
    offset = x - centers
    dist = np.linalg.norm(offset, axis=1)
    direction = unit(offset)
    direction[dist == 0, -1] = 1.0  # a simplex through the centre: any direction is as deep
    return Proximity(dist - radius, x, centers + radius * direction, direction, lam, parts, dist - radius)


def point_sphere_contact(A, B, centers, radius, gap):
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
