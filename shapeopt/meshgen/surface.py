"""The boundary a mesh is fitted to: distance functions and projections onto spheres and
level sets, and the outward orientation of a sphere's triangles.

A generator relaxes points with an ``inside(x)`` function (positive in the domain, zero on
its boundary) and a ``project(x)`` that maps points onto the boundary; boundary vertices of
the final mesh are projected once more, so they lie on the surface to rounding error.
"""

from __future__ import annotations

from typing import Callable

import numpy as np
from numpy.typing import ArrayLike

from .._typing import FloatArray, IntArray
from .checks import positive

__all__ = ["levelset_projector", "onto_sphere", "onto_unit_sphere", "outward", "unit_ball_inside"]

Projection = Callable[[FloatArray], FloatArray]


def unit_ball_inside(x: FloatArray) -> FloatArray:
    """Signed distance to the unit sphere (circle), positive inside."""
    return 1.0 - np.sqrt(np.einsum("ij,ij->i", x, x))


def onto_unit_sphere(x: FloatArray) -> FloatArray:
    """Radial projection onto the unit sphere (circle)."""
    return x / np.linalg.norm(x, axis=1, keepdims=True)


def onto_sphere(radius: float = 1.0, center: ArrayLike | None = None) -> Projection:
    """The projection ``x -> c + R (x - c) / |x - c|`` onto a sphere, for :func:`refine`."""
    radius = positive("radius", radius)

    def project(points):
        c = np.zeros(points.shape[1]) if center is None else np.asarray(center, dtype=float)
        d = points - c
        return c + radius * d / np.linalg.norm(d, axis=1, keepdims=True)

    return project


def levelset_projector(f: Callable[[FloatArray], FloatArray], h: float, iterations: int = 8) -> Projection:
    """Projection onto the zero level set of f by Newton steps with a numerical gradient
    (central differences of step ``1e-7 h``)."""
    eps = 1e-7 * h

    def project(x):
        x = np.array(x, dtype=float)
        if x.shape[0] == 0:
            return x
        dim = x.shape[1]
        for _ in range(iterations):
            d = f(x)
            grad = np.empty_like(x)
            for j in range(dim):
                e = np.zeros(dim)
                e[j] = eps
                grad[:, j] = (f(x + e) - f(x - e)) / (2 * eps)
            g2 = np.einsum("ij,ij->i", grad, grad)
            g2[g2 == 0] = 1.0
            x = x - (d / g2)[:, None] * grad
            if np.max(np.abs(d)) < 1e-14 * max(h, 1.0):
                break
        return x

    return project


def outward(points: FloatArray, tri: IntArray, center: FloatArray) -> IntArray:
    """Triangles of a closed surface around ``center`` reordered so that their normals
    ``cross(b - a, c - a)`` point away from it."""
    X = points[tri]
    normal = np.cross(X[:, 1] - X[:, 0], X[:, 2] - X[:, 0])
    inward = np.einsum("ij,ij->i", normal, X.mean(axis=1) - center) < 0
    tri = tri.copy()
    tri[inward, 1:] = tri[inward, :0:-1]
    return tri
