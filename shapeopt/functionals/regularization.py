"""Mesh regularization: Morpho's EquiElement, which evens out the sizes of elements.

EquiElement is a sum over vertices, not over elements, so it overrides the public methods of
:class:`~shapeopt.Functional` (same signatures; ``integrand`` returns one value per vertex).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from .._typing import FloatArray

from ..errors import FieldError, FunctionalError, ParameterError
from ..mesh import measure as _m
from . import assemble
from .base import Functional

if TYPE_CHECKING:
    from ..field import Field
    from ..mesh.mesh import Mesh
    from ..selection import Selection

__all__ = ["EquiElement"]

# Morpho treats a mean size or mean weight below this as zero (MORPHO_EPS).
_EPS = np.finfo(float).eps


class EquiElement(Functional):
    """Variance of the sizes of the elements around each vertex (Morpho's ``EquiElement``).

    For a vertex with incident grade-k elements of sizes ``s_1..s_n`` (lengths, areas or
    volumes) and mean size ``m``, the integrand is

        sum_i (1 - s_i / m)^2

    (zero when the vertex touches a single element or the mean size vanishes).  With a weight
    ``w`` per element it is ``sum_i (1 - w_i s_i / (m wbar))^2`` with ``wbar`` the mean weight of
    the vertex's elements, exactly as Morpho's ``equielement_integrand``.

    Parameters
    ----------
    grade : int, optional
        Grade of the elements whose sizes are equalized; default the mesh's top grade.
    weight : Field or array_like, optional
        One scalar per grade-k element: the target size is proportional to ``1/weight``.
        Ignored (as in Morpho) when the mean weight over all elements is zero.

    Notes
    -----
    ``integrand(mesh)`` returns one value per vertex (grade 0); selections select vertices.
    The gradient is exact: with ``t_i = 1 - a_i s_i/m`` and ``a_i = w_i/wbar``,
    ``d/ds_j = -2 t_j a_j/m + 2 (sum_i t_i a_i s_i)/(m^2 n)``, chained through the element
    measure gradients.
    """

    grade = 0  # the integrand lives on vertices

    def __init__(self, grade: int | None = None, weight: Field | ArrayLike | None = None) -> None:
        integer = isinstance(grade, (int, np.integer)) and not isinstance(grade, bool)
        if grade is not None and (not integer or not 1 <= int(grade) <= 3):
            raise ParameterError(f"EquiElement grade must be 1, 2 or 3 (or None for the top grade), got {grade!r}")
        self.size_grade = None if grade is None else int(grade)
        self.weight = weight

    def element_grade(self, mesh: Mesh) -> int:
        return 0

    def prepare(self, mesh, grade):
        """``(vertex, element)`` for every vertex of every element whose size is equalized:
        the per-vertex sums run over these pairs."""
        k = self._size_grade(mesh)
        cells = mesh.cells(k)
        return {"vertex": cells.ravel(), "element": np.repeat(np.arange(cells.shape[0]), k + 1)}

    def _size_grade(self, mesh):
        k = mesh.max_grade if self.size_grade is None else self.size_grade
        if k < 1 or k > mesh.max_grade:
            raise FunctionalError(
                f"EquiElement equalizes grade-{k} elements, but this mesh's highest grade is "
                f"{mesh.max_grade} ({mesh!r})"
            )
        return k

    def _weights(self, mesh, k):
        if self.weight is None:
            return None
        values = self.weight.values if hasattr(self.weight, "values") else self.weight
        w = np.asarray(values, dtype=float).reshape(-1)
        n = mesh.count(k)
        if w.shape[0] != n:
            raise FieldError(f"EquiElement weight has {w.shape[0]} values, the mesh has {n} grade-{k} elements")
        if not np.all(np.isfinite(w)):
            raise FieldError("EquiElement weight has non-finite values")
        if abs(np.mean(w)) < _EPS:
            return None  # Morpho ignores a weight whose mean vanishes
        return w

    def _vertex_mask(self, mesh, selection):
        ids = self._selected_ids(mesh, 0, selection)
        if ids is None:
            return None
        mask = np.zeros(mesh.nv)
        mask[ids] = 1.0
        return mask

    def _evaluate(self, mesh, selection, want_gradient):
        """Per-vertex values ``(nv,)`` (zero outside the selection) and the gradient."""
        k = self._size_grade(mesh)
        nv = mesh.nv
        cells = mesh.cells(k)
        X = mesh.vertices[cells]
        if want_gradient:
            sizes, dsizes = _m.measure_gradient(X)
        else:
            sizes = _m.measure(X)
        pairs = self.prepared(mesh)
        v, e = pairs["vertex"], pairs["element"]
        count = np.bincount(v, minlength=nv).astype(float)
        with np.errstate(invalid="ignore", divide="ignore"):
            mean = np.bincount(v, weights=sizes[e], minlength=nv) / count
        active = (count >= 2) & (np.abs(mean) >= _EPS)
        mask = self._vertex_mask(mesh, selection)
        if mask is not None:
            active &= mask > 0
        safe_mean = np.where(active, mean, 1.0)

        w = self._weights(mesh, k)
        if w is None:
            a = np.ones(v.shape[0])
        else:
            with np.errstate(invalid="ignore", divide="ignore"):
                wbar = np.bincount(v, weights=w[e], minlength=nv) / count
            wbar = np.where(np.abs(wbar) < _EPS, 1.0, wbar)  # Morpho's fallback
            a = w[e] / wbar[v]
        t = 1.0 - a * sizes[e] / safe_mean[v]
        values = np.bincount(v, weights=t * t, minlength=nv) * active
        if not want_gradient:
            return values, None
        B = np.bincount(v, weights=t * a * sizes[e], minlength=nv)
        n_safe = np.where(active, count, 1.0)
        d_pair = (-2.0 * t * a / safe_mean[v] + 2.0 * (B / (safe_mean**2 * n_safe))[v]) * active[v]
        d_sizes = np.bincount(e, weights=d_pair, minlength=cells.shape[0])
        grads = dsizes * d_sizes[:, None, None]
        return values, assemble.scatter_gradient(cells, grads, nv)

    # -- public API (per-vertex integrand) -------------------------------------------------
    def integrand(self, mesh: Mesh, selection: Selection | None = None) -> FloatArray:
        """One value per vertex: the size variance of its elements (zero outside the selection)."""
        return self._evaluate(mesh, selection, False)[0]

    def total(self, mesh: Mesh, selection: Selection | None = None) -> float:
        """Sum of the per-vertex integrand."""
        return float(np.sum(self._evaluate(mesh, selection, False)[0]))

    def value_and_gradient(self, mesh: Mesh, selection: Selection | None = None) -> tuple[float, FloatArray]:
        """``(total, gradient)``; the gradient has the shape of ``mesh.vertices``."""
        values, grad = self._evaluate(mesh, selection, True)
        return float(np.sum(values)), grad

    def __repr__(self):
        return f"EquiElement(grade={self.size_grade!r}, weighted={self.weight is not None})"
