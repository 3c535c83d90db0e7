"""A body's whole boundary surface outside an obstacle, not only its vertices.

Vertex rows (:class:`~shapeopt.constraints.ObstacleConstraint`, a level set's
:class:`~shapeopt.constraints.LocalConstraint`) keep the boundary's vertices out; the flat
faces between them still dip into a curved obstacle by their chord error, and an obstacle
smaller than the faces slips between the vertices or is swallowed whole.
:class:`SurfaceContact` holds the surface itself.

Its rows are the surface's *features* against each part of the obstacle: every boundary
vertex, and every boundary edge and face whose nearest (or deepest) point lies inside it,
not on its rim.  A feature's residual is its least signed distance
(:meth:`~shapeopt.geometry.Obstacle.proximity`: exact for spheres, beads and planes, converged
for other shapes); where the attaining point lies on the rim the same contact is a lower
feature's (an edge's end is a vertex), and the row is void
(:data:`~shapeopt.constraints.rows.VOID`: never active, never held).  So a contact is one
row, and the active set holds it once.  The row's gradient is ``lambda_k n`` on the
feature's vertex ``k`` (the envelope theorem), its curvature the Hessian of a minimum over a
face (:mod:`shapeopt.geometry.sensitivity`).

While the contacts are found, its barrier (:meth:`SurfaceContact.barrier`) sums over the faces
alone, each face's least distance: that is continuous as contacts slide from a face onto an
edge or a vertex, which the feature rows are not.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import scipy.sparse as sp

from .._typing import BoolArray, FloatArray, IntArray
from ..errors import MeshError, ParameterError
from ..functionals import assemble
from ..geometry import Obstacle
from ..geometry.check import Measured
from ..geometry.sensitivity import least_distance_derivatives
from .base import Constraint
from .rows import VOID, ConstraintRows

if TYPE_CHECKING:  # annotations only: the layout and the problem build on constraints
    from ..dofs import DofLayout, State
    from ..mesh import Mesh
    from ..selection import Selection
    from ..terms import Term

__all__ = ["SurfaceContact"]

#: barycentric weights at or below this put an attaining point on a feature's rim
RIM_WEIGHT = 1e-10
#: pairs farther than this from the obstacle (the widest barrier's range, 0.1) are void
#: without being measured
REACH = 0.1


def _boundary_features(mesh, selection, grades):
    """Vertex-id rows of the boundary's elements of each grade in ``grades`` (in ``selection``)."""
    if mesh.max_grade != mesh.dim:
        raise MeshError(f"SurfaceContact holds the boundary of a volume mesh (tetrahedra in 3D, triangles in 2D), "
                        f"got {mesh!r}")
    out = []
    for k in grades:
        ids = np.asarray(mesh.boundary(k), dtype=np.int64)
        if selection is not None:
            ids = np.intersect1d(ids, selection.ids(k))
        out.append(ids[:, None] if k == 0 else mesh.cells(k)[ids])
    return out


def _measure_pairs(obstacle, mesh, pairs, rim):
    """``(rows, proximity)``: the live (feature, part) pairs — within :data:`REACH` of the
    obstacle (the others are not measured) and, with ``rim``, attained off the feature's rim —
    and their :class:`~shapeopt.geometry.Proximity`."""
    F = mesh.vertices[pairs.features]
    centroids = F.mean(axis=1)
    size = np.linalg.norm(F - centroids[:, None], axis=2).max(axis=1)
    feature, part = obstacle.near(centroids, REACH + size)
    rows = np.sort(feature * pairs.n_parts + part)
    near = obstacle.proximity(mesh.vertices[pairs.cells[rows]].reshape(rows.size, pairs.cells.shape[1], mesh.dim),
                              pairs.parts[rows])
    if rim and pairs.cells.shape[1] > 1:
        live = np.all(near.barycentric > RIM_WEIGHT, axis=1)
        rows, near = rows[live], near.take(np.flatnonzero(live))
    return rows, near


def _residual(pairs, rows, near):
    """Every pair's residual: its least distance where live, :data:`VOID` elsewhere."""
    residual = np.full(pairs.m, VOID)
    residual[rows] = near.distance
    return residual


def _gradients(near):
    """The live rows' gradients ``lambda_k n`` on the feature's vertices."""
    return near.barycentric[:, :, None] * near.normal[:, None, :]


def _curvature(obstacle, mesh, pairs, rows, near, weights):
    """``sum weights * Hessian`` of the live rows that ``weights`` (over all the pairs) weigh."""
    w = weights[rows]
    used = np.flatnonzero(w != 0)
    hessian = obstacle.distance_hessian(near.on_simplex[used], near.part[used])
    _, blocks = least_distance_derivatives(mesh.vertices[pairs.cells[rows[used]]], near.barycentric[used],
                                           near.normal[used], hessian)
    return assemble.scatter_hessian(pairs.cells[rows[used]], blocks * w[used, None, None, None, None], mesh.nv)


def _penetration(pairs, rows, near):
    """How deep each pair reaches into the obstacle (0 where it stays out, and for a void row),
    bounded from above where the obstacle certifies its distances."""
    out = np.zeros(pairs.m)
    out[rows] = np.maximum(-near.lower, 0.0)
    return out


def _sparse_rows(entries, m, n_columns):
    """The sparse ``(m, n_columns)`` matrix of rows given as ``(row ids, cells (r, k+1),
    gradients (r, k+1, dim))`` groups (every other row zero)."""
    rows, cols, data = [], [], []
    for ids, cells, grads in entries:
        dim = grads.shape[2]
        rows.append(np.repeat(ids, cells.shape[1] * dim))
        cols.append((cells[:, :, None] * dim + np.arange(dim)).ravel())
        data.append(grads.ravel())
    return sp.csr_matrix((np.concatenate(data), (np.concatenate(rows), np.concatenate(cols))), shape=(m, n_columns))


class _Pairs:
    """(feature, part) pairs of one grade, features major: row ``f * n_parts + p``."""

    def __init__(self, cells, n_parts):
        self.features = cells
        self.n_parts = n_parts
        self.cells = np.repeat(cells, n_parts, axis=0)
        self.parts = np.tile(np.arange(n_parts), cells.shape[0])

    @property
    def m(self):
        return self.cells.shape[0]


class SurfaceContact(Constraint):
    """Every point of the body's boundary surface in ``selection`` (default: the whole
    boundary) outside ``obstacle``: one one-sided row per (vertex, edge or face of the
    surface, part of the obstacle), the feature's least signed distance (a length) ``>= 0``
    (see the module docstring)."""

    onesided = True
    _vertex_rows = 0  # how many rows its vertices have, known once its features are

    def __init__(self, obstacle: Obstacle, selection: Selection | None = None) -> None:
        if not isinstance(obstacle, Obstacle):
            raise ParameterError(f"SurfaceContact needs a shapeopt.geometry.Obstacle, got {obstacle!r}")
        self.obstacle = obstacle
        self.selection = selection

    @property
    def barrier_gap(self) -> float:  # type: ignore[override]
        """A thousandth of the obstacle's scale (or of a unit length): near a contact a
        vertex, its edges and its faces are all within a wide barrier's range of the obstacle,
        and only a narrow one tells which of them touch before the active set holds them."""
        return 1e-3 * (self.obstacle.scale or 1.0)

    def faces(self, mesh: Mesh) -> IntArray:
        """The boundary faces held, as vertex-id rows ``(m, dim)``."""
        return _boundary_features(mesh, self.selection, [mesh.dim - 1])[0]

    def _features(self, mesh):
        """The (feature, part) pairs of each grade of the boundary, kept for the mesh's
        topology (the copies a solve makes share it)."""
        key = (id(mesh.cells(mesh.max_grade)), self.obstacle.n_parts)
        if getattr(self, "_features_key", None) != key:
            self._features_cache = [_Pairs(cells, self.obstacle.n_parts)
                                    for cells in _boundary_features(mesh, self.selection, range(mesh.dim))]
            self._features_key = key
            self._vertex_rows = self._features_cache[0].m
        return self._features_cache

    def _measure(self, mesh, pairs):
        return _measure_pairs(self.obstacle, mesh, pairs, rim=True)

    def rows(self, state: State, layout: DofLayout) -> ConstraintRows:
        mesh = state.mesh
        residuals, entries, start = [], [], 0
        for pairs in self._features(mesh):
            rows, near = self._measure(mesh, pairs)
            residuals.append(_residual(pairs, rows, near))
            entries.append((start + rows, pairs.cells[rows], _gradients(near)))
            start += pairs.m
        residual = np.concatenate(residuals)
        blocks: list[tuple[Any, Any]] = []
        if layout.vertex_block is not None:
            blocks.append((layout.vertex_block, _sparse_rows(entries, start, mesh.nv * mesh.dim)))
        return ConstraintRows.of(self, residual, layout.place_columns(blocks, residual.shape[0]), onesided=True)

    def snappable(self, m: int) -> BoolArray:
        """The vertex rows (they come first): a vertex, its edges and its faces are all near one
        contact, and the active set, not the barrier's distances, tells which edges and faces
        touch."""
        mask = np.zeros(m, dtype=bool)
        mask[:self._vertex_rows] = True
        return mask

    def has_curvature(self, layout: DofLayout) -> bool:
        return layout.vertex_block is not None and self.obstacle.has_distance_hessian

    def curvature(self, state: State, layout: DofLayout, weights: FloatArray) -> sp.spmatrix | None:
        """``sum_rows weights * Hessian(the feature's least signed distance)`` over the vertices
        (a void row has none: its contact is a lower feature's)."""
        vertices = layout.vertex_block
        if vertices is None or not self.obstacle.has_distance_hessian:
            return None
        mesh = state.mesh
        H = sp.csr_matrix((mesh.nv * mesh.dim, mesh.nv * mesh.dim))
        start = 0
        for pairs in self._features(mesh):
            rows, near = self._measure(mesh, pairs)
            H = H + _curvature(self.obstacle, mesh, pairs, rows, near, weights[start:start + pairs.m])
            start += pairs.m
        return layout.place_hessian([((vertices, vertices), H)])

    def penetration(self, state: State) -> FloatArray:
        """How deep each row's feature reaches into the obstacle (0 where it stays out, and for
        a void row), bounded from above where the obstacle certifies its distances."""
        mesh = state.mesh
        return np.concatenate([_penetration(pairs, *self._measure(mesh, pairs)) for pairs in self._features(mesh)])

    def through(self, state: State) -> BoolArray:
        depth = self.obstacle.tunnel_depth
        if depth is None:
            return super().through(state)
        return self.penetration(state) > depth

    def barrier(self, gap: float, stiffness: float) -> Term:
        """The barrier over the faces' least distances (continuous while contacts slide
        between features), refusing a step whose path carries a face through the obstacle."""
        from .barrier import RowBarrier

        return RowBarrier(_FaceDistances(self), gap, stiffness)

    def held_obstacle(self, state: State) -> Measured:
        return Measured(self.obstacle, None, str(self), "surface", self.selection)

    def __str__(self) -> str:
        where = "the boundary surface" if self.selection is None else f"the boundary surface of {self.selection!r}"
        return f"surface contact: {where} outside {self.obstacle!r}"


class _FaceDistances(Constraint):
    """The faces of a :class:`SurfaceContact` alone, each (face, part) a row: the barrier's
    rows (the faces overlap on their edges and vertices, so these rows are redundant where
    a contact sits on a vertex, which a barrier does not mind)."""

    onesided = True

    def __init__(self, contact: SurfaceContact) -> None:
        self.contact = contact

    def _pairs(self, mesh):
        return self.contact._features(mesh)[-1]  # the top grade's: the faces

    def rows(self, state: State, layout: DofLayout) -> ConstraintRows:
        mesh = state.mesh
        pairs = self._pairs(mesh)
        rows, near = _measure_pairs(self.contact.obstacle, mesh, pairs, rim=False)
        blocks: list[tuple[Any, Any]] = []
        if layout.vertex_block is not None:
            blocks.append((layout.vertex_block, _sparse_rows([(rows, pairs.cells[rows], _gradients(near))], pairs.m,
                                                             mesh.nv * mesh.dim)))
        return ConstraintRows.of(self, _residual(pairs, rows, near), layout.place_columns(blocks, pairs.m),
                                 onesided=True)

    def has_curvature(self, layout: DofLayout) -> bool:
        return self.contact.has_curvature(layout)

    def curvature(self, state: State, layout: DofLayout, weights: FloatArray) -> sp.spmatrix | None:
        vertices = layout.vertex_block
        if vertices is None or not self.contact.obstacle.has_distance_hessian:
            return None
        mesh = state.mesh
        pairs = self._pairs(mesh)
        rows, near = _measure_pairs(self.contact.obstacle, mesh, pairs, rim=False)
        H = _curvature(self.contact.obstacle, mesh, pairs, rows, near, weights)
        return layout.place_hessian([((vertices, vertices), H)])

    def penetration(self, state: State) -> FloatArray:
        pairs = self._pairs(state.mesh)
        return _penetration(pairs, *_measure_pairs(self.contact.obstacle, state.mesh, pairs, rim=False))

    def through(self, state: State) -> BoolArray:
        depth = self.contact.obstacle.tunnel_depth
        if depth is None:
            return np.zeros(self._pairs(state.mesh).m, dtype=bool)
        return self.penetration(state) > depth

    def __str__(self) -> str:
        return f"the faces of {self.contact}"
