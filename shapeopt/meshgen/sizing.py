"""Size fields: the target edge length as a function of position, ``size(x)`` on ``(n, dim)``
points giving ``n`` lengths.

:func:`point_sizing` is the public one (fine near given points, for ``ball(size=...)``);
:func:`surface_layer` is the field of an ungraded ball, fine on its sphere and coarse inside;
:func:`bounded_size` checks a user's field and never lets it coarsen that layer.  The ball
generators work on the unit ball, so the fields they relax with are in lengths relative to
the radius.
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np
from numpy.typing import ArrayLike
from scipy.spatial import cKDTree

from .._typing import FloatArray
from ..errors import ParameterError
from .checks import positive

__all__ = ["LAYER_DEPTH", "SizeField", "bounded_size", "point_sizing", "surface_layer"]

SizeField = Callable[[FloatArray], FloatArray]
"""``size(x)``: ``(n, dim)`` points -> ``n`` target edge lengths."""

# depth, in interior edge lengths, over which a ball's elements grow from the surface edge
# length to the interior one: deep enough for the grading to keep the elements well shaped
LAYER_DEPTH = 2.0


def point_sizing(points: ArrayLike, near: float, far: float, radius: float = 0.0,
                 grading: float = 0.3) -> SizeField:
    """A size field for :func:`ball`'s ``size``: edge length ``near`` within ``radius`` of
    any of ``points``, growing by ``grading`` per unit of distance beyond, ``far`` at most.

    The field is Lipschitz with constant ``grading``: neighbouring elements differ in size by
    about that fraction of their own, which keeps the graded mesh's elements well shaped
    (0.3, the default, changes the edge length by 30 % per edge length of distance).

    Parameters
    ----------
    points : array_like (m, dim)
        Where the mesh must be fine (for a ball meshed around the contacts of an obstacle:
        the surface points facing the obstacle).
    near, far : float
        Edge lengths at the points and far from them (``near <= far``).
    radius : float
        Distance from the points within which the edge length stays ``near``.
    grading : float
        Growth of the edge length per unit distance, in (0, 1].

    Returns
    -------
    callable
        ``size(x)``: ``(n, dim)`` points -> ``n`` edge lengths.

    Examples
    --------
    >>> import numpy as np, shapeopt as so
    >>> size = so.meshgen.point_sizing([[0, 0, 1]], near=0.05, far=0.3, radius=0.2)
    >>> size(np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 0.5], [0.0, 0.0, -1.0]])).round(3).tolist()
    [0.05, 0.14, 0.3]
    """
    P = np.asarray(points, dtype=float)
    if P.ndim != 2 or P.shape[0] == 0 or not np.all(np.isfinite(P)):
        raise ParameterError(f"points must be a non-empty (m, dim) array of finite coordinates, got shape {P.shape}")
    near = positive("near", near)
    far = positive("far", far)
    if near > far:
        raise ParameterError(f"near ({near:g}) must not exceed far ({far:g}): near is the finer edge length")
    radius = float(radius)
    if not math.isfinite(radius) or radius < 0:
        raise ParameterError(f"radius must be a finite number >= 0, got {radius!r}")
    grading = positive("grading", grading)
    if grading > 1.0:
        raise ParameterError(f"grading must be in (0, 1] (edge length growth per unit distance), got {grading:g}")
    tree = cKDTree(P)

    def size(x):
        distance, _ = tree.query(np.asarray(x, dtype=float), k=1)
        return np.minimum(far, near + grading * np.maximum(distance - radius, 0.0))

    return size


def surface_layer(surface_h: float, h: float) -> SizeField:
    """The field of an ungraded unit ball: ``surface_h`` on the sphere, growing linearly with
    the depth to ``h`` at :data:`LAYER_DEPTH` ``* h`` below it, ``h`` deeper in."""
    width = LAYER_DEPTH * h

    def size(x):
        depth = 1.0 - np.sqrt(np.einsum("ij,ij->i", x, x))
        return surface_h + (h - surface_h) * np.clip(depth / width, 0.0, 1.0)

    return size


def bounded_size(user_size: SizeField, center: FloatArray, radius: float, layer: SizeField) -> SizeField:
    """The unit ball's field for a ball of ``radius`` about ``center`` graded by
    ``user_size`` (absolute coordinates and lengths): ``min(user_size, layer)``, in lengths
    relative to the radius.  A field that gives anything but ``n`` positive finite lengths
    raises a ParameterError naming the first point where it does."""

    def size(x):
        values = np.asarray(user_size(center + radius * x), dtype=float)
        if values.shape != (x.shape[0],):
            raise ParameterError(f"size must map (n, 3) points to n edge lengths, got shape {values.shape}")
        bad = ~(np.isfinite(values) & (values > 0))
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise ParameterError(f"size must give positive finite edge lengths; it gives {values[i]!r} at "
                                 f"{(center + radius * x[i]).round(6).tolist()}")
        return np.minimum(values / radius, layer(x))

    return size
