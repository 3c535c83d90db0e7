"""Balls: tetrahedral balls, graded or not, triangulated disks and intervals (:func:`ball`),
and nested families of them (:func:`nested_balls`).

A ball is meshed as the unit ball and then scaled: points on the sphere (circle), held on it
while they slide along it, and an interior lattice kept about one layer below it are
relaxed by the DistMesh springs, triangulated and repaired.  In 3D the sphere is resolved
finer than the interior (``surface_h``), the elements growing to ``h`` over a layer below
it; a user's size field refines the mesh further where it asks for less.
"""

from __future__ import annotations

import math
from typing import cast

import numpy as np
from numpy.typing import ArrayLike

from .._typing import FloatArray
from ..errors import ParameterError
from ..mesh.mesh import Mesh
from ..mesh.refine import refine
from .checks import dimension, point, positive
from .points import (BCC_SIDE, MAX_GRADED_POINTS, graded_sphere_points, lattice, sphere_point_count,
                     sphere_points, sphere_surface_points, thinned_lattice)
from .simple import line
from .sizing import LAYER_DEPTH, SizeField, bounded_size, surface_layer
from .spreading import relax
from .surface import onto_sphere, onto_unit_sphere, unit_ball_inside
from .tetrahedralize import finish

__all__ = ["ball", "nested_balls"]

# default surface edge length of 3D balls, relative to the radius: the volume the sphere's
# inscribed polyhedron misses shrinks with the square of its edges, so the surface is
# resolved finer than the interior (docs/meshes.md compares it with a uniform mesh)
_SURFACE_H = 0.18


def ball(radius: float = 1.0, h: float = 0.2, dim: int = 3, center: ArrayLike | None = None, seed: int = 0,
         iterations: int | None = None, surface_h: float | None = None, size: SizeField | None = None) -> Mesh:
    """Mesh of a ball: tetrahedra in 3D, a triangulated disk in 2D, an interval in 1D.

    Parameters
    ----------
    radius : float
    h : float
        Target edge length.
    dim : {3, 2, 1}
    center : array_like of ``dim`` floats, optional
        Default the origin.
    seed : int
        Seed of the random nudges that repair slivers; same arguments, same mesh.
    iterations : int, optional
        Maximum number of relaxation steps (default 40 in 3D, 150 in 2D).
    surface_h : float, optional
        3D only: edge length on the sphere, at most ``h``; the elements grow from it to
        ``h`` over a depth of ``2 h``.  Default ``min(h, 0.18 * radius)``: finer than ``h``
        on the sphere, whose inscribed polyhedron then misses much less of the volume than a
        uniform ball's (``surface_h=h``).
    size : callable, optional
        3D only: a graded mesh.  ``size(x)`` maps points ``x`` of shape ``(n, 3)`` (absolute
        coordinates, inside the ball) to ``n`` target edge lengths; the mesh has edges of
        about ``min(size(x), h, the surface_h layer)`` at ``x``, so it refines where ``size``
        asks for less and is never coarser than without it.  The field should vary slowly
        (a change of at most ~0.3 edge lengths per edge length of distance keeps the
        elements' quality); :func:`point_sizing` builds one that is fine near given points.
        Without ``size`` the mesh is the ungraded one, unchanged.

    Returns
    -------
    Mesh
        Positively oriented elements; boundary vertices lie on the sphere (circle) to
        rounding error, so radii measured from ``center`` are exact there.  Elements are
        repaired until none has a radius ratio below 0.2 (flat boundary elements are
        dropped, interior slivers re-triangulated after nudging their vertices).

    Examples
    --------
    >>> import numpy as np, shapeopt as so
    >>> m = so.meshgen.ball(1.0, h=0.3)
    >>> abs(so.Volume().total(m) / (4 / 3 * np.pi) - 1) < 0.03
    True
    >>> fine_top = so.meshgen.point_sizing([[0, 0, 1]], near=0.08, far=0.4, radius=0.2)
    >>> g = so.meshgen.ball(1.0, h=0.4, size=fine_top)
    >>> so.meshgen.quality(g).min_radius_ratio > 0.1
    True
    """
    radius = positive("radius", radius)
    h = positive("h", h)
    dim = dimension(dim)
    c = point("center", center, dim)
    if size is not None and (dim != 3 or not callable(size)):
        raise ParameterError("size grades 3D balls only and must be a callable h(x) on (n, 3) points, "
                             f"got {size!r} with dim={dim}")
    if dim == 1:
        return line(c - radius, c + radius, h=h)
    if dim == 2:
        return _disk(radius, h, c, seed, 150 if iterations is None else int(iterations))
    surface_h = min(h, _SURFACE_H * radius) if surface_h is None else positive("surface_h", surface_h)
    surface_h = min(surface_h, h)
    iterations = 40 if iterations is None else int(iterations)
    if size is not None:
        return _graded_ball(radius, h, surface_h, c, seed, iterations, size)
    return _ball(radius, h, surface_h, c, seed, iterations)


def _unit_ball_mesh(shell: FloatArray, inner: FloatArray, h: float, iterations: int, seed: int,
                    center: FloatArray, radius: float, relax_size: SizeField | None = None,
                    finish_size: SizeField | None = None, hold_shell: bool = False) -> Mesh:
    """The unit ball's points (``shell`` on the sphere, held there, and ``inner``) relaxed,
    triangulated and repaired, then scaled to ``radius`` about ``center``.  The shell slides
    along the sphere, or stays where it is with ``hold_shell``."""
    points = np.vstack([shell, inner])
    pinned = np.zeros(points.shape[0], dtype=bool)
    pinned[: shell.shape[0]] = True
    geps = 1e-3 * h
    points = relax(points, unit_ball_inside, onto_unit_sphere, pinned, h, iterations, geps, size=relax_size,
                   fixed=pinned if hold_shell else None)
    V, cells = finish(points, unit_ball_inside, onto_unit_sphere, h, geps, seed, size=finish_size)
    return Mesh(center + radius * V, {points.shape[1]: cells})


def _disk(radius: float, h: float, center: FloatArray, seed: int, iterations: int) -> Mesh:
    """The 2D ball: equally spaced rim points, held, around a hexagonal lattice."""
    unit_h = h / radius
    n = max(int(math.ceil(2.0 * math.pi / unit_h)), 3)
    t = 2.0 * math.pi * np.arange(n) / n
    rim = np.column_stack([np.cos(t), np.sin(t)])
    inner = lattice(np.full(2, -1.0), np.full(2, 1.0), unit_h)
    inner = inner[np.linalg.norm(inner, axis=1) < 1.0 - 0.6 * unit_h]
    # the rim stays equally spaced: the disk is then exactly the inscribed regular n-gon
    return _unit_ball_mesh(rim, inner, unit_h, iterations, seed, center, radius, hold_shell=True)


def _ball(radius: float, h: float, surface_h: float, center: FloatArray, seed: int, iterations: int) -> Mesh:
    """The ungraded 3D ball: ``surface_h`` on the sphere, ``h`` from :data:`LAYER_DEPTH` ``* h``
    below it."""
    hi = h / radius
    hs = surface_h / radius
    shell, _ = sphere_surface_points(hs)
    rng = np.random.default_rng(seed)
    width = LAYER_DEPTH * hi
    size = surface_layer(hs, hi)
    # interior lattice kept about one layer below the surface, where the relaxation will
    # settle it; the surface points are pinned to the sphere and slide along it
    core = lattice(np.full(3, -1.0), np.full(3, 1.0), hi)
    r_core = np.linalg.norm(core, axis=1)
    if hs < hi:
        # graded layer: a fine lattice thinned to the local density (DistMesh rejection)
        core = core[r_core < 1.0 - width]
        fine = lattice(np.full(3, -1.0), np.full(3, 1.0), hs)
        r_fine = np.linalg.norm(fine, axis=1)
        fine = fine[(r_fine >= 1.0 - width) & (r_fine < 1.0 - 0.7 * hs)]
        keep = rng.random(fine.shape[0]) < (hs / size(fine)) ** 3
        inner = np.vstack([core, fine[keep]])
    else:
        inner = core[r_core < 1.0 - 0.7 * hi]
    return _unit_ball_mesh(shell, inner, hs, iterations, seed, center, radius, relax_size=size if hs < hi else None)


def _graded_ball(radius: float, h: float, surface_h: float, center: FloatArray, seed: int, iterations: int,
                 user_size: SizeField) -> Mesh:
    """The 3D ball of :func:`ball` with the edge length ``min(user_size(x), the ungraded
    ball's)`` at every point ``x`` (absolute coordinates)."""
    hi = h / radius
    hs = surface_h / radius
    rng = np.random.default_rng(seed)
    size = bounded_size(user_size, center, radius, surface_layer(hs, hi))
    # the finest edge the field asks for, probed on the sphere at the ungraded spacing and
    # then at the finest one found (a finer feature smaller than that spacing is missed)
    h_min = hs
    for _ in range(2):
        surface_size = size(sphere_points(sphere_point_count(h_min)))
        volume_probe = lattice(np.full(3, -1.0), np.full(3, 1.0), max(h_min, 0.5 * hi))
        volume_size = size(volume_probe[np.linalg.norm(volume_probe, axis=1) < 1.0])
        h_min = min(h_min, float(surface_size.min()), float(volume_size.min()))
    # refuse a field that needs too many points before building any: the sphere's area and
    # the ball's volume over each point's share at the local size (triangulated surface:
    # sqrt(3)/2 s^2 per point; body-centred lattice of side 1.08 s: 2 points per cube)
    expected = (4.0 * math.pi * np.mean(2.0 / (math.sqrt(3.0) * surface_size**2))
                + 4.0 / 3.0 * math.pi * np.mean(2.0 / (BCC_SIDE * volume_size) ** 3))
    if expected > MAX_GRADED_POINTS:
        raise ParameterError(
            f"the size field asks for about {expected:,.0f} points, more than {MAX_GRADED_POINTS:,} "
            f"(finest edge {h_min * radius:.3g}); raise its smallest edge length or confine the fine region")
    shell = graded_sphere_points(size, h_min, rng)
    inner = thinned_lattice(size, hi, h_min, rng)
    if shell.shape[0] + inner.shape[0] > MAX_GRADED_POINTS:
        raise ParameterError(
            f"the size field asks for more than {MAX_GRADED_POINTS:,} points (finest edge {h_min * radius:.3g}); "
            "raise its smallest edge length or confine the fine region")
    return _unit_ball_mesh(shell, inner, h_min, iterations, seed, center, radius, relax_size=size, finish_size=size)


def nested_balls(radius: float = 1.0, h: float = 0.4, levels: int = 3, center: ArrayLike | None = None,
                 seed: int = 0, surface_h: float | None = None) -> list[Mesh]:
    """A nested family of ball meshes: ``ball(radius, h, ...)`` and ``levels - 1`` uniform
    refinements of it, the new boundary vertices projected onto the sphere.

    Level ``l`` has edge length about ``h / 2^l`` and ``8^l`` times the base's tetrahedra;
    each level's elements are unions of the next one's, so a quantity computed along the
    family converges along one sequence (see ``shapeopt_hydrogel.study.convergence``).

    Examples
    --------
    >>> import numpy as np, shapeopt as so
    >>> coarse, fine = so.meshgen.nested_balls(1.0, h=0.5, levels=2)
    >>> fine.count(3) == 8 * coarse.count(3)
    True
    >>> err = [abs(so.Volume().total(m) / (4 / 3 * np.pi) - 1) for m in (coarse, fine)]
    >>> err[1] < err[0] / 3
    True
    """
    levels = int(levels)
    if levels < 1:
        raise ParameterError(f"levels must be >= 1, got {levels}")
    meshes = [ball(radius, h=h, center=center, seed=seed, surface_h=surface_h)]
    project = onto_sphere(radius, point("center", center, 3))
    for _ in range(levels - 1):
        meshes.append(cast(Mesh, refine(meshes[-1], project=project)))
    return meshes
