"""Point placement: the starting points the relaxation spreads.

Interior points come from well-shaped lattices (hexagonal in 2D, body-centred cubic in 3D),
thinned to a size field where the mesh is graded (DistMesh rejection: a point of a fine
lattice survives with the probability that gives the local density).  Points on the unit
sphere come from a Fibonacci spiral, pushed apart along the sphere until their spacing
evens out.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial import ConvexHull

from .._typing import FloatArray, IntArray
from .sizing import SizeField
from .spreading import spread_on_sphere

__all__ = ["BCC_SIDE", "MAX_GRADED_POINTS", "graded_sphere_points", "lattice", "sphere_point_count",
           "sphere_points", "sphere_surface_points", "thinned_lattice"]

_GOLDEN_ANGLE = math.pi * (3.0 - math.sqrt(5.0))
# cube side of the body-centred cubic lattice per target edge length: the side a gives edges
# a and a*sqrt(3)/2, mean ~ h for a = 1.08 h
BCC_SIDE = 1.08
# a graded ball refuses a size field that would need more points than this (the Delaunay
# triangulations of the relaxation grow with it)
MAX_GRADED_POINTS = 400_000
# lattice points generated at once while a graded ball thins its fine lattice (memory bound)
_LATTICE_CHUNK = 500_000


def lattice(lower: FloatArray, upper: FloatArray, h: float) -> FloatArray:
    """Well-shaped point lattice filling the box [lower, upper] with spacing ~h."""
    dim = lower.size
    if dim == 1:
        n = max(int(math.ceil((upper[0] - lower[0]) / h)), 1)
        return np.linspace(lower[0], upper[0], n + 1)[:, None]
    if dim == 2:
        # hexagonal lattice: equilateral triangles of side h
        dy = h * math.sqrt(3.0) / 2.0
        ys = np.arange(lower[1], upper[1] + 0.5 * dy, dy)
        xs = np.arange(lower[0], upper[0] + h, h)
        X, Y = np.meshgrid(xs, ys)
        X = X + 0.5 * h * (np.arange(ys.size) % 2)[:, None]
        return np.column_stack([X.ravel(), Y.ravel()])
    # body-centred cubic: its Delaunay tetrahedra are all congruent and well shaped
    a = BCC_SIDE * h
    axes = [np.arange(lower[i] - a, upper[i] + a, a) for i in range(3)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    return np.vstack([grid, grid + 0.5 * a])


def sphere_points(n: int) -> FloatArray:
    """n nearly uniform points on the unit sphere (Fibonacci spiral)."""
    i = np.arange(n) + 0.5
    z = 1.0 - 2.0 * i / n
    r = np.sqrt(np.clip(1.0 - z * z, 0.0, None))
    phi = _GOLDEN_ANGLE * i
    return np.column_stack([r * np.cos(phi), r * np.sin(phi), z])


def sphere_point_count(h: float) -> int:
    """Points that cover the unit sphere with spacing ~h (at least 12)."""
    # a closed triangulated surface with N vertices has 2N - 4 triangles of area ~ sqrt(3)/4 h^2
    return max(int(round(8.0 * math.pi / (math.sqrt(3.0) * h * h))) + 2, 12)


def sphere_surface_points(h: float, iterations: int = 30) -> tuple[FloatArray, IntArray]:
    """Unit-sphere points with spacing ~h, relaxed along the sphere; (points, triangles)."""
    p = sphere_points(sphere_point_count(h))
    p = spread_on_sphere(p, iterations, lambda p, bars, L: 1.2 * np.sqrt(np.mean(L**2)))
    return p, ConvexHull(p).simplices


def graded_sphere_points(size: SizeField, h_min: float, rng: np.random.Generator,
                         iterations: int = 30) -> FloatArray:
    """Unit-sphere points spaced by ``size(x)`` (relative lengths, smallest about ``h_min``),
    relaxed along the sphere; returns the points.

    A Fibonacci spiral at the finest spacing is thinned to the local density (a point
    survives with probability ``(h_min / size)^2``), then the points repel each other along
    the edges of their convex hull towards edge lengths proportional to ``size`` at the
    edges' midpoints.
    """
    n = sphere_point_count(h_min)
    p = sphere_points(n)
    p = p[rng.random(n) < (h_min / size(p)) ** 2]

    def rest_lengths(p, bars, L):
        target = size(0.5 * (p[bars[:, 0]] + p[bars[:, 1]]))
        return 1.2 * target * np.sqrt(np.sum(L**2) / np.sum(target**2))

    return spread_on_sphere(p, iterations, rest_lengths)


def thinned_lattice(size: SizeField, h_coarse: float, h_min: float, rng: np.random.Generator) -> FloatArray:
    """Interior points of the unit ball for the size field ``size`` (relative lengths):
    the body-centred lattice of spacing ``h_coarse`` where the field asks for no less, and
    a lattice of spacing ``h_min`` thinned to the local density (a point survives with
    probability ``(h_min / size)^3``) where it asks for finer elements.  Points closer to
    the sphere than 0.7 of their size are left out: the pinned surface points are there.

    The fine lattice is generated slab by slab (at most ``_LATTICE_CHUNK`` points at once),
    so a fine field near a few points does not hold the whole fine lattice in memory; it
    stops once more than :data:`MAX_GRADED_POINTS` points are kept.
    """
    coarse_enough = h_coarse * (1.0 - 1e-9)
    core = lattice(np.full(3, -1.0), np.full(3, 1.0), h_coarse)
    s = size(core)
    core = core[(s >= coarse_enough) & (np.linalg.norm(core, axis=1) < 1.0 - 0.7 * s)]
    a = BCC_SIDE * h_min  # the spacing lattice() uses for h_min
    axes = [np.arange(-1.0 - a, 1.0 + a, a) for _ in range(3)]
    yz = np.stack(np.meshgrid(axes[1], axes[2], indexing="ij"), axis=-1).reshape(-1, 2)
    per_slab = max(_LATTICE_CHUNK // (2 * yz.shape[0]), 1)
    kept = [core]
    for start in range(0, axes[0].size, per_slab):
        xs = axes[0][start:start + per_slab]
        grid = np.column_stack([np.repeat(xs, yz.shape[0]), np.tile(yz, (xs.size, 1))])
        for sub in (grid, grid + 0.5 * a):
            r = np.linalg.norm(sub, axis=1)
            sub, r = sub[r < 1.0], r[r < 1.0]
            if not sub.size:
                continue
            s = size(sub)
            wanted = (s < coarse_enough) & (r < 1.0 - 0.7 * s)
            sub, s = sub[wanted], s[wanted]
            kept.append(sub[rng.random(sub.shape[0]) < (h_min / s) ** 3])
        if sum(k.shape[0] for k in kept) > MAX_GRADED_POINTS:
            break
    return np.vstack(kept)
