"""Any obstacle as a one-sided constraint: every selected vertex stays outside it, one row per
vertex whose residual is the vertex's signed distance (a length), whatever the obstacle is
(:class:`shapeopt.geometry.Obstacle`: a plugin's shape that knows only its geometry works
with every optimizer, Newton's barrier included)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import scipy.sparse as sp

from .._typing import BoolArray, FloatArray
from ..errors import ParameterError
from ..functionals import assemble
from ..geometry import Obstacle
from ..geometry.check import Measured
from .base import Constraint
from .rows import ConstraintRows

if TYPE_CHECKING:  # annotations only: the layout and the problem build on constraints
    from ..dofs import DofLayout, State
    from ..mesh import Mesh
    from ..selection import Selection

__all__ = ["ObstacleConstraint"]


class ObstacleConstraint(Constraint):
    """Every vertex of ``selection`` (default: all) outside ``obstacle``:
    ``signed_distance(x_v) >= 0``, with the obstacle's normal as each row's gradient and its
    :meth:`~shapeopt.geometry.Obstacle.distance_hessian` (when it has one) as the rows'
    curvature."""

    onesided = True

    def __init__(self, obstacle: Obstacle, selection: Selection | None = None) -> None:
        if not isinstance(obstacle, Obstacle):
            raise ParameterError(f"ObstacleConstraint needs a shapeopt.geometry.Obstacle, got {obstacle!r}")
        self.obstacle = obstacle
        self.selection = selection

    def _ids(self, mesh: Mesh) -> np.ndarray:
        return np.arange(mesh.nv) if self.selection is None else self.selection.ids(0)

    def rows(self, state: State, layout: DofLayout) -> ConstraintRows:
        mesh = state.mesh
        ids = self._ids(mesh)
        near = self.obstacle.point_proximity(mesh.vertices[ids])
        parts: list[tuple[Any, Any]] = []
        if layout.vertex_block is not None:
            parts.append((layout.vertex_block,
                          assemble.element_jacobian(ids[:, None], near.normal[:, None, :], mesh.nv * mesh.dim)))
        return ConstraintRows.of(self, near.distance, layout.place_columns(parts, ids.shape[0]), onesided=True)

    def has_curvature(self, layout: DofLayout) -> bool:
        return layout.vertex_block is not None and self.obstacle.has_distance_hessian

    def curvature(self, state: State, layout: DofLayout, weights: FloatArray) -> sp.spmatrix | None:
        """``sum_v weights_v * Hessian(signed distance at x_v)``: block diagonal in the vertices."""
        vertices = layout.vertex_block
        if vertices is None or not self.obstacle.has_distance_hessian:
            return None
        mesh = state.mesh
        ids = self._ids(mesh)
        blocks = self.obstacle.distance_hessian(mesh.vertices[ids]) * weights[:, None, None]
        H = assemble.scatter_hessian(ids[:, None], blocks[:, None, :, None, :], mesh.nv)
        return layout.place_hessian([((vertices, vertices), H)])

    def penetration(self, state: State) -> FloatArray:
        mesh = state.mesh
        return self.obstacle.depth(mesh.vertices[self._ids(mesh)])

    def through(self, state: State) -> BoolArray:
        depth = self.obstacle.tunnel_depth
        if depth is None:
            return super().through(state)
        return self.penetration(state) > depth

    def held_obstacle(self, state: State) -> Measured:
        return Measured(self.obstacle, None, str(self), "vertices", self.selection)

    def __str__(self) -> str:
        where = "every vertex" if self.selection is None else repr(self.selection)
        return f"obstacle constraint: {where} outside {self.obstacle!r}"
