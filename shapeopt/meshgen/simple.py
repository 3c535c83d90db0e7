"""Meshes with a fixed structure: boxes (:func:`box`), straight lines (:func:`line`), circles
(:func:`circle`) and triangulated spheres (:func:`sphere`)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .._typing import IntArray
from ..errors import ParameterError
from ..mesh.mesh import Mesh
from .checks import point, positive
from .points import sphere_surface_points
from .surface import outward
from .tetrahedralize import orient_positive

__all__ = ["box", "circle", "line", "sphere"]


def _intervals(length: float, h: float) -> int:
    """Equal intervals of length at most ``h`` (to rounding) that make up ``length``."""
    return max(int(math.ceil(length / h - 1e-9)), 1)


def box(lower: ArrayLike, upper: ArrayLike, h: float) -> Mesh:
    """Structured mesh of the box ``[lower, upper]``: edges, triangles or tetrahedra.

    The dimension is ``len(lower)``.  Each axis is split into ``ceil(length / h)`` equal
    intervals; squares are cut into 2 triangles (alternating diagonals), cubes into 6
    tetrahedra around their main diagonal (Kuhn), so the volume is exact.

    Parameters
    ----------
    lower, upper : array_like of 1 to 3 floats
    h : float
        Maximum grid spacing along each axis.

    Returns
    -------
    Mesh

    Examples
    --------
    >>> import shapeopt as so
    >>> m = so.meshgen.box([0, 0, 0], [2, 1, 1], h=0.5)
    >>> m.count(3), so.Volume().total(m)
    (96, 2.0)
    """
    lo = np.asarray(lower, dtype=float).ravel()
    hi = np.asarray(upper, dtype=float).ravel()
    if lo.size not in (1, 2, 3) or hi.shape != lo.shape:
        raise ParameterError(f"lower and upper must both have 1 to 3 coordinates, got {lower!r}, {upper!r}")
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)) and np.all(hi > lo)):
        raise ParameterError(f"upper {hi.tolist()} must exceed lower {lo.tolist()} in every coordinate")
    h = positive("h", h)
    dim = lo.size
    n = [_intervals(high - low, h) for low, high in zip(lo, hi)]
    axes = [np.linspace(lo[i], hi[i], n[i] + 1) for i in range(dim)]
    V = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, dim)
    shape = [k + 1 for k in n]
    idx = np.arange(V.shape[0]).reshape(shape)
    if dim == 1:
        cells = np.column_stack([idx[:-1], idx[1:]])
    elif dim == 2:
        a, b = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel()
        c, d = idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
        i, j = np.meshgrid(np.arange(n[0]), np.arange(n[1]), indexing="ij")
        flip = ((i + j) % 2 == 1).ravel()
        t1 = np.where(flip[:, None], np.column_stack([a, b, d]), np.column_stack([a, b, c]))
        t2 = np.where(flip[:, None], np.column_stack([b, c, d]), np.column_stack([a, c, d]))
        cells = np.vstack([t1, t2])
    else:
        corner: dict[tuple[int, ...], IntArray] = {}
        for dx in (0, 1):
            for dy in (0, 1):
                for dz in (0, 1):
                    corner[(dx, dy, dz)] = idx[dx:n[0] + dx, dy:n[1] + dy, dz:n[2] + dz].ravel()
        tets = []
        # Kuhn: one tetrahedron per ordering of the axes, walking from (0,0,0) to (1,1,1)
        for order in ((0, 1, 2), (0, 2, 1), (1, 0, 2), (1, 2, 0), (2, 0, 1), (2, 1, 0)):
            step = [0, 0, 0]
            path = [corner[tuple(step)]]
            for axis in order:
                step[axis] = 1
                path.append(corner[tuple(step)])
            tets.append(np.column_stack(path))
        cells = np.vstack(tets)
    return Mesh(V, {dim: orient_positive(V, cells)})


def line(start: ArrayLike, end: ArrayLike, n: int | None = None, h: float | None = None) -> Mesh:
    """A straight polyline from ``start`` to ``end`` made of equal edges.

    Parameters
    ----------
    start, end : float or array_like of 1 to 3 floats
    n : int, optional
        Number of edges.
    h : float, optional
        Maximum edge length (``n = ceil(length / h)``); give ``n`` or ``h``.

    Returns
    -------
    Mesh
        Grade-1 mesh with vertices ordered from start to end and edges ``[i, i+1]``.

    Examples
    --------
    >>> import shapeopt as so
    >>> m = so.meshgen.line([0, 0], [3, 4], n=5)
    >>> m.count(1), so.Length().total(m)
    (5, 5.0)
    """
    a = np.atleast_1d(np.asarray(start, dtype=float)).ravel()
    b = np.atleast_1d(np.asarray(end, dtype=float)).ravel()
    if a.size not in (1, 2, 3) or b.shape != a.shape:
        raise ParameterError(f"start and end must both have 1 to 3 coordinates, got {start!r}, {end!r}")
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
        raise ParameterError("start and end must be finite")
    length = float(np.linalg.norm(b - a))
    if length == 0:
        raise ParameterError("start and end coincide: a line needs two distinct points")
    n = _count(n, h, length)
    t = np.linspace(0.0, 1.0, n + 1)[:, None]
    V = a + t * (b - a)
    V[-1] = b
    cells = np.column_stack([np.arange(n), np.arange(1, n + 1)])
    return Mesh(V, {1: cells})


def _count(n: Any, h: Any, length: float) -> int:
    """The number of edges of a curve of ``length`` given as ``n`` or by the edge length ``h``."""
    if (n is None) == (h is None):
        raise ParameterError("give exactly one of n (number of edges) or h (edge length)")
    if n is not None:
        if int(n) != n or n < 1:
            raise ParameterError(f"n must be a positive integer, got {n!r}")
        return int(n)
    return _intervals(length, positive("h", h))


def circle(radius: float = 1.0, n: int | None = None, h: float | None = None,
           center: ArrayLike | None = None) -> Mesh:
    """A closed polygon of ``n`` equal edges inscribed in a circle (2D, counter-clockwise).

    Parameters
    ----------
    radius : float
    n : int, optional
        Number of edges (at least 3).
    h : float, optional
        Maximum edge length instead of ``n``.
    center : array_like of 2 floats, optional

    Returns
    -------
    Mesh
        Grade-1 closed loop; vertices exactly on the circle.

    Examples
    --------
    >>> import shapeopt as so
    >>> m = so.meshgen.circle(1.0, n=6)
    >>> m.count(1), round(so.Length().total(m), 12)
    (6, 6.0)
    """
    radius = positive("radius", radius)
    c = point("center", center, 2)
    if n is None and h is not None:
        h = positive("h", h)
        n = max(int(math.ceil(math.pi / math.asin(min(h / (2 * radius), 1.0)) - 1e-9)), 3)
    n = _count(n, None, 2 * math.pi * radius)
    if n < 3:
        raise ParameterError(f"a closed loop needs at least 3 edges, got n={n}")
    t = 2.0 * math.pi * np.arange(n) / n
    V = c + radius * np.column_stack([np.cos(t), np.sin(t)])
    cells = np.column_stack([np.arange(n), (np.arange(n) + 1) % n])
    return Mesh(V, {1: cells})


def sphere(radius: float = 1.0, h: float = 0.2, center: ArrayLike | None = None) -> Mesh:
    """Triangulated sphere (a closed surface: grade 2 in 3D) with outward normals.

    Parameters
    ----------
    radius : float
    h : float
        Target edge length.
    center : array_like of 3 floats, optional
        Default the origin.

    Returns
    -------
    Mesh
        Vertices exactly on the sphere, triangles of near-uniform size.

    Examples
    --------
    >>> import shapeopt as so
    >>> m = so.meshgen.sphere(1.0, h=0.3)
    >>> round(so.Area().total(m), 1)
    12.3
    """
    radius = positive("radius", radius)
    h = positive("h", h)
    c = point("center", center, 3)
    p, tri = sphere_surface_points(h / radius)
    V = c + radius * p
    return Mesh(V, {2: outward(V, tri.astype(np.int64), c)})
