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
edge or a vertex, which the feature rows are not.  Against a flat obstacle it sums over the
vertices: a face's least distance to a plane is its lowest vertex's, and the faces' minimum
has a kink wherever a face lies flat on the plane.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import scipy.sparse as sp

from .._typing import BoolArray, FloatArray, IntArray
from ..errors import MeshError, ParameterError
from ..functionals import assemble
from ..geometry import Obstacle, Proximity
from ..geometry.check import Measured
from ..geometry.sensitivity import least_distance_derivatives
from .base import Constraint
from .rows import VOID, ConstraintRows

if TYPE_CHECKING:  # annotations only: the layout and the problem build on constraints
    from ..dofs import DofLayout, State, Unknowns
    from ..mesh import Mesh
    from ..selection import Selection
    from ..terms import Term

__all__ = ["SurfaceContact"]

#: barycentric weights at or below this put an attaining point on a feature's rim
RIM_WEIGHT = 1e-10
#: pairs farther than this from the obstacle (the widest barrier's range, 0.1) are void
#: without being measured
REACH = 0.1
#: how near the barrier brings the contacts before the active set holds them, over the
#: obstacle's scale (:attr:`SurfaceContact.contact_distance`)
CONTACT_DISTANCE = 1e-5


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


def _measure_pairs(obstacle, mesh, pairs, rim, positions=None):
    """``(rows, proximity)``: the live (feature, part) pairs — within :data:`REACH` of the
    obstacle (the others are not measured) and, with ``rim``, attained off the feature's rim —
    and their :class:`~shapeopt.geometry.Proximity`.

    A solve asks for the same positions several times (the energy, the rows, the curvature),
    so the last answer is kept per ``rim`` while the vertices (and the ``positions`` of a moving
    obstacle's parts) stay where they were.  Against a
    convex obstacle of converged distances each pair's minimization starts from its last
    answer (a local minimum is the least there, and its bound is certified from any start)."""
    memo = pairs.memo.get(rim)
    if memo is not None and np.array_equal(memo[0], mesh.vertices) and (
            positions is None or np.array_equal(memo[1], positions)):
        return memo[2], memo[3]
    F = mesh.vertices[pairs.features]
    centroids = F.mean(axis=1)
    size = np.linalg.norm(F - centroids[:, None], axis=2).max(axis=1)
    feature, part = obstacle.near(centroids, REACH + size)
    rows = np.sort(feature * pairs.n_parts + part)
    X = mesh.vertices[pairs.cells[rows]].reshape(rows.size, pairs.cells.shape[1], mesh.dim)
    if pairs.warm is None:
        near = obstacle.proximity(X, pairs.parts[rows])
    else:
        near = _warm_proximity(obstacle, X, pairs.parts[rows], pairs.warm[rows])
        pairs.warm[rows] = near.barycentric
    if rim and pairs.cells.shape[1] > 1:
        live = np.all(near.barycentric > RIM_WEIGHT, axis=1)
        rows, near = rows[live], near.take(np.flatnonzero(live))
    pairs.memo[rim] = (mesh.vertices.copy(), None if positions is None else np.array(positions), rows, near)
    return rows, near


def _warm_proximity(obstacle, X, parts, start):
    """The obstacle's proximity of simplices ``X``, each started from its barycentric
    coordinates in ``start`` where it has them (NaN where not: those start afresh)."""
    warm = np.flatnonzero(~np.isnan(start[:, 0]))
    if warm.size == X.shape[0]:
        return obstacle.proximity(X, parts, start)
    if warm.size == 0:
        return obstacle.proximity(X, parts)
    cold = np.flatnonzero(np.isnan(start[:, 0]))
    a, b = obstacle.proximity(X[warm], parts[warm], start[warm]), obstacle.proximity(X[cold], parts[cold])
    order = np.argsort(np.concatenate([warm, cold]))
    return Proximity(*(np.concatenate([getattr(a, name), getattr(b, name)])[order]
                       for name in ("distance", "on_simplex", "on_obstacle", "normal", "barycentric", "part", "lower")))


def _sub_features(n_vertices, k):
    """Local vertex ids ``(n_sub, k)`` of the ``k``-vertex features of a simplex of ``n_vertices``."""
    from itertools import combinations

    return np.array(list(combinations(range(n_vertices), k)), dtype=np.int64)


def _feature_keys(sorted_cells, parts, n_parts, base):
    """One integer per (feature given by its sorted vertex ids ``(..., k)``, below ``base``;
    part of the obstacle)."""
    key = np.zeros(sorted_cells.shape[:-1], dtype=np.int64)
    for j in range(sorted_cells.shape[-1]):
        key = key * base + sorted_cells[..., j]
    return key * n_parts + parts


def _residual(pairs, rows, near):
    """Every pair's residual: its least distance where live, :data:`VOID` elsewhere."""
    residual = np.full(pairs.m, VOID)
    residual[rows] = near.distance
    return residual


def _gradients(near):
    """The live rows' gradients ``lambda_k n`` on the feature's vertices."""
    return near.barycentric[:, :, None] * near.normal[:, None, :]


def _curvature(obstacle, mesh, pairs, rows, near, weights, n_moving=0):
    """``sum weights * Hessian`` of the live rows that ``weights`` (over all the pairs) weigh:
    ``(vertices-vertices, vertices-parts, parts-parts)``, the last two None unless the
    obstacle's ``n_moving`` parts move.  A moving part's distance depends on ``x - c`` only,
    so its blocks are the vertex blocks summed: ``-sum_l H_kl`` with vertex ``k``, and
    ``sum_kl H_kl`` with itself."""
    w = weights[rows]
    used = np.flatnonzero(w != 0)
    hessian = obstacle.proximity_hessian(near.take(used))
    _, blocks = least_distance_derivatives(mesh.vertices[pairs.cells[rows[used]]], near.barycentric[used],
                                           near.normal[used], hessian)
    blocks = blocks * w[used, None, None, None, None]
    cells = pairs.cells[rows[used]]
    H = assemble.scatter_hessian(cells, blocks, mesh.nv)
    if not n_moving:
        return H, None, None
    dim = mesh.dim
    part = near.part[used]
    with_part = -blocks.sum(axis=3)  # (r, k+1, dim, dim): vertex k's coordinates against the part's
    i = np.arange(dim)
    r_idx = np.broadcast_to(cells[:, :, None, None] * dim + i[None, None, :, None], with_part.shape)
    c_idx = np.broadcast_to(part[:, None, None, None] * dim + i[None, None, None, :], with_part.shape)
    coupling = sp.csr_matrix((with_part.ravel(), (r_idx.ravel(), c_idx.ravel())), shape=(mesh.nv * dim, n_moving * dim))
    own = blocks.sum(axis=(1, 3))[:, None, :, None, :]
    return H, coupling, assemble.scatter_hessian(part[:, None], own, n_moving)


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


def _part_rows(entries, m, n_parts, dim):
    """The sparse ``(m, n_parts dim)`` Jacobian of the rows on the positions of the parts they
    measure: ``-n`` (the distance depends on ``x - c``), from ``(row ids, proximity)`` groups."""
    return _sparse_rows([(ids, near.part[:, None], -near.normal[:, None, :]) for ids, near in entries], m,
                        n_parts * dim)


class _Pairs:
    """(feature, part) pairs of one grade, features major: row ``f * n_parts + p``."""

    def __init__(self, cells, n_parts, warm):
        self.features = cells
        self.n_parts = n_parts
        self.cells = np.repeat(cells, n_parts, axis=0)
        self.parts = np.tile(np.arange(n_parts), cells.shape[0])
        #: each pair's last barycentric answer, where minimizations start again (NaN: none yet)
        self.warm = np.full(self.cells.shape, np.nan) if warm and cells.shape[1] > 1 else None
        #: the last measurement per rim rule: (vertices, parts' positions, rows, proximity)
        self.memo: dict[bool, tuple[FloatArray, FloatArray | None, IntArray, Proximity]] = {}

    @property
    def m(self):
        return self.cells.shape[0]

    def keys(self, base):
        """One integer per pair (:func:`_feature_keys` of its sorted vertex ids and its part),
        kept with the topology: every reprojection with a contact through its bound asks."""
        if getattr(self, "_keys", None) is None or self._keys[0] != base:
            self._keys = (base, _feature_keys(np.sort(self.cells, axis=1), self.parts, self.n_parts, base))
        return self._keys[1]


class SurfaceContact(Constraint):
    """Every point of the body's boundary surface in ``selection`` (default: the whole
    boundary) outside ``obstacle``: one one-sided row per (vertex, edge or face of the
    surface, part of the obstacle), the feature's least signed distance (a length) ``>= 0``
    (see the module docstring).

    ``moving``: :class:`~shapeopt.dofs.Unknowns` ``(n_parts, dim)``, the positions of the
    obstacle's parts when they move with the solve (movable beads); the obstacle then gives
    its geometry with the parts at given positions, ``obstacle.placed(positions)``, and each
    part's distance depends on ``x - position`` alone, so a row's gradient on its part is
    ``-n``."""

    onesided = True

    def __init__(self, obstacle: Obstacle, selection: Selection | None = None, moving: Unknowns | None = None) -> None:
        from ..dofs import Unknowns

        if not isinstance(obstacle, Obstacle):
            raise ParameterError(f"SurfaceContact needs a shapeopt.geometry.Obstacle, got {obstacle!r}")
        if moving is not None:
            if not isinstance(moving, Unknowns) or moving.values.ndim != 2 or moving.values.shape[0] != obstacle.n_parts:
                raise ParameterError(f"SurfaceContact moving must be shapeopt Unknowns of shape (n_parts, dim) = "
                                     f"({obstacle.n_parts}, dim): one position per part of {obstacle!r}")
            if not callable(getattr(obstacle, "placed", None)):
                raise ParameterError(f"{obstacle!r} cannot move with the solve: an obstacle held with moving parts "
                                     f"gives its geometry at given part positions, obstacle.placed(positions)")
        self.obstacle = obstacle
        self.selection = selection
        self.moving = moving

    @property
    def contact_distance(self) -> float | None:  # type: ignore[override]
        """:data:`CONTACT_DISTANCE` of the obstacle's scale (or of a unit length); None for a
        flat obstacle (a plane), against which a face's least distance is a vertex's, linear in
        the positions, so the barrier's own contacts are near enough.  A flat face
        tilting on a curved obstacle digs in to second order by ``R theta^2 / 2``, so the
        nearer the faces are to their contacts when the active set takes over, the shorter
        its steps and the truer their linearization.  From a barrier's contacts at a thousandth
        of R_b the active set crawled at 13,000 tetrahedra (a face held at its contact, its
        neighbour at the same contact released and dug in by each step); the whole solve,
        default mesh / 12,898 / 38,664 tetrahedra: at 1e-4 56 / 52 / 274 Newton iterations,
        at 1e-5 68 / 67 / 69, at 1e-6 83 / 74 / 90."""
        if self.flat:
            return None
        return CONTACT_DISTANCE * (self.obstacle.scale or 1.0)

    @property
    def flat(self) -> bool:
        """Whether the obstacle is flat (a plane): a face's least distance is then its lowest
        vertex's, linear in the positions."""
        radius = self.obstacle.curvature_radius
        return radius is not None and bool(np.isinf(radius))

    def faces(self, mesh: Mesh) -> IntArray:
        """The boundary faces held, as vertex-id rows ``(m, dim)``."""
        return _boundary_features(mesh, self.selection, [mesh.dim - 1])[0]

    def _features(self, mesh):
        """The (feature, part) pairs of each grade of the boundary, kept for the mesh's
        topology (the copies a solve makes share it)."""
        key = (id(mesh.cells(mesh.max_grade)), self.obstacle.n_parts)
        if getattr(self, "_features_key", None) != key:
            warm = self.obstacle.convex and not self.obstacle.exact
            self._features_cache = [_Pairs(cells, self.obstacle.n_parts, warm)
                                    for cells in _boundary_features(mesh, self.selection, range(mesh.dim))]
            self._features_key = key
        return self._features_cache

    def _positions(self, state):
        return None if self.moving is None else state[self.moving]

    def obstacle_at(self, state: State) -> Obstacle:
        """The obstacle where ``state`` has it (its parts at their positions there, when they move)."""
        positions = self._positions(state)
        return self.obstacle if positions is None else self.obstacle.placed(positions)  # type: ignore[attr-defined]

    def _moves(self, layout):
        return self.moving is not None and self.moving in layout

    def measure(self, state: State, pairs: _Pairs, rim: bool) -> tuple[IntArray, Proximity]:
        """``(live rows, proximity)`` of ``pairs`` at ``state`` (:func:`_measure_pairs`)."""
        return _measure_pairs(self.obstacle_at(state), state.mesh, pairs, rim, self._positions(state))

    def jacobian(self, state: State, layout: DofLayout, entries: list, m: int) -> sp.spmatrix:
        """The ``(m, layout.n)`` Jacobian of rows given as ``(row ids, cells, proximity)`` groups."""
        mesh = state.mesh
        blocks: list[tuple[Any, Any]] = []
        if layout.vertex_block is not None:
            blocks.append((layout.vertex_block, _sparse_rows([(ids, cells, _gradients(near)) for ids, cells, near in entries],
                                                             m, mesh.nv * mesh.dim)))
        if self._moves(layout):
            blocks.append((self.moving, _part_rows([(ids, near) for ids, _, near in entries], m, self.obstacle.n_parts,
                                                   mesh.dim)))
        return layout.place_columns(blocks, m)

    def hessian(self, state: State, layout: DofLayout, pairs: _Pairs, rows: IntArray, near: Proximity,
                weights: FloatArray) -> list:
        """The ``place_hessian`` parts of ``sum weights * Hessian`` over ``pairs``' live rows."""
        vertices = layout.vertex_block
        moves = self._moves(layout)
        H, coupling, own = _curvature(self.obstacle_at(state), state.mesh, pairs, rows, near, weights,
                                      self.obstacle.n_parts if moves else 0)
        parts: list[Any] = []
        if vertices is not None:
            parts.append(((vertices, vertices), H))
        if moves:
            parts.append(((self.moving, self.moving), own))
            if vertices is not None:
                parts.append(((vertices, self.moving), coupling))
        return parts

    def rows(self, state: State, layout: DofLayout) -> ConstraintRows:
        residuals, entries, start = [], [], 0
        for pairs in self._features(state.mesh):
            rows, near = self.measure(state, pairs, rim=True)
            residuals.append(_residual(pairs, rows, near))
            entries.append((start + rows, pairs.cells[rows], near))
            start += pairs.m
        residual = np.concatenate(residuals)
        return ConstraintRows.of(self, residual, self.jacobian(state, layout, entries, start), onesided=True)

    def snappable(self, near: BoolArray) -> BoolArray:
        """The rows ``near`` their bound that are contacts of their own: a face near the
        obstacle, not its edges and vertices, and an edge near it, not its vertices (against
        the same part).  A face touching at an interior point has its edges and vertices within
        a narrow barrier's reach too, only farther: moved onto their bounds with it, they would
        ask a flat face to touch a curved obstacle at several points, which only a face
        squeezed to a point does.  Moving the vertices alone (as this once did) left the faces
        that touch off their bounds, and the active set's first directions pushed them in and
        were cut to 1e-5 of their length (the 20-bead nested level 2 crawled to its cap; with
        the faces moved it converges).  The active set, not the barrier's distances, then tells
        which edges and vertices touch as well."""
        pairs = self._features_cache
        n_parts = self.obstacle.n_parts
        starts = np.cumsum([0] + [p.m for p in pairs])
        base = int(pairs[0].cells.max(initial=0)) + 1  # above every vertex id on the surface
        out = near.copy()
        for high in range(1, len(pairs)):
            rows = np.flatnonzero(near[starts[high]:starts[high + 1]])
            if rows.size == 0:
                continue
            cells, part = pairs[high].cells[rows], pairs[high].parts[rows]
            for low in range(high):
                sub = np.sort(cells[:, _sub_features(cells.shape[1], low + 1)], axis=2)  # (r, n_sub, low + 1)
                keys = _feature_keys(sub, part[:, None], n_parts, base)
                out[starts[low]:starts[low + 1]] &= ~np.isin(pairs[low].keys(base), keys.ravel())
        return out

    def has_curvature(self, layout: DofLayout) -> bool:
        return (layout.vertex_block is not None or self._moves(layout)) and self.obstacle.has_distance_hessian

    def curvature(self, state: State, layout: DofLayout, weights: FloatArray) -> sp.spmatrix | None:
        """``sum_rows weights * Hessian(the feature's least signed distance)`` over the vertices
        (and the moving parts; a void row has none: its contact is a lower feature's)."""
        if not self.has_curvature(layout):
            return None
        parts, start = [], 0
        for pairs in self._features(state.mesh):
            rows, near = self.measure(state, pairs, rim=True)
            parts += self.hessian(state, layout, pairs, rows, near, weights[start:start + pairs.m])
            start += pairs.m
        return layout.place_hessian(parts)

    def penetration(self, state: State) -> FloatArray:
        """How deep each row's feature reaches into the obstacle (0 where it stays out, and for
        a void row), bounded from above where the obstacle certifies its distances."""
        return np.concatenate([_penetration(pairs, *self.measure(state, pairs, rim=True))
                               for pairs in self._features(state.mesh)])

    def through(self, state: State) -> BoolArray:
        depth = self.obstacle.tunnel_depth
        if depth is None:
            return super().through(state)
        return self.penetration(state) > depth

    def barrier(self, gap: float, stiffness: float) -> Term:
        """The barrier over the faces' least distances (continuous while contacts slide
        between features), refusing a step whose path carries a face through the obstacle.
        Its range is ``gap`` times the obstacle's scale, as a bead's own level-set rows
        measure in its radius: a range of a tenth of a unit length (a bead's level-set rows
        reach a twentieth of its radius, 0.035 for the paper's beads) made the first barrier
        of the last continuation step to a swelling ratio of 9.9 stall on the elements
        squeezed against the beads."""
        from .barrier import RowBarrier

        return RowBarrier(_FaceDistances(self), gap * (self.obstacle.scale or 1.0), stiffness)

    def held_obstacle(self, state: State) -> Measured:
        return Measured(self.obstacle_at(state), None, str(self), "surface", self.selection)

    def __str__(self) -> str:
        where = "the boundary surface" if self.selection is None else f"the boundary surface of {self.selection!r}"
        moving = " (moving with the solve)" if self.moving is not None else ""
        return f"surface contact: {where} outside {self.obstacle!r}{moving}"


class _FaceDistances(Constraint):
    """The faces of a :class:`SurfaceContact` alone, each (face, part) a row: the barrier's
    rows (the faces overlap on their edges and vertices, so these rows are redundant where
    a contact sits on a vertex, which a barrier does not mind).  Against a flat obstacle the
    vertices instead, whose distances are the faces' least ones without their kinks."""

    onesided = True

    def __init__(self, contact: SurfaceContact) -> None:
        self.contact = contact

    def _pairs(self, mesh):
        features = self.contact._features(mesh)
        # against a flat obstacle a face's least distance is its lowest vertex's: the
        # vertices' distances hold the same surface, smoothly, where the faces' minimum has a
        # kink wherever a face lies flat on it
        return features[0] if self.contact.flat else features[-1]

    def rows(self, state: State, layout: DofLayout) -> ConstraintRows:
        pairs = self._pairs(state.mesh)
        rows, near = self.contact.measure(state, pairs, rim=False)
        jacobian = self.contact.jacobian(state, layout, [(rows, pairs.cells[rows], near)], pairs.m)
        return ConstraintRows.of(self, _residual(pairs, rows, near), jacobian, onesided=True)

    def has_curvature(self, layout: DofLayout) -> bool:
        return self.contact.has_curvature(layout)

    def curvature(self, state: State, layout: DofLayout, weights: FloatArray) -> sp.spmatrix | None:
        if not self.has_curvature(layout):
            return None
        pairs = self._pairs(state.mesh)
        rows, near = self.contact.measure(state, pairs, rim=False)
        return layout.place_hessian(self.contact.hessian(state, layout, pairs, rows, near, weights))

    def penetration(self, state: State) -> FloatArray:
        pairs = self._pairs(state.mesh)
        return _penetration(pairs, *self.contact.measure(state, pairs, rim=False))

    def through(self, state: State) -> BoolArray:
        depth = self.contact.obstacle.tunnel_depth
        if depth is None:
            return np.zeros(self._pairs(state.mesh).m, dtype=bool)
        return self.penetration(state) > depth

    def __str__(self) -> str:
        return f"the faces of {self.contact}"
