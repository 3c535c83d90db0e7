"""From points to elements: Delaunay triangulation (``scipy.spatial.Delaunay``) restricted
to the domain, cleaning and sliver repair.

The final triangulation of the relaxed points is cleaned: elements outside the domain and
flat boundary elements are removed, interior slivers are broken up by nudging their
vertices and re-triangulating, boundary vertices are projected onto the boundary one last
time, and every element is oriented positively.
"""

from __future__ import annotations

from typing import Callable

import numpy as np
from scipy.spatial import Delaunay

from .._typing import BoolArray, FloatArray, IntArray
from ..mesh.measure import signed_measure
from ..mesh.quality import simplex_radius_ratios
from ..mesh.topology import boundary_faces
from .sizing import SizeField

__all__ = ["compact", "finish", "orient_positive", "triangulate"]

# below this normalized radius ratio an element counts as a sliver to be repaired
_SLIVER_RATIO = 0.2


def orient_positive(points: FloatArray, cells: IntArray) -> IntArray:
    """Swap two vertices of every negatively oriented top-dimensional element."""
    cells = cells.copy()
    negative = signed_measure(points[cells]) < 0
    cells[negative, -2:] = cells[negative, -1:-3:-1]
    return cells


def compact(points: FloatArray, cells: IntArray) -> tuple[FloatArray, IntArray]:
    """Drop vertices no element uses and renumber the elements."""
    used = np.unique(cells)
    new_id = np.full(points.shape[0], -1, dtype=np.int64)
    new_id[used] = np.arange(used.size)
    return points[used], new_id[cells]


def _boundary_vertices(cells: IntArray, nv: int) -> BoolArray:
    """Mask of the vertices on faces that belong to exactly one element."""
    mask = np.zeros(nv, dtype=bool)
    mask[boundary_faces(cells).ravel()] = True
    return mask


def triangulate(points: FloatArray, inside: Callable[[FloatArray], FloatArray], geps: float) -> IntArray:
    """Delaunay simplices whose centroid lies inside the domain (``inside > -geps``)."""
    options = "Qbb Qc Qz Q12" if points.shape[1] > 1 else ""
    cells = Delaunay(points, qhull_options=options).simplices.astype(np.int64)
    centroids = points[cells].mean(axis=1)
    return cells[inside(centroids) > -geps]


def finish(points: FloatArray, inside: Callable[[FloatArray], FloatArray],
           project: Callable[[FloatArray], FloatArray], h: float, geps: float, seed: int,
           max_repairs: int = 12, size: SizeField | None = None) -> tuple[FloatArray, IntArray]:
    """Final triangulation, cleaning and sliver repair; returns (points, cells).

    ``size(x)``, when given, is the relative target edge length: a sliver's vertices are
    nudged by a fraction of the local size instead of ``h`` (a graded mesh's coarse
    elements need larger nudges than its finest).
    """
    rng = np.random.default_rng(seed)
    dim = points.shape[1]
    p = points.copy()
    for attempt in range(max_repairs + 1):
        cells = triangulate(p, inside, geps)
        p_used, cells = compact(p, cells)
        bnd = _boundary_vertices(cells, p_used.shape[0])
        q = p_used.copy()
        q[bnd] = project(q[bnd])
        cells = orient_positive(q, cells)
        bad = simplex_radius_ratios(q[cells]) < _SLIVER_RATIO
        # flat elements with every vertex on the boundary are removed: the surface behind
        # them is still closed (their inner faces take over) and the lost volume is tiny
        all_boundary = bnd[cells].all(axis=1)
        drop = bad & all_boundary
        if drop.any():
            cells = cells[~drop]
            q, cells = compact(q, cells)
            bnd = _boundary_vertices(cells, q.shape[0])
            bad = simplex_radius_ratios(q[cells]) < _SLIVER_RATIO
        if not bad.any() or attempt == max_repairs or dim == 1:
            return q, cells
        # interior slivers: nudge the interior vertices of each bad element by a random
        # step (a fraction of h) and re-triangulate; Delaunay then connects them differently
        victims = np.unique(cells[bad].ravel())
        victims = victims[~bnd[victims]]
        if victims.size == 0:
            return q, cells
        p = q.copy()
        step = rng.normal(size=(victims.size, dim))
        local_h = h if size is None else size(p[victims])[:, None]
        step *= (0.15 * local_h) / np.linalg.norm(step, axis=1, keepdims=True)
        p[victims] += step
        out = inside(p) < 0
        p[out] = project(p[out])
    return q, cells
