"""Geometric functionals: lengths, areas, volumes, and enclosed areas and volumes."""

from __future__ import annotations

import numpy as np

from ..mesh import measure as _m
from ..mesh.mesh import kernel_chunk
from .base import Functional

__all__ = ["Measure", "Length", "Area", "Volume", "AreaEnclosed", "VolumeEnclosed"]


class Measure(Functional):
    """The measure (length, area or volume) of the elements of one grade."""

    elementwise = True

    def __init__(self, grade: int | None = None) -> None:
        self.grade = grade

    def element_values(self, el):
        return _m.measure_T(el.scratch_XT())

    def element_gradients(self, el):
        size = kernel_chunk(el.n)
        if size >= el.n:
            value, GT = _m.measure_gradient_T(el.scratch_XT())
            return value, GT.transpose(2, 1, 0)
        # a large batch in chunks whose temporaries stay in the cache (a small one is faster
        # whole: docs/speed-accuracy.md)
        value, GT = np.empty(el.n), np.empty((el.mesh.dim, el.cells.shape[1], el.n))
        for part, chunk in el.chunks(size):
            value[part], GT[:, :, part] = _m.measure_gradient_T(chunk.scratch_XT())
        return value, GT.transpose(2, 1, 0)

    def element_hessians(self, el):
        return _m.measure_hessian(el.X)


class Length(Measure):
    """Total length of the edges (grade 1)."""

    def __init__(self) -> None:
        super().__init__(grade=1)


class Area(Measure):
    """Total area of the triangles (grade 2)."""

    def __init__(self) -> None:
        super().__init__(grade=2)


class Volume(Measure):
    """Total volume of the tetrahedra (grade 3)."""

    def __init__(self) -> None:
        super().__init__(grade=3)


class _Enclosed(Functional):
    """Measure of the cone from the origin over each element, as in Morpho.

    Each edge (triangle) spans a triangle (tetrahedron) with the origin; the integrand is
    that simplex's unsigned measure.  The sum is the enclosed area (volume) for a closed
    curve (surface) that is star-shaped about the origin.
    """

    def _cone(self, X):
        origin = np.zeros((X.shape[0], 1, X.shape[2]))
        return np.concatenate([origin, X], axis=1)

    def element_values(self, el):
        return _m.measure(self._cone(el.X))

    def element_gradients(self, el):
        value, grad = _m.measure_gradient(self._cone(el.X))
        return value, grad[:, 1:]

    def element_hessians(self, el):
        return _m.measure_hessian(self._cone(el.X))[:, 1:, :, 1:, :]


class AreaEnclosed(_Enclosed):
    """Area enclosed by a loop of edges (grade 1), measured from the origin."""

    grade = 1


class VolumeEnclosed(_Enclosed):
    """Volume enclosed by a closed surface of triangles (grade 2), measured from the origin."""

    grade = 2
