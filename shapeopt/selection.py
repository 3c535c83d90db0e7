"""Selections: subsets of a mesh's elements, grade by grade."""

from __future__ import annotations

from typing import TYPE_CHECKING, Callable, Mapping

import numpy as np
from numpy.typing import ArrayLike

from ._typing import BoolArray, FloatArray, IntArray

from .errors import SelectionError

if TYPE_CHECKING:  # annotations only: the functionals that meshes know select with selections
    from .mesh import Mesh

__all__ = ["Selection"]


class Selection:
    """A set of mesh elements, stored as one boolean mask per grade.

    Parameters
    ----------
    mesh : Mesh
    predicate : callable, optional
        ``predicate(x) -> bool array`` on vertex coordinates ``x`` of shape ``(nv, dim)``;
        selects the vertices where it is true.
    boundary : bool
        Select the boundary: the top-grade faces that belong to exactly one cell, with their
        vertices and edges.  Combined with ``predicate`` by intersection.

    Notes
    -----
    Grades that were not selected explicitly are derived when asked for: ``ids(k)`` of such a
    grade lists the elements whose vertices are all selected (the rule of :meth:`add_grade`).
    """

    def __init__(
        self,
        mesh: Mesh,
        predicate: Callable[[FloatArray], ArrayLike] | None = None,
        boundary: bool = False,
        *,
        masks: Mapping[int, ArrayLike] | None = None,
    ) -> None:
        self.mesh: Mesh = mesh
        self._masks: dict[int, BoolArray] = {}
        if masks is not None:
            for k, m in masks.items():
                self._masks[int(k)] = np.asarray(m, dtype=bool)
            return
        nv = mesh.nv
        if boundary:
            top = mesh.max_grade
            if top == 0:
                raise SelectionError("a point cloud has no boundary to select")
            for k in range(top):
                mask = np.zeros(mesh.count(k), dtype=bool)
                mask[mesh.boundary(k)] = True
                self._masks[k] = mask
        if predicate is not None:
            x = mesh.vertices
            try:
                sel = np.asarray(predicate(x))
            except Exception as exc:
                raise SelectionError(f"the selection predicate failed on the (nv, dim) vertex array: {exc}") from exc
            if sel.shape == ():
                sel = np.full(nv, bool(sel))
            if sel.shape != (nv,):
                raise SelectionError(
                    f"the predicate must return one bool per vertex, shape ({nv},), got {sel.shape}; "
                    "it receives all vertex coordinates at once as an (nv, dim) array"
                )
            sel = sel.astype(bool)
            if boundary:
                self._masks = {0: self._masks[0] & sel}
                for k in range(1, mesh.max_grade):
                    self._masks[k] = self._derive(k, self._masks[0]) & self._boundary_mask(k)
            else:
                self._masks[0] = sel
        if not self._masks:
            self._masks[0] = np.zeros(nv, dtype=bool)

    @classmethod
    def from_ids(cls, mesh: Mesh, ids: ArrayLike, grade: int = 0) -> Selection:
        """Selection of the given element ids of one grade."""
        mask = np.zeros(mesh.count(grade), dtype=bool)
        mask[np.asarray(ids, dtype=np.int64)] = True
        return cls(mesh, masks={grade: mask})

    @classmethod
    def all(cls, mesh: Mesh) -> Selection:
        """Every element of every grade present."""
        return cls(mesh, masks={k: np.ones(mesh.count(k), dtype=bool) for k in mesh.grades})

    def _boundary_mask(self, k):
        mask = np.zeros(self.mesh.count(k), dtype=bool)
        mask[self.mesh.boundary(k)] = True
        return mask

    def _derive(self, k, vertex_mask):
        return vertex_mask[self.mesh.cells(k)].all(axis=1)

    def add_grade(self, k: int) -> Selection:
        """Select the grade-k elements whose vertices are all selected; returns self."""
        k = int(k)
        self._masks[k] = self._derive(k, self.mask(0))
        return self

    def mask(self, k: int) -> BoolArray:
        """Boolean mask over the grade-k elements."""
        k = int(k)
        if k in self._masks:
            return self._masks[k]
        if k == 0:
            # only higher grades were given: their vertices are selected
            mask = np.zeros(self.mesh.nv, dtype=bool)
            for g, m in self._masks.items():
                mask[self.mesh.cells(g)[m].ravel()] = True
            return mask
        return self._derive(k, self.mask(0))

    def ids(self, k: int = 0) -> IntArray:
        """Ids of the selected grade-k elements, ascending."""
        return np.flatnonzero(self.mask(k))

    def grades(self) -> list[int]:
        """Grades with an explicit mask."""
        return sorted(self._masks)

    def count(self, k: int = 0) -> int:
        return int(self.mask(k).sum())

    def _combine(self, other, op):
        if not isinstance(other, Selection):
            return NotImplemented
        if other.mesh is not self.mesh and (other.mesh.nv != self.mesh.nv):
            raise SelectionError("cannot combine selections of different meshes")
        grades = set(self._masks) | set(other._masks)
        return Selection(self.mesh, masks={k: op(self.mask(k), other.mask(k)) for k in grades})

    def union(self, other: Selection) -> Selection:
        return self._combine(other, np.logical_or)

    def intersection(self, other: Selection) -> Selection:
        return self._combine(other, np.logical_and)

    def difference(self, other: Selection) -> Selection:
        return self._combine(other, lambda a, b: a & ~b)

    __or__ = union
    __and__ = intersection
    __sub__ = difference

    def __invert__(self) -> Selection:
        return Selection(self.mesh, masks={k: ~m for k, m in self._masks.items()})

    def __repr__(self) -> str:
        counts = ", ".join(f"grade {k}: {int(m.sum())}/{m.size}" for k, m in sorted(self._masks.items()))
        return f"Selection({counts})"
