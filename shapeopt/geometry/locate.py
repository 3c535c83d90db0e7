"""Which element of a mesh contains each point: a KD-tree of element centroids finds the
candidates, barycentric signs decide (vectorized over all candidate pairs)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from .._typing import IntArray

if TYPE_CHECKING:
    from ..mesh import Mesh

__all__ = ["locate_points", "INSIDE_TOLERANCE"]

#: barycentric coordinates below -this still count as inside an element
INSIDE_TOLERANCE = 1e-12


def _cross2(a, b):
    return a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]


def locate_points(mesh: Mesh, points: ArrayLike) -> IntArray:
    """A top-grade element of ``mesh`` (tetrahedra in 3D, triangles in 2D) containing each
    point ``(n,)``, or -1 for a point outside every element (the first such element found
    when a point lies on a shared face)."""
    from scipy.spatial import cKDTree

    P = np.asarray(points, dtype=float).reshape(-1, mesh.dim)
    out = np.full(P.shape[0], -1, dtype=np.int64)
    cells = mesh.cells(mesh.max_grade)
    if P.shape[0] == 0 or cells.shape[0] == 0:
        return out
    X = mesh.vertices[cells]
    centroids = X.mean(axis=1)
    reach = float(np.linalg.norm(X - centroids[:, None], axis=2).max())
    lists = cKDTree(centroids).query_ball_point(P, reach * (1 + 1e-9))
    counts = np.fromiter((len(x) for x in lists), dtype=np.int64, count=len(lists))  # one per point
    if counts.sum() == 0:
        return out
    p = np.repeat(np.arange(P.shape[0]), counts)
    e = np.concatenate([np.asarray(x, dtype=np.int64) for x in lists if x])
    E = X[e, 1:] - X[e, :1]  # (pairs, dim, dim): edge vectors from vertex 0
    D = P[p] - X[e, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        if mesh.dim == 3:
            det = np.einsum("ni,ni->n", E[:, 0], np.cross(E[:, 1], E[:, 2]))
            lam = np.stack([np.einsum("ni,ni->n", D, np.cross(E[:, 1], E[:, 2])),
                            np.einsum("ni,ni->n", E[:, 0], np.cross(D, E[:, 2])),
                            np.einsum("ni,ni->n", E[:, 0], np.cross(E[:, 1], D))], axis=1) / det[:, None]
        else:
            det = _cross2(E[:, 0], E[:, 1])
            lam = np.stack([_cross2(D, E[:, 1]), _cross2(E[:, 0], D)], axis=1) / det[:, None]
        inside = (det != 0) & np.all(lam >= -INSIDE_TOLERANCE, axis=1) & (lam.sum(axis=1) <= 1 + INSIDE_TOLERANCE)
    points_inside, first = np.unique(p[inside], return_index=True)
    out[points_inside] = e[inside][first]
    return out
