"""The constraints a problem builds from functionals: a total held at a target
(:class:`GlobalConstraint`), and one equation or inequality per element
(:class:`LocalConstraint`, e.g. a vertex outside an obstacle), with the barrier energy a
one-sided local constraint stands in for while contacts are found (:class:`ConstraintBarrier`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Callable

import numpy as np
import scipy.sparse as sp

from .._typing import BoolArray, FloatArray

from ..errors import FunctionalError
from ..functionals import assemble
from ..functionals.barrier import Barrier
from ..functionals.base import Functional
from ..geometry import Obstacle
from ..geometry.check import Measured
from ..selection import Selection
from ..terms import Energy
from .base import Constraint
from .crossing import crossing_reason
from .rows import ConstraintRows

if TYPE_CHECKING:  # annotations only: the layout and the problem build on constraints
    from ..dofs import DofBlock, DofLayout, State
    from ..mesh import Mesh
    from ..terms import Term

__all__ = ["GlobalConstraint", "LocalConstraint", "ConstraintBarrier"]


def _describe_selection(selection):
    return "all" if selection is None else repr(selection)


def _field_blocks(functional, layout):
    blocks = (layout.field_block(f) for f in getattr(functional, "fields", ()))
    return [b for b in blocks if b is not None]


def _has_kernel(functional, name):
    return getattr(type(functional), name) is not getattr(Functional, name)


@dataclass
class GlobalConstraint(Constraint):
    """The functional's total over the selection stays at ``target`` (one row)."""

    functional: Functional
    selection: Selection | None = None
    target: float | None = None

    dense = True

    def freeze(self, mesh: Mesh) -> None:
        if self.target is None:
            self.target = float(self.functional.total(mesh, self.selection))

    def rows(self, state: State, layout: DofLayout) -> ConstraintRows:
        f, mesh = self.functional, state.mesh
        parts: list[tuple[DofBlock, Any]] = []
        if layout.vertex_block is not None:
            value, g = f.value_and_gradient(mesh, self.selection)
            parts.append((layout.vertex_block, sp.csr_matrix(g.reshape(1, -1))))
        else:
            value = f.total(mesh, self.selection)
        for block in _field_blocks(f, layout):
            grad = f.field_gradient(mesh, block.field, self.selection)
            parts.append((block, sp.csr_matrix(grad.reshape(1, -1))))
        # the target is frozen before an optimizer asks for rows
        return ConstraintRows.of(self, [value - self.target], layout.place_columns(parts, 1))  # type: ignore[operator]

    def has_curvature(self, layout: DofLayout) -> bool:
        """Whether the functional has second derivatives in the unknowns of ``layout`` (its
        Hessian, its field Hessian; none across vertices and a field together)."""
        f = self.functional
        fields = _field_blocks(f, layout)
        if layout.vertex_block is not None and not f.has_hessian:
            return False
        if fields and not f.has_field_hessian:
            return False
        return not (fields and layout.vertex_block is not None)

    def curvature(self, state: State, layout: DofLayout, weights: FloatArray) -> sp.spmatrix | None:
        if not self.has_curvature(layout):
            return None
        f, mesh = self.functional, state.mesh
        if layout.vertex_block is not None:
            return layout.place_hessian([((layout.vertex_block, layout.vertex_block),
                                          weights[0] * f.hessian(mesh, self.selection))])
        parts = [((b, b), weights[0] * f.field_hessian(mesh, b.field, self.selection))
                 for b in _field_blocks(f, layout)]
        return layout.place_hessian(parts)

    def __str__(self) -> str:
        target = "its initial value" if self.target is None else f"{self.target:.12g}"
        return f"constraint {self.functional!r} on {_describe_selection(self.selection)} == {target}"


@dataclass
class LocalConstraint(Constraint):
    """Each element of the functional's grade: ``integrand == target``, or
    ``integrand >= target`` when ``onesided`` (an obstacle); one row per element."""

    functional: Functional
    selection: Selection | None = None
    onesided: bool = False
    target: float = 0.0

    # -- rows -------------------------------------------------------------------------------
    def _ids(self, mesh):
        """Element ids of the rows (None: every element of the grade)."""
        f = self.functional
        sel = self.selection if self.selection is not None else f.default_selection(mesh)
        return None if sel is None else sel.ids(f.element_grade(mesh))

    def count(self, mesh: Mesh) -> int:
        """Number of rows on ``mesh``."""
        ids = self._ids(mesh)
        return mesh.count(self.functional.element_grade(mesh)) if ids is None else ids.shape[0]

    def _vertex_jacobian(self, mesh):
        """Per-element values and their Jacobian over the vertex coordinates.

        Element-sum functionals give per-element gradients through their kernel, so the
        Jacobian is built for any grade.  A grade-0 functional that only overrides the public
        methods is handled through ``gradient``: at grade 0 the gradient restricted to a
        vertex *is* the gradient of that vertex's integrand.
        """
        f = self.functional
        n = mesh.nv * mesh.dim
        if _has_kernel(f, "element_gradients"):
            el = f.elements(mesh, self.selection)
            values, grads = f.element_gradients(el)
            return values, assemble.element_jacobian(el.cells, grads, n)
        if f.element_grade(mesh) == 0:
            ids = self._ids(mesh)
            ids = np.arange(mesh.nv) if ids is None else ids
            values = f.integrand(mesh, self.selection)[ids]
            grads = f.gradient(mesh, self.selection)[ids]
            return values, assemble.element_jacobian(ids[:, None], grads[:, None, :], n)
        raise FunctionalError(
            f"{type(f).__name__} as a local constraint needs an element_gradients kernel "
            f"(per-element gradients) on grade {f.element_grade(mesh)}"
        )

    def _field_jacobian(self, mesh, block):
        f = self.functional
        if not _has_kernel(f, "element_field_gradients"):
            raise FunctionalError(f"{type(f).__name__} as a local field constraint needs element_field_gradients")
        el = f.elements(mesh, self.selection)
        values = f.element_values(el)
        grads = f.element_field_gradients(el)[f.field_index(block.field)]
        w = block.width
        cells = el.cells if block.field.grade == 0 else el.ids[:, None]
        return values, assemble.element_jacobian(cells, grads.reshape(el.n, cells.shape[1], w), block.size, w)

    def rows(self, state: State, layout: DofLayout) -> ConstraintRows:
        mesh = state.mesh
        values: Any = None
        parts: list[tuple[DofBlock, Any]] = []
        if layout.vertex_block is not None:
            values, J = self._vertex_jacobian(mesh)
            parts.append((layout.vertex_block, J))
        for block in _field_blocks(self.functional, layout):
            v, J = self._field_jacobian(mesh, block)
            values = v if values is None else values
            parts.append((block, J))
        if values is None:
            raise FunctionalError(f"local constraint {self.functional!r} does not depend on the field being optimized")
        residual = np.asarray(values, dtype=float) - self.target
        return ConstraintRows.of(self, residual, layout.place_columns(parts, residual.shape[0]), self.onesided)

    # -- curvature --------------------------------------------------------------------------
    def has_curvature(self, layout: DofLayout) -> bool:
        """Whether the functional has a Hessian (the rows' curvature is over the vertices)."""
        return layout.vertex_block is not None and self.functional.has_hessian

    def curvature(self, state: State, layout: DofLayout, weights: FloatArray) -> sp.spmatrix | None:
        """``sum_e weights_e * Hessian(integrand_e)`` (vertex unknowns), or None."""
        if layout.vertex_block is None:
            return None
        f, mesh = self.functional, state.mesh
        if _has_kernel(f, "element_hessians"):
            el = f.elements(mesh, self.selection)
            blocks = f.element_hessians(el) * weights[:, None, None, None, None]
            H = assemble.scatter_hessian(el.cells, blocks, mesh.nv)
        elif f.element_grade(mesh) == 0 and f.has_hessian:
            ids = self._ids(mesh)
            ids = np.arange(mesh.nv) if ids is None else ids
            per_vertex = np.zeros(mesh.nv)
            per_vertex[ids] = weights
            # grade-0 Hessians are block diagonal: weighting rows weights each vertex's block
            H = sp.diags(np.repeat(per_vertex, mesh.dim)) @ f.hessian(mesh, self.selection)
        else:
            return None
        return layout.place_hessian([((layout.vertex_block, layout.vertex_block), H)])

    # -- obstacles --------------------------------------------------------------------------
    def barrier(self, gap: float, stiffness: float) -> Term:
        if not self.onesided:
            return super().barrier(gap, stiffness)
        return ConstraintBarrier(self, gap, stiffness)

    def _points(self, state):
        mesh = state.mesh
        ids = self._ids(mesh)
        return mesh.vertices if ids is None else mesh.vertices[ids]

    def _obstacle(self, mesh: Mesh) -> Obstacle | None:
        """The functional as an obstacle that knows its geometry (a level set of the vertices
        that implements :class:`~shapeopt.geometry.Obstacle`), or None."""
        f = self.functional
        return f if f.element_grade(mesh) == 0 and isinstance(f, Obstacle) else None

    def penetration(self, state: State) -> FloatArray:
        """How deep each row's vertex is inside its obstacle: a length (minus the signed
        distance) when the functional is an obstacle, else the residual's units."""
        obstacle = self._obstacle(state.mesh)
        if obstacle is not None:
            return obstacle.depth(self._points(state))
        return super().penetration(state)

    def through(self, state: State) -> BoolArray:
        """Vertices deeper inside their obstacle than its ``tunnel_depth``: a straight step
        whose path dips that deep went through the obstacle, not around it (none for an
        obstacle whose curvature, and so its tunnel depth, is unknown)."""
        obstacle = self._obstacle(state.mesh)
        if obstacle is not None and obstacle.tunnel_depth is not None:
            return self.penetration(state) > obstacle.tunnel_depth
        return super().through(state)

    def held_obstacle(self, state: State) -> Measured | None:
        """The functional as an obstacle held at the selected vertices, when it is one."""
        obstacle = self._obstacle(state.mesh) if self.onesided else None
        return None if obstacle is None else Measured(obstacle, None, str(self), "vertices", self.selection)

    def __str__(self) -> str:
        op = ">=" if self.onesided else "=="
        return (
            f"local constraint {self.functional!r} on {_describe_selection(self.selection)}: "
            f"integrand {op} {self.target:g} per element"
        )


class ConstraintBarrier(Energy):
    """The barrier energy of a one-sided :class:`LocalConstraint`
    (:class:`~shapeopt.functionals.barrier.Barrier` of its functional over its selection),
    which also refuses a step whose straight path carries a vertex through the obstacle."""

    #: interior points of a step where the path is checked
    PATH_POINTS: tuple[float, ...] = (0.25, 0.5, 0.75)

    def __init__(self, constraint: LocalConstraint, gap: float, stiffness: float) -> None:
        super().__init__(Barrier(constraint.functional, gap=gap, stiffness=stiffness, target=constraint.target),
                         constraint.selection)
        self.constraint: LocalConstraint = constraint

    def check_step(self, path: Callable[[float], State]) -> str | None:
        # a straight step that slides a contact vertex along a curved obstacle dips into it
        # between its (feasible) end points: harmless, only iterates count; a dip past the
        # obstacle's tunnel depth carries the vertex to its far side
        for t in self.PATH_POINTS:
            if np.any(self.constraint.through(path(t))):
                return "the step would carry a vertex through an obstacle"
        return crossing_reason([self.constraint], path)
