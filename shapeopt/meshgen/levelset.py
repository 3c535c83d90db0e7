"""Meshes of any domain ``f(x) > 0`` given by a level-set function (:func:`from_levelset`).

In 2D and 3D the domain's points start on a lattice in its bounding box, are relaxed by the
DistMesh springs and projected back onto the zero level set by Newton steps with a
numerical gradient; in 1D every interval where ``f > 0`` is split into equal edges, its ends
found by bisection.
"""

from __future__ import annotations

import math
from typing import Any, Callable

import numpy as np
from numpy.typing import ArrayLike

from .._typing import FloatArray
from ..errors import MeshError, ParameterError
from ..mesh.mesh import Mesh
from .checks import positive
from .points import lattice
from .spreading import relax
from .surface import levelset_projector
from .tetrahedralize import finish

__all__ = ["from_levelset"]

LevelSet = Callable[[FloatArray], FloatArray]


def _checked(f: Callable[[FloatArray], Any], dim: int) -> LevelSet:
    """``f`` as a level set whose values are checked to be one per point."""
    def inside(x):
        values = np.asarray(f(x), dtype=float)
        if values.shape != (x.shape[0],):
            raise ParameterError(
                f"the level-set function must map (n, {dim}) points to n values, "
                f"got shape {values.shape}"
            )
        return values

    return inside


def _mesh_interval_pieces(inside: LevelSet, lower: float, upper: float, h: float) -> Mesh:
    """1D level set: mesh every interval where f > 0 with edges of length <= h."""
    n_probe = max(int(math.ceil((upper - lower) / h)) * 8, 16)
    xs = np.linspace(lower, upper, n_probe + 1)
    vals = inside(xs[:, None])
    is_inside = vals > 0
    pieces = []

    def root(a, b):
        fa = inside(np.array([[a]]))[0]
        for _ in range(80):
            m = 0.5 * (a + b)
            fm = inside(np.array([[m]]))[0]
            if (fm > 0) == (fa > 0):
                a, fa = m, fm
            else:
                b = m
        return 0.5 * (a + b)

    i = 0
    while i <= n_probe:
        if not is_inside[i]:
            i += 1
            continue
        j = i
        while j + 1 <= n_probe and is_inside[j + 1]:
            j += 1
        a = xs[i] if i == 0 else root(xs[i], xs[i - 1])
        b = xs[j] if j == n_probe else root(xs[j], xs[j + 1])
        pieces.append((a, b))
        i = j + 1
    if not pieces:
        raise MeshError("the level-set function is nowhere positive inside the bounding box")
    vertices, cells, offset = [], [], 0
    for a, b in pieces:
        n = max(int(math.ceil((b - a) / h)), 1)
        vertices.append(np.linspace(a, b, n + 1))
        cells.append(offset + np.column_stack([np.arange(n), np.arange(1, n + 1)]))
        offset += n + 1
    return Mesh(np.concatenate(vertices)[:, None], {1: np.vstack(cells)})


def from_levelset(f: Callable[[FloatArray], Any], bbox: ArrayLike, h: float, iterations: int | None = None,
                  seed: int = 0) -> Mesh:
    """Mesh the domain ``f(x) > 0`` inside a bounding box.

    Parameters
    ----------
    f : callable
        Vectorized level-set function: ``f(x)`` with ``x`` of shape ``(n, dim)`` returns
        ``n`` values, positive inside the domain, zero on its boundary.  A signed distance
        (positive inside) gives the best boundary; any smooth function works.
    bbox : array_like, shape (2, dim)
        ``(lower, upper)`` corners of a box containing the domain; ``dim`` = 1, 2 or 3.
    h : float
        Target edge length.
    iterations : int, optional
        Maximum number of relaxation steps (default 200 in 2D, 80 in 3D); the loop stops
        earlier once points stop moving.
    seed : int
        Seed of the random nudges that break up slivers; same seed, same mesh.

    Returns
    -------
    Mesh
        Edges (1D), triangles (2D) or tetrahedra (3D), positively oriented, with boundary
        vertices projected onto the zero level set.

    Examples
    --------
    >>> import numpy as np, shapeopt as so
    >>> ring = lambda x: np.minimum(1 - np.hypot(x[:, 0], x[:, 1]), np.hypot(x[:, 0], x[:, 1]) - 0.5)
    >>> m = so.meshgen.from_levelset(ring, [[-1, -1], [1, 1]], h=0.2)
    >>> abs(so.Area().total(m) - np.pi * 0.75) < 0.05
    True
    """
    box_ = np.asarray(bbox, dtype=float)
    if box_.ndim != 2 or box_.shape[0] != 2 or box_.shape[1] not in (1, 2, 3):
        raise ParameterError(f"bbox must be [lower, upper] with 1 to 3 coordinates each, got {bbox!r}")
    lower, upper = box_
    if not np.all(upper > lower):
        raise ParameterError(f"bbox upper corner {upper.tolist()} must exceed lower corner {lower.tolist()}")
    h = positive("h", h)
    dim = lower.size
    inside = _checked(f, dim)
    if dim == 1:
        return _mesh_interval_pieces(inside, lower[0], upper[0], h)
    project = levelset_projector(inside, h)
    points = lattice(lower, upper, h)
    points = points[np.all((points >= lower) & (points <= upper), axis=1)]
    geps = 1e-3 * h
    points = points[inside(points) > geps]
    if points.shape[0] < dim + 1:
        raise MeshError(
            f"the level-set domain holds fewer than {dim + 1} lattice points at h={h}; "
            "decrease h or check the sign of f (positive inside)"
        )
    iterations = (200 if dim == 2 else 80) if iterations is None else int(iterations)
    pinned = np.zeros(points.shape[0], dtype=bool)
    points = relax(points, inside, project, pinned, h, iterations, geps)
    V, cells = finish(points, inside, project, h, geps, seed)
    return Mesh(V, {dim: cells})
