"""Points pushed apart by springs that only repel, along the edges ("bars") of their
triangulation, until the edge lengths even out (Persson & Strang's DistMesh).

:func:`relax` spreads points in a domain, the triangulation being Delaunay's and points that
leave the domain projected back onto its boundary; :func:`spread_on_sphere` spreads points
on the unit sphere along the edges of their convex hull.
"""

from __future__ import annotations

from typing import Callable

import numpy as np
from scipy.spatial import ConvexHull

from .._typing import BoolArray, FloatArray, IntArray
from ..mesh.topology import faces_of
from .sizing import SizeField
from .tetrahedralize import triangulate

__all__ = ["relax", "spread_on_sphere"]

# points moving farther than this (times h) since the last triangulation trigger a new one
_RETRIANGULATE = 0.2


def _bars(p: FloatArray, bars: IntArray) -> tuple[FloatArray, FloatArray]:
    """Vectors from the second to the first end of every bar, and their lengths."""
    vec = p[bars[:, 0]] - p[bars[:, 1]]
    return vec, np.sqrt(np.einsum("ij,ij->i", vec, vec))


def _repulsion(vec: FloatArray, L: FloatArray, L0: FloatArray | float, bars: IntArray, n: int) -> FloatArray:
    """Force on each of the ``n`` points from the bars shorter than their rest length ``L0``
    (a bar pushes its ends apart in proportion to its compression, and never pulls)."""
    F = (np.maximum(L0 - L, 0.0) / L)[:, None] * vec
    force = np.zeros((n, vec.shape[1]))
    for j in range(vec.shape[1]):
        force[:, j] = np.bincount(bars[:, 0], F[:, j], n) - np.bincount(bars[:, 1], F[:, j], n)
    return force


def relax(points: FloatArray, inside: Callable[[FloatArray], FloatArray],
          project: Callable[[FloatArray], FloatArray], pinned: BoolArray, h: float, iterations: int,
          geps: float, size: SizeField | None = None, fixed: BoolArray | None = None) -> FloatArray:
    """Spring relaxation of ``points`` (DistMesh): repulsive bars, boundary projection.

    ``inside(x)`` is positive in the domain and ``project(x)`` maps points onto its
    boundary; ``pinned`` marks points that always lie on the boundary (they slide along
    it); other points are projected onto it only when they leave the domain.  ``size(x)``
    is the relative target edge length at points x (uniform when None); ``fixed`` marks
    points that do not move at all.  Stops after ``iterations`` steps, or earlier once no
    point that stayed inside the domain moves more than ``1e-3 h`` in a step.
    """
    dim = points.shape[1]
    fscale = 1.0 + 0.4 / 2 ** (dim - 1)
    deltat = 0.2
    p = points.copy()
    last = np.full_like(p, np.inf)
    bars = None
    nv = p.shape[0]
    for _ in range(iterations):
        if bars is None or np.max(np.sum((p - last) ** 2, axis=1)) > (_RETRIANGULATE * h) ** 2:
            last = p.copy()
            bars = faces_of(triangulate(p, inside, geps), 1)[0]
        vec, L = _bars(p, bars)
        if size is None:
            L0 = fscale * (np.mean(L**dim)) ** (1.0 / dim)
        else:
            target = size(0.5 * (p[bars[:, 0]] + p[bars[:, 1]]))
            L0 = target * fscale * (np.sum(L**dim) / np.sum(target**dim)) ** (1.0 / dim)
        force = _repulsion(vec, L, L0, bars, nv)
        if fixed is not None:
            force[fixed] = 0.0
        old = p
        p = p + deltat * force
        outside = (inside(p) < 0) | pinned
        if outside.any():
            p[outside] = project(p[outside])
        move = np.sqrt(np.sum((p - old) ** 2, axis=1))[~outside]
        if move.size and move.max() < 1e-3 * h:
            break
    return p


def spread_on_sphere(p: FloatArray, iterations: int,
                     rest_lengths: Callable[[FloatArray, IntArray, FloatArray], FloatArray | float]) -> FloatArray:
    """Unit-sphere points ``p`` pushed apart along the edges of their convex hull: springs
    that only repel, towards ``rest_lengths(p, bars, L)`` (one number or one per edge),
    moving along the sphere; the hull is recomputed every 5 steps.  Returns the points."""
    n = p.shape[0]
    tri = ConvexHull(p).simplices
    for it in range(iterations):
        bars = faces_of(tri, 1)[0]
        vec, L = _bars(p, bars)
        force = _repulsion(vec, L, rest_lengths(p, bars, L), bars, n)
        # only the tangential part moves points along the sphere
        force -= np.einsum("ij,ij->i", force, p)[:, None] * p
        p = p + 0.2 * force
        p /= np.linalg.norm(p, axis=1, keepdims=True)
        if it % 5 == 4:
            tri = ConvexHull(p).simplices
    return p
