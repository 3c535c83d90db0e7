"""Exact, vectorized geometry of points and simplices: the closest point of a segment or a
triangle to a point (with its barycentric coordinates), circumradii, and the Euclidean
projection onto the probability simplex that minimizations over a simplex step with.

Every function works on stacked arrays, one row per pair: points ``(n, dim)`` and simplices
``(n, k+1, dim)`` (``k = 0`` points, ``1`` segments, ``2`` triangles).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from .._typing import FloatArray
from ..errors import ParameterError

__all__ = ["closest_points", "closest_barycentric", "circumradii", "project_to_simplex", "barycentric_lattice"]


def _dot(a, b):
    return np.einsum("...i,...i->...", a, b)


def _segment_parameters(P, A, B):
    """``t`` in [0, 1] of the point ``A + t (B - A)`` closest to ``P`` (0 for a point-like segment)."""
    AB = B - A
    L2 = _dot(AB, AB)
    with np.errstate(invalid="ignore", divide="ignore"):
        t = np.where(L2 > 0, _dot(P - A, AB) / np.where(L2 > 0, L2, 1.0), 0.0)
    return np.clip(t, 0.0, 1.0)


def _triangle_barycentric(P, A, B, C):
    # the projection onto the plane where it falls inside the triangle, else the closest point
    # of the nearest edge: exact, and robust for degenerate (flat) triangles
    AB, AC, AP = B - A, C - A, P - A
    d00, d01, d11 = _dot(AB, AB), _dot(AB, AC), _dot(AC, AC)
    d20, d21 = _dot(AP, AB), _dot(AP, AC)
    den = d00 * d11 - d01 * d01
    proper = den > 1e-14 * d00 * d11
    safe = np.where(proper, den, 1.0)
    v = (d11 * d20 - d01 * d21) / safe
    w = (d00 * d21 - d01 * d20) / safe
    inside = proper & (v >= 0) & (w >= 0) & (v + w <= 1)
    lam = np.stack([1.0 - v - w, v, w], axis=1)
    rest = ~inside
    if rest.any():
        p, a, b, c = P[rest], A[rest], B[rest], C[rest]
        m = p.shape[0]
        t = np.stack([_segment_parameters(p, a, b), _segment_parameters(p, b, c), _segment_parameters(p, c, a)])
        ends = ((a, b), (b, c), (c, a))
        Q = np.stack([s + t[j][:, None] * (e - s) for j, (s, e) in enumerate(ends)])
        best = np.argmin(_dot(Q - p, Q - p), axis=0)
        edge_lam = np.zeros((3, m, 3))
        for j, (i0, i1) in enumerate(((0, 1), (1, 2), (2, 0))):  # the three edges, not the elements
            edge_lam[j, :, i0] = 1.0 - t[j]
            edge_lam[j, :, i1] = t[j]
        lam[rest] = edge_lam[best, np.arange(m)]
    return lam


def closest_barycentric(points: ArrayLike, simplices: ArrayLike) -> FloatArray:
    """Barycentric coordinates ``(n, k+1)`` of the point of each simplex closest to each point
    (exact; a degenerate simplex is handled as its edges).

    Parameters
    ----------
    points : array_like (n, dim)
    simplices : array_like (n, k+1, dim)
        Points (``k = 0``), segments (``k = 1``) or triangles (``k = 2``), one per point.
    """
    P = np.asarray(points, dtype=float)
    X = np.asarray(simplices, dtype=float)
    if X.ndim != 3 or P.shape != (X.shape[0], X.shape[2]) or X.shape[1] not in (1, 2, 3):
        raise ParameterError(f"closest points need points (n, dim) and points, segments or triangles "
                             f"(n, 1, 2 or 3, dim), got {P.shape} and {X.shape}")
    if X.shape[1] == 1:
        return np.ones((X.shape[0], 1))
    if X.shape[1] == 2:
        t = _segment_parameters(P, X[:, 0], X[:, 1])
        return np.stack([1.0 - t, t], axis=1)
    return _triangle_barycentric(P, X[:, 0], X[:, 1], X[:, 2])


def closest_points(points: ArrayLike, simplices: ArrayLike) -> FloatArray:
    """The point of each simplex closest to each point (exact), ``(n, dim)``.

    On a triangle it is the orthogonal projection where that falls inside, else the closest
    point of the nearest edge; degenerate simplices are handled as their edges.
    """
    X = np.asarray(simplices, dtype=float)
    return np.einsum("nk,nkd->nd", closest_barycentric(points, X), X)


def circumradii(simplices: ArrayLike) -> FloatArray:
    """Circumradius of each segment (half its length) or triangle ``(n,)``; ``inf`` for a
    degenerate triangle, 0 for a point."""
    X = np.asarray(simplices, dtype=float)
    if X.shape[1] == 1:
        return np.zeros(X.shape[0])
    if X.shape[1] == 2:
        return 0.5 * np.linalg.norm(X[:, 1] - X[:, 0], axis=1)
    u, v = X[:, 1] - X[:, 0], X[:, 2] - X[:, 0]
    if X.shape[2] == 2:
        twice_area = np.abs(u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0])
    else:
        twice_area = np.linalg.norm(np.cross(u, v), axis=1)
    lengths = np.linalg.norm(u, axis=1) * np.linalg.norm(v, axis=1) * np.linalg.norm(u - v, axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        rho = lengths / (2.0 * twice_area)
    return np.where(twice_area > 0, rho, np.inf)


def project_to_simplex(weights: ArrayLike) -> FloatArray:
    """The Euclidean projection of each row of ``weights`` ``(n, m)`` onto the probability
    simplex ``{w >= 0, sum w = 1}`` (the sort-based algorithm, vectorized over rows)."""
    W = np.asarray(weights, dtype=float)
    m = W.shape[1]
    U = -np.sort(-W, axis=1)
    cumulative = np.cumsum(U, axis=1) - 1.0
    index = np.arange(1, m + 1)
    positive = U - cumulative / index > 0
    rho = m - 1 - np.argmax(positive[:, ::-1], axis=1)  # the last index where the test holds
    theta = cumulative[np.arange(W.shape[0]), rho] / (rho + 1.0)
    return np.maximum(W - theta[:, None], 0.0)


def barycentric_lattice(vertices: int, divisions: int) -> FloatArray:
    """The barycentric coordinates ``(s, vertices)`` of the regular lattice that divides every
    edge of a simplex into ``divisions`` equal parts (its vertices included)."""
    if vertices == 1:
        return np.ones((1, 1))
    grids = np.meshgrid(*[np.arange(divisions + 1)] * (vertices - 1), indexing="ij")
    counts = np.stack([g.ravel() for g in grids], axis=1)
    counts = counts[counts.sum(axis=1) <= divisions]
    return np.c_[divisions - counts.sum(axis=1), counts] / float(divisions)
