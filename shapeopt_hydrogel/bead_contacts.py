"""Hard beads as one smooth constraint per bead: every (vertex, bead) pair is a row.

The union of the beads as one level set, ``min_b |x - c_b|^2 / R^2 - 1``, has a crease
where neighbouring beads overlap (the paper's packings do): a vertex pressed into the crease
sees its constraint's gradient jump, reprojection fails there and fixed-step descent stalls.
Here each bead keeps its own level set ``f_b(x) = |x - c_b|^2 / R^2 - 1 >= 0`` on every
vertex of the selection, so a vertex in a crease simply has two active rows and the active
set projects onto their intersection.  Everything is vectorized over the pairs (a
``(n_vertices, n_beads)`` grid); the barrier energy that stands in for the contacts while
Newton finds them, the curvature of the rows and the tunnel test (a step whose path dips
deeper into a bead than ``R (1 - 1/sqrt 2)`` went through it) come with it.

Beads may also move: given the centres as :class:`~shapeopt.dofs.Unknowns`, every row and
its derivatives couple the vertex and its bead (``f_b`` depends on ``x_v - c_b`` only), so
one Newton solve moves the gel and the beads together; :class:`BeadSpacing` keeps movable
beads from pressing into each other further than they start, and a
:class:`~shapeopt.terms.Tether` holds each near its place (a finite confinement).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Callable

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray

from shapeopt.constraints import Constraint, ConstraintRows
from shapeopt.constraints.crossing import crossing_reason
from shapeopt.dofs import Unknowns
from shapeopt.errors import ParameterError
from shapeopt.functionals import assemble
from shapeopt.functionals.barrier import barrier_terms
from shapeopt.functionals.base import psd_blocks
from shapeopt.geometry.check import Measured
from shapeopt.terms import Term

if TYPE_CHECKING:
    from shapeopt.dofs import DofBlock, DofLayout, State
    from shapeopt.mesh import Mesh
    from shapeopt.selection import Selection

__all__ = ["BeadContacts", "BeadBarrier", "BeadSpacing"]

#: a chord across a quarter turn of a unit circle dips this deep below the arc
_QUARTER_TURN_SAGITTA = 1.0 - np.sqrt(0.5)


class BeadContacts(Constraint):
    """Every vertex of ``selection`` outside every bead: one one-sided row per (vertex, bead).

    Parameters
    ----------
    centers : array_like (n_beads, dim), or Unknowns
        Fixed centres, or movable ones: :class:`~shapeopt.dofs.Unknowns` of shape
        ``(n_beads, dim)`` registered with the problem (``problem.add_unknowns``).
    radius : float
        The beads' common radius.
    selection : shapeopt.Selection, optional
        The vertices that may touch (the gel's boundary); default every vertex.

    Notes
    -----
    Rows are vertex-major: row ``v * n_beads + b`` is ``|x_v - c_b|^2 / R^2 - 1``.
    """

    onesided = True

    def __init__(self, centers: ArrayLike | Unknowns, radius: float, selection: Selection | None = None) -> None:
        self.unknowns: Unknowns | None = centers if isinstance(centers, Unknowns) else None
        C = np.array(self.unknowns.values if self.unknowns is not None else centers, dtype=float)
        if C.ndim == 1 and self.unknowns is None:
            C = C[None, :]
        if C.ndim != 2 or C.shape[0] == 0 or not np.all(np.isfinite(C)):
            raise ParameterError(f"BeadContacts centers must be a finite (n_beads, dim) array, got shape {C.shape}")
        radius = float(radius)
        if not (np.isfinite(radius) and radius > 0):
            raise ParameterError(f"BeadContacts radius must be a finite number > 0, got {radius!r}")
        self._centers = C
        self.radius = radius
        self.selection = selection

    @property
    def centers(self) -> NDArray[np.float64]:
        """The centres (the accepted values of movable ones)."""
        return self.unknowns.values if self.unknowns is not None else self._centers

    @property
    def movable(self) -> bool:
        return self.unknowns is not None

    def centers_at(self, state: State) -> NDArray[np.float64]:
        """The centres at ``state`` (a trial point moves movable beads too)."""
        return state[self.unknowns] if self.unknowns is not None else self._centers

    def _moves_beads(self, layout):
        return self.unknowns is not None and self.unknowns in layout

    @property
    def n_beads(self) -> int:
        return self.centers.shape[0]

    @property
    def tunnel_depth(self) -> float:
        """Depth past which a straight step went through a bead, not round it."""
        return _QUARTER_TURN_SAGITTA * self.radius

    def vertex_ids(self, mesh: Mesh) -> NDArray[np.int64]:
        return np.arange(mesh.nv) if self.selection is None else self.selection.ids(0)

    def offsets(self, mesh: Mesh, centers: NDArray[np.float64] | None = None) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
        """``(ids, u)``: the vertices and ``u = (x_v - c_b) / R``, shape ``(n, n_beads, dim)``
        (``centers`` default: the accepted ones)."""
        ids = self.vertex_ids(mesh)
        C = self.centers if centers is None else centers
        u = (mesh.vertices[ids][:, None, :] - C[None, :, :]) / self.radius
        return ids, u

    def _bead_jacobian(self, u):
        """``d f / d c``: row ``(v, b)`` is ``-2 u_vb / R`` on bead ``b``'s coordinates."""
        n, nb, dim = u.shape
        beads = np.tile(np.arange(nb), n)[:, None]
        grads = (-2.0 / self.radius) * u.reshape(n * nb, 1, dim)
        return assemble.element_jacobian(beads, grads, nb * dim)

    # -- the constraint protocol --------------------------------------------------------------
    def rows(self, state: State, layout: DofLayout) -> ConstraintRows:
        mesh = state.mesh
        ids, u = self.offsets(mesh, self.centers_at(state))
        n, nb, dim = u.shape
        residual = np.einsum("vbi,vbi->vb", u, u).ravel() - 1.0
        parts: list[Any] = []  # blocks: the vertex block and the (checked) bead unknowns
        if layout.vertex_block is not None:
            cells = np.repeat(ids, nb)[:, None]
            grads = (2.0 / self.radius) * u.reshape(n * nb, 1, dim)
            parts.append((layout.vertex_block, assemble.element_jacobian(cells, grads, mesh.nv * dim)))
        if self._moves_beads(layout):
            parts.append((self.unknowns, self._bead_jacobian(u)))
        return ConstraintRows.of(self, residual, layout.place_columns(parts, residual.shape[0]), onesided=True)

    def curvature(self, state: State, layout: DofLayout, weights: NDArray[np.float64]) -> sp.spmatrix | None:
        """Row ``(v, b)``'s Hessian is ``(2 / R^2) [[I, -I], [-I, I]]`` on ``(x_v, c_b)``: the
        weighted sum is diagonal in the vertices, diagonal in the beads, and couples each
        vertex with each bead by ``-(2 w_vb / R^2) I``."""
        mesh = state.mesh
        dim = mesh.dim
        ids = self.vertex_ids(mesh)
        w = weights.reshape(ids.shape[0], self.n_beads) * (2.0 / self.radius**2)
        parts: list[Any] = []  # blocks: the vertex block and the (checked) bead unknowns
        if layout.vertex_block is not None:
            per_vertex = np.zeros(mesh.nv)
            per_vertex[ids] = w.sum(axis=1)
            parts.append(((layout.vertex_block, layout.vertex_block),
                          sp.diags(np.repeat(per_vertex, dim), format="csr")))
        if self._moves_beads(layout):
            parts.append(((self.unknowns, self.unknowns), sp.diags(np.repeat(w.sum(axis=0), dim), format="csr")))
            if layout.vertex_block is not None:
                parts.append(((layout.vertex_block, self.unknowns), _pair_coupling(ids, w, mesh.nv, dim)))
        return layout.place_hessian(parts)

    def barrier(self, gap: float, stiffness: float) -> Term:
        return BeadBarrier(self, gap, stiffness)

    def penetration(self, state: State) -> NDArray[np.float64]:
        _, u = self.offsets(state.mesh, self.centers_at(state))
        return np.maximum((1.0 - np.sqrt(np.einsum("vbi,vbi->vb", u, u))) * self.radius, 0.0).ravel()

    def through(self, state: State) -> NDArray[np.bool_]:
        return self.penetration(state) > self.tunnel_depth

    def held_obstacle(self, state: State) -> Measured:
        """The beads where ``state`` has them, held at the selected vertices."""
        from .obstacles import Beads  # the obstacles build on the contacts: imported where used

        return Measured(Beads(self.centers_at(state), self.radius), None, str(self), "vertices", self.selection)

    def __str__(self) -> str:
        where = "every vertex" if self.selection is None else repr(self.selection)
        kind = "movable " if self.movable else ""
        return f"bead contacts: {self.n_beads} {kind}beads of radius {self.radius:g}, {where} outside each"


def _pair_coupling(ids, w, nv, dim):
    """Sparse ``(nv dim, n_beads dim)``: ``-w_vb I`` between vertex ``ids[v]`` and bead ``b``."""
    n, nb = w.shape
    v = np.repeat(ids, nb * dim)
    b = np.tile(np.repeat(np.arange(nb), dim), n)
    j = np.tile(np.arange(dim), n * nb)
    return sp.csr_matrix((-np.repeat(w.ravel(), dim), (v * dim + j, b * dim + j)), shape=(nv * dim, nb * dim))


class BeadBarrier(Term):
    """``stiffness * sum_{v,b} B(f_b(x_v) / gap)`` (the clamped log barrier of
    :mod:`shapeopt.functionals.barrier`) for a :class:`BeadContacts`: zero where a vertex is
    farther than ``gap`` (in level-set units) from a bead, infinite at its surface; it also
    refuses a step whose straight path carries a vertex through a bead."""

    #: interior points of a step where the path is checked
    PATH_POINTS: tuple[float, ...] = (0.25, 0.5, 0.75)

    def __init__(self, contacts: BeadContacts, gap: float, stiffness: float) -> None:
        for name, value in (("gap", gap), ("stiffness", stiffness)):
            if not (np.isfinite(value) and value > 0):
                raise ParameterError(f"BeadBarrier {name} must be a finite number > 0, got {value!r}")
        self.contacts = contacts
        self.gap = float(gap)
        self.stiffness = float(stiffness)

    def _near(self, state):
        """The pairs within the barrier's range: vertex positions in ``ids``, vertex and bead
        indices, scaled offsets ``u`` and barrier arguments ``s``."""
        ids, u = self.contacts.offsets(state.mesh, self.contacts.centers_at(state))
        s = (np.einsum("vbi,vbi->vb", u, u) - 1.0) / self.gap
        v, b = np.nonzero(s < 1.0)
        return ids, v, b, u[v, b], s[v, b]

    def value(self, state: State) -> float:
        s = self._near(state)[-1]
        B, _, _ = barrier_terms(s)
        return self.stiffness * float(np.sum(B))

    def gradients(self, state: State, layout: DofLayout) -> tuple[float, list[tuple[DofBlock, Any]]]:
        mesh = state.mesh
        ids, v, b, u, s = self._near(state)
        B, dB, _ = barrier_terms(s)
        with np.errstate(invalid="ignore"):
            per_pair = (self.stiffness * dB / self.gap * 2.0 / self.contacts.radius)[:, None] * u
        parts: list[Any] = []  # blocks: the vertex block and the (checked) bead unknowns
        if layout.vertex_block is not None:
            parts.append((layout.vertex_block, assemble.scatter_gradient(ids[v][:, None], per_pair[:, None, :], mesh.nv)))
        if self.contacts._moves_beads(layout):
            # f depends on x - c: the beads feel the opposite of their vertices' force
            parts.append((self.contacts.unknowns,
                          -assemble.scatter_gradient(b[:, None], per_pair[:, None, :], self.contacts.n_beads)))
        return self.stiffness * float(np.sum(B)), parts

    def hessians(self, state: State, layout: DofLayout, psd: bool = False) -> list[tuple[tuple[DofBlock, DofBlock], Any]]:
        mesh = state.mesh
        ids, v, b, u, s = self._near(state)
        _, dB, d2B = barrier_terms(s)
        R, dim = self.contacts.radius, mesh.dim
        grad_f = (2.0 / R) * u  # d f / d x per pair
        with np.errstate(invalid="ignore"):
            blocks = (self.stiffness * d2B / self.gap**2)[:, None, None] * grad_f[:, :, None] * grad_f[:, None, :]
            blocks += (self.stiffness * dB / self.gap * 2.0 / R**2)[:, None, None] * np.eye(dim)[None]
        blocks = blocks[:, None, :, None, :]
        if psd:
            # [[H, -H], [-H, H]] is positive semidefinite exactly when H is
            blocks = psd_blocks(blocks)
        parts: list[Any] = []  # blocks: the vertex block and the (checked) bead unknowns
        if layout.vertex_block is not None:
            parts.append(((layout.vertex_block, layout.vertex_block),
                          assemble.scatter_hessian(ids[v][:, None], blocks, mesh.nv)))
        if self.contacts._moves_beads(layout):
            nb = self.contacts.n_beads
            parts.append(((self.contacts.unknowns, self.contacts.unknowns),
                          assemble.scatter_hessian(b[:, None], blocks, nb)))
            if layout.vertex_block is not None:
                rows = (ids[v][:, None, None] * dim + np.arange(dim)[None, :, None]) * np.ones((1, 1, dim), int)
                cols = (b[:, None, None] * dim + np.arange(dim)[None, None, :]) * np.ones((1, dim, 1), int)
                coupling = sp.csr_matrix((-blocks[:, 0, :, 0, :].ravel(), (rows.ravel(), cols.ravel())),
                                         shape=(mesh.nv * dim, nb * dim))
                parts.append(((layout.vertex_block, self.contacts.unknowns), coupling))
        return parts

    def has_hessian(self, layout: DofLayout) -> bool:
        return layout.vertex_block is not None or self.contacts._moves_beads(layout)

    def check_step(self, path: Callable[[float], State]) -> str | None:
        for t in self.PATH_POINTS:
            if np.any(self.contacts.through(path(t))):
                return "the step would carry a vertex through a bead"
        return crossing_reason([self.contacts], path)

    @property
    def name(self) -> str:
        return "BeadBarrier"


class BeadSpacing(Constraint):
    """Movable beads press into each other no further than they start: one one-sided row per
    pair, ``(|c_a - c_b|^2 - d_ab^2) / (2R)^2 >= 0`` with ``d_ab = min(|c_a - c_b|, 2R)``
    at construction (the paper's packings overlap; touching or apart beads may not overlap).

    Parameters
    ----------
    centers : Unknowns (n_beads, dim)
        The movable centres (the same block as their :class:`BeadContacts`).
    radius : float
        The beads' common radius.
    """

    onesided = True

    def __init__(self, centers: Unknowns, radius: float) -> None:
        if not isinstance(centers, Unknowns) or centers.values.ndim != 2:
            raise ParameterError("BeadSpacing needs the movable centres as shapeopt Unknowns of shape (n_beads, dim)")
        radius = float(radius)
        if not (np.isfinite(radius) and radius > 0):
            raise ParameterError(f"BeadSpacing radius must be a finite number > 0, got {radius!r}")
        self.unknowns = centers
        self.radius = radius
        C = centers.values
        self.a, self.b = np.triu_indices(C.shape[0], k=1)
        start = np.linalg.norm(C[self.a] - C[self.b], axis=1)
        self.distance = np.minimum(start, 2.0 * radius)

    @property
    def tunnel_depth(self) -> float:
        return _QUARTER_TURN_SAGITTA * self.radius

    def _differences(self, state):
        C = state[self.unknowns]
        return C[self.a] - C[self.b]

    def rows(self, state: State, layout: DofLayout) -> ConstraintRows:
        D = self._differences(state)
        scale = 1.0 / (2.0 * self.radius) ** 2
        residual = (np.einsum("pi,pi->p", D, D) - self.distance**2) * scale
        parts: list[Any] = []  # blocks: the vertex block and the (checked) bead unknowns
        if self.unknowns in layout:
            pairs = np.c_[self.a, self.b]
            grads = 2.0 * scale * np.stack([D, -D], axis=1)
            parts.append((self.unknowns, assemble.element_jacobian(pairs, grads, self.unknowns.size)))
        return ConstraintRows.of(self, residual, layout.place_columns(parts, residual.shape[0]), onesided=True)

    def has_curvature(self, layout: DofLayout) -> bool:
        # the curvature is placed on the beads' block: a layout without it has none
        return self.unknowns in layout

    def curvature(self, state: State, layout: DofLayout, weights: NDArray[np.float64]) -> sp.spmatrix | None:
        """Each row's Hessian is ``(2 / (2R)^2) [[I, -I], [-I, I]]`` on ``(c_a, c_b)``."""
        dim = self.unknowns.values.shape[1]
        w = weights * (2.0 / (2.0 * self.radius) ** 2)
        blocks = w[:, None, None, None, None] * np.kron([[1.0, -1.0], [-1.0, 1.0]], np.eye(dim)).reshape(2, dim, 2, dim)
        H = assemble.scatter_hessian(np.c_[self.a, self.b], blocks, self.unknowns.values.shape[0])
        return layout.place_hessian([((self.unknowns, self.unknowns), H)])

    def penetration(self, state: State) -> NDArray[np.float64]:
        return np.maximum(self.distance - np.linalg.norm(self._differences(state), axis=1), 0.0)

    def through(self, state: State) -> NDArray[np.bool_]:
        return self.penetration(state) > self.tunnel_depth

    def __str__(self) -> str:
        return f"bead spacing: {self.a.size} pairs of {self.unknowns.values.shape[0]} movable beads"
