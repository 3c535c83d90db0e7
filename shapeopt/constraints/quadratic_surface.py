"""The curved boundary of quadratic tetrahedra held outside spheres, on the whole surface.

A body of quadratic tetrahedra (:mod:`shapeopt.mesh.quadratic`) is bounded by curved
triangles.  Held at its nodes only, a curved face bulges into a bead between them; held by
the flat triangles through its nodes (the refined mesh's boundary, what
:class:`~shapeopt.constraints.SurfaceContact` would hold), its nodes stand off a bead by the
chord error of those triangles and its curved faces still bulge into it.  Both were measured
on the study's default case (docs/speed-accuracy.md).  :class:`QuadraticSurfaceContact` holds
the curved surface itself.

Its rows are, as :class:`~shapeopt.constraints.SurfaceContact`'s, the surface's features
against each sphere: every corner node, and every curved edge and face whose nearest point to
the sphere lies inside it, not on its rim (:mod:`shapeopt.geometry.quadratic_distance`); a
minimum on the rim is the lower feature's, and the row is void.  So a contact is one row.  The
barrier that finds the contacts sums over the faces alone, each face's least distance over
the closed face (its interior, its edges, its corners: continuous as contacts slide).

A step is refused when, at the sampled points of its straight path
(:attr:`QuadraticSurfaceContact.PATH_POINTS`), a face reaches deeper into a sphere than its
ends and a sliding contact's sagitta explain (:meth:`QuadraticSurfaceContact.step_reason`):
the curved faces' path is sampled, not swept as the flat faces' is
(:mod:`shapeopt.geometry.sweep`), so a step that carries a face through a bead between the
samples is not caught.

Experimental: its rows, Jacobian, curvature and barrier keep the constraint contract, but a
face's least distance over the closed face is only piecewise smooth (attained at a corner or
on an edge, it does not see the face's interior bulging towards the sphere as the edge nodes
move), and Newton's barrier phases stall on it: measured in docs/speed-accuracy.md
("Quadratic elements").  The study does not use it yet.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Callable

import numpy as np
import scipy.sparse as sp

from .._typing import BoolArray, FloatArray, IntArray
from ..errors import ParameterError
from ..functionals import assemble
from ..geometry.quadratic_distance import feature_derivatives, feature_distances
from ..mesh.quadratic import QuadraticTetrahedra, quadratic_boundary
from .base import Constraint
from .rows import VOID, ConstraintRows

if TYPE_CHECKING:
    from ..dofs import DofLayout, State
    from ..terms import Term

__all__ = ["QuadraticSurfaceContact"]

#: pairs farther than this (times the radius) from a sphere are void without being measured
REACH = 0.15
#: how near the barrier brings the contacts before the active set holds them (times the radius)
CONTACT_DISTANCE = 1e-5
#: states whose measurements are kept (a step's path is asked for at its ends and three
#: points, by the barrier and by the constraint)
MEMO = 8
#: a face's sub-features as (kind, node positions within the face)
_FACE_PARTS = ((2, (0, 1, 2, 3, 4, 5)), (1, (0, 1, 3)), (1, (1, 2, 4)), (1, (0, 2, 5)), (0, (0,)), (0, (1,)), (0, (2,)))


_FEATURES = ((0, (0,)), (1, (0, 1, 2)), (2, (0, 1, 2, 3, 4, 5)))


class _Measured:
    """Live pairs: row ids, node ids, spheres, distances and minimisers, and per pair the
    feature that attains the distance, ``specs[which]`` = (kind, its nodes' positions in
    ``cells``)."""

    def __init__(self, specs, which, rows, cells, parts, distance, xi):
        self.specs, self.which = specs, which
        self.rows, self.cells, self.parts, self.distance, self.xi = rows, cells, parts, distance, xi


def _vertex_columns(layout, J, m):
    """``J`` (over the vertices) placed in the layout's columns (none without vertex unknowns)."""
    vertices = layout.vertex_block
    return layout.place_columns([] if vertices is None else [(vertices, J)], m)


def _vertex_hessian(layout, H):
    vertices = layout.vertex_block
    return layout.place_hessian([] if vertices is None else [((vertices, vertices), H)])


class QuadraticSurfaceContact(Constraint):
    """Every point of the curved boundary of ``elements`` outside every sphere ``(centers,
    radius)``: one one-sided row per (corner, edge or face, sphere), the feature's least
    distance to the sphere ``>= 0`` (see the module docstring).

    Parameters
    ----------
    elements : QuadraticTetrahedra
    centers : array ``(p, 3)``
    radius : float
    """

    onesided = True
    #: interior points of a step where its path is checked
    PATH_POINTS: tuple[float, ...] = (0.25, 0.5, 0.75)

    def __init__(self, elements: QuadraticTetrahedra, centers: Any, radius: float) -> None:
        if not isinstance(elements, QuadraticTetrahedra):
            raise ParameterError(f"QuadraticSurfaceContact needs QuadraticTetrahedra, got {type(elements).__name__}")
        C = np.atleast_2d(np.asarray(centers, dtype=float))
        if C.ndim != 2 or C.shape[1] != 3 or not np.all(np.isfinite(C)):
            raise ParameterError(f"sphere centres must be finite points (p, 3), got an array of shape {C.shape}")
        if not (np.isfinite(radius) and radius > 0):
            raise ParameterError(f"the spheres' radius must be a finite number > 0, got {radius!r}")
        self.elements = elements
        self.centers = C
        self.radius = float(radius)
        corners, edges, faces = quadratic_boundary(elements)
        self.features: tuple[IntArray, ...] = (corners[:, None], edges, faces)
        # each face's edges (as rows of ``edges``, and whether stored the other way round) and corners
        self._corner_row = np.full(int(elements.nv), -1)
        self._corner_row[corners] = np.arange(corners.size)
        self._face_corners = self._corner_row[faces[:, :3]]
        stored = {(int(a), int(b)): i for i, (a, b) in enumerate(edges[:, :2])}
        local = ((0, 1), (1, 2), (0, 2))
        self._face_edges = np.empty((faces.shape[0], 3), dtype=np.int64)
        self._face_edge_flipped = np.zeros((faces.shape[0], 3), dtype=bool)
        for e, (a, b) in enumerate(local):
            for row, (u, v) in enumerate(faces[:, [a, b]]):
                key = (int(u), int(v))
                flipped = key not in stored
                self._face_edges[row, e] = stored[(int(v), int(u))] if flipped else stored[key]
                self._face_edge_flipped[row, e] = flipped
        self._memo: list[tuple[FloatArray, list]] = []
        self._last: list | None = None

    @property
    def n_parts(self) -> int:
        return int(self.centers.shape[0])

    @property
    def contact_distance(self) -> float:  # type: ignore[override]
        return CONTACT_DISTANCE * self.radius

    @property
    def m(self) -> int:
        return sum(f.shape[0] for f in self.features) * self.n_parts

    def _offsets(self):
        sizes = [f.shape[0] * self.n_parts for f in self.features]
        return np.concatenate([[0], np.cumsum(sizes)])

    def _candidates(self, X):
        """``(feature, part)`` pairs of features ``X (n, nn, 3)`` near enough to be measured."""
        d = np.linalg.norm(X[:, :, None, :] - self.centers[None, None], axis=3).min(axis=1) - self.radius
        spread = np.linalg.norm(X - X[:, :1], axis=2).max(axis=1)  # a curved feature stays within ~2x of it
        return np.nonzero(d - 2.0 * spread[:, None] < REACH * self.radius)

    def _evaluate(self, vertices):
        """Per kind, the distance ``(n_k, p)`` of every feature to every sphere within reach
        (``inf`` elsewhere, and for an edge or face whose minimum lies on its rim) and its
        minimiser ``(n_k, p, k)``; kept for the last ``vertices`` (a solve asks for the same
        state several times)."""
        for kept, result in self._memo:
            if np.array_equal(kept, vertices):
                return result
        out = []
        for kind, cells in enumerate(self.features):
            D = np.full((cells.shape[0], self.n_parts), np.inf)
            XI = np.zeros((cells.shape[0], self.n_parts, kind))
            f, part = self._candidates(vertices[cells])
            start = None if self._last is None else self._last[kind][1][f, part]
            d, xi, inside = feature_distances(kind, vertices[cells[f]], self.centers[part], np.full(f.size, self.radius),
                                              start=start)
            D[f[inside], part[inside]] = d[inside]
            XI[f, part] = xi
            out.append((D, XI))
        self._memo = [(vertices.copy(), out)] + self._memo[:MEMO - 1]
        self._last = out  # the next state's minimisations start from these minimisers
        return out

    def measure(self, vertices: FloatArray) -> list[_Measured]:
        """The live feature rows at ``vertices``: minimum off the rim, within reach."""
        out, offsets = [], self._offsets()
        for kind, ((D, XI), cells) in enumerate(zip(self._evaluate(vertices), self.features)):
            f, part = np.nonzero(D < REACH * self.radius)
            out.append(_Measured(_FEATURES, np.full(f.size, kind), offsets[kind] + f * self.n_parts + part, cells[f],
                                 part, D[f, part], XI[f, part]))
        return out

    def face_minima(self, vertices: FloatArray) -> _Measured:
        """Each (face, sphere) pair's least distance over the closed face (its interior, its
        edges, its corners) within reach, with the feature that attains it
        (:data:`_FACE_PARTS`)."""
        (D0, _), (D1, XI1), (D2, XI2) = self._evaluate(vertices)
        edges, corners = self._face_edges, self._face_corners
        p = self.n_parts
        candidates = np.stack([D2, D1[edges[:, 0]], D1[edges[:, 1]], D1[edges[:, 2]],
                               D0[corners[:, 0]], D0[corners[:, 1]], D0[corners[:, 2]]])  # (7, F, p)
        which = np.argmin(candidates, axis=0)
        best = np.take_along_axis(candidates, which[None], axis=0)[0]
        f, part = np.nonzero(best < REACH * self.radius)
        which = which[f, part]
        xi = np.zeros((f.size, 2))
        xi[which == 0] = XI2[f[which == 0], part[which == 0]]
        for e in range(3):
            on = which == 1 + e
            s_edge = XI1[edges[f[on], e], part[on], 0]
            xi[on, 0] = np.where(self._face_edge_flipped[f[on], e], 1.0 - s_edge, s_edge)
        return _Measured(_FACE_PARTS, which, f * p + part, self.features[2][f], part, best[f, part], xi)

    def _row_matrices(self, vertices, measured, m, weights=None):
        """The Jacobian ``(m, 3 nv)`` of measured rows, or with ``weights`` their weighted
        Hessian sum ``(3 nv, 3 nv)``."""
        nv = vertices.shape[0]
        rows, cols, data, hessians = [], [], [], []
        for group in measured:
            for index in np.unique(group.which):
                kind, local = group.specs[index]
                sel = np.flatnonzero(group.which == index)
                if weights is not None:
                    sel = sel[weights[group.rows[sel]] != 0]
                if sel.size == 0:
                    continue
                cells = group.cells[sel][:, list(local)]
                g, H = feature_derivatives(kind, vertices[cells], self.centers[group.parts[sel]], group.xi[sel, :kind])
                if weights is None:
                    rows.append(np.repeat(group.rows[sel], cells.shape[1] * 3))
                    cols.append((cells[:, :, None] * 3 + np.arange(3)).ravel())
                    data.append(g.ravel())
                else:
                    w = weights[group.rows[sel]]
                    hessians.append(assemble.scatter_hessian(cells, H * w[:, None, None, None, None], nv))
        if weights is not None:
            return sum(hessians[1:], hessians[0]) if hessians else sp.csr_matrix((3 * nv, 3 * nv))
        if not rows:
            return sp.csr_matrix((m, 3 * nv))
        return sp.csr_matrix((np.concatenate(data), (np.concatenate(rows), np.concatenate(cols))), shape=(m, 3 * nv))

    # -- the protocol ------------------------------------------------------------------------
    def _residual(self, measured, m):
        residual = np.full(m, VOID)
        for group in measured:
            residual[group.rows] = group.distance
        return residual

    def rows(self, state: State, layout: DofLayout) -> ConstraintRows:
        vertices = state.mesh.vertices
        measured = self.measure(vertices)
        J = self._row_matrices(vertices, measured, self.m)
        return ConstraintRows.of(self, self._residual(measured, self.m), _vertex_columns(layout, J, self.m), onesided=True)

    def has_curvature(self, layout: DofLayout) -> bool:
        return layout.vertex_block is not None

    def curvature(self, state: State, layout: DofLayout, weights: FloatArray) -> sp.spmatrix | None:
        vertices = state.mesh.vertices
        return _vertex_hessian(layout, self._row_matrices(vertices, self.measure(vertices), self.m, weights))

    def penetration(self, state: State) -> FloatArray:
        return np.maximum(-self._residual(self.measure(state.mesh.vertices), self.m), 0.0)

    def through(self, state: State) -> BoolArray:
        return self.penetration(state) > 0.5 * self.radius

    def snappable(self, near: BoolArray) -> BoolArray:
        """The near rows that are contacts of their own: a face near a sphere, not its edges
        and corners; an edge, not its corners (as :meth:`SurfaceContact.snappable
        <shapeopt.constraints.SurfaceContact.snappable>` says why)."""
        out = near.copy()
        offsets = self._offsets()
        p = self.n_parts
        edge_corners = self._corner_row[self.features[1][:, :2]]
        for kind, lower in ((2, ((0, self._face_corners), (1, self._face_edges))), (1, ((0, edge_corners),))):
            block = np.flatnonzero(near[offsets[kind]:offsets[kind + 1]])
            if block.size == 0:
                continue
            feature, part = block // p, block % p
            for low, rows in lower:
                out[offsets[low] + rows[feature] * p + part[:, None]] = False
        return out

    def step_reason(self, path: Callable[[float], State]) -> str | None:
        """Why the straight step ``path`` is refused (None: it is not): a face reaching deeper
        into a sphere at one of :attr:`PATH_POINTS` than its ends explain — the deeper end,
        plus the sagitta ``L^2 / (8 R)`` of a contact sliding along the sphere over the
        step's longest path ``L`` (a curved face's point moves at most 5/3 of its farthest
        node: the bound of the quadratic shape functions), plus the flat faces' margin
        (:data:`~shapeopt.geometry.sweep.CROSSING_MARGIN` of the radius)."""
        from ..geometry.sweep import CROSSING_MARGIN

        start, end = path(0.0).mesh.vertices, path(1.0).mesh.vertices
        ends = [self.face_minima(x) for x in (start, end)]
        travel = 5.0 / 3.0 * float(np.linalg.norm(end - start, axis=1).max(initial=0.0))
        deepest = max(float((-e.distance).max(initial=0.0)) for e in ends)
        allowed = max(deepest, 0.0) + travel**2 / (8.0 * self.radius) + CROSSING_MARGIN * self.radius
        for t in self.PATH_POINTS:
            depth = float((-self.face_minima(path(t).mesh.vertices).distance).max(initial=0.0))
            if depth > allowed:
                return (f"the step would carry a curved face {depth:.3g} deep into a sphere at {t:g} of its length, "
                        f"where its ends allow {allowed:.3g}")
        return None

    def barrier(self, gap: float, stiffness: float) -> Term:
        """The barrier over the faces' least distances over the closed faces (continuous while
        contacts slide between features); its range is ``gap`` times the radius."""
        from .barrier import RowBarrier

        return RowBarrier(_QuadraticFaceDistances(self), gap * self.radius, stiffness)

    def __str__(self) -> str:
        return f"the curved surface of {self.elements.n} quadratic tetrahedra outside {self.n_parts} sphere(s) of radius {self.radius:g}"


class _QuadraticFaceDistances(Constraint):
    """The faces of a :class:`QuadraticSurfaceContact` alone, each (face, sphere) a row: its
    least distance over the closed face (the barrier's rows)."""

    onesided = True

    def __init__(self, contact: QuadraticSurfaceContact) -> None:
        self.contact = contact

    @property
    def m(self) -> int:
        return self.contact.features[2].shape[0] * self.contact.n_parts

    def rows(self, state: State, layout: DofLayout) -> ConstraintRows:
        vertices = state.mesh.vertices
        measured = self.contact.face_minima(vertices)
        J = self.contact._row_matrices(vertices, [measured], self.m)
        residual = np.full(self.m, VOID)
        residual[measured.rows] = measured.distance
        return ConstraintRows.of(self, residual, _vertex_columns(layout, J, self.m), onesided=True)

    def has_curvature(self, layout: DofLayout) -> bool:
        return layout.vertex_block is not None

    def curvature(self, state: State, layout: DofLayout, weights: FloatArray) -> sp.spmatrix | None:
        vertices = state.mesh.vertices
        return _vertex_hessian(layout, self.contact._row_matrices(vertices, [self.contact.face_minima(vertices)], self.m,
                                                                  weights))

    def penetration(self, state: State) -> FloatArray:
        measured = self.contact.face_minima(state.mesh.vertices)
        out = np.zeros(self.m)
        out[measured.rows] = np.maximum(-measured.distance, 0.0)
        return out

    def through(self, state: State) -> BoolArray:
        return self.penetration(state) > 0.5 * self.contact.radius

    def step_reason(self, path: Callable[[float], State]) -> str | None:
        return self.contact.step_reason(path)

    def __str__(self) -> str:
        return f"the faces of {self.contact}"
