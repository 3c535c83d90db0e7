"""Degrees of freedom as named blocks: what an optimizer moves, laid out in one flat vector.

An optimizer works on one flat vector ``x``; a :class:`DofLayout` says which stretch of it
is which unknown.  Each :class:`DofBlock` owns one kind of unknown:

* :class:`VertexBlock` — the vertex positions of a mesh (vertex-major, ``(nv, dim)``);
  trial points live on a private copy of the mesh, so the user's mesh only ever holds
  accepted states, and a trial that inverts or collapses an element is refused here;
* :class:`FieldBlock` — the values of a :class:`~shapeopt.Field`;
* :class:`Unknowns` — any other array of numbers a problem depends on (rigid-body
  positions, bead centres, a pressure, a plugin's parameters), owned by the user.

Terms (energies) and constraints see a point as a :class:`State`: the mesh to evaluate on
(``state.mesh``), and ``state[unknowns]`` for the values of extra unknowns.  Field values
are written into their Field, where functionals read them.  They return derivatives per
block, and the problem target places the blocks in ``x`` (:mod:`shapeopt.optimize.target`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Iterable

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray

from .errors import FieldError, ParameterError
from ._typing import BoolArray, FloatArray
from .field import Field
from .mesh import Mesh

if TYPE_CHECKING:  # annotations only: the problem holds the blocks
    from .problem import OptimizationProblem

__all__ = ["DofBlock", "VertexBlock", "FieldBlock", "Unknowns", "DofLayout", "State"]


class DofBlock:
    """One block of unknowns (base class).

    Subclasses give ``name``, ``shape`` and the methods below; ``size`` follows.
    """

    name: str = "block"
    shape: tuple[int, ...] = (0,)

    @property
    def size(self) -> int:
        return int(np.prod(self.shape))

    def get(self) -> FloatArray:
        """The accepted values, flat (a copy)."""
        raise ParameterError(f"{type(self).__name__} does not implement get()")

    def load(self, x: FloatArray, state: State) -> None:
        """Make the trial values ``x`` (flat) visible to the terms through ``state``."""
        raise ParameterError(f"{type(self).__name__} does not implement load()")

    def commit(self, x: FloatArray) -> None:
        """Write the accepted values ``x`` (flat) to the block's owner."""
        raise ParameterError(f"{type(self).__name__} does not implement commit()")

    def fixed(self, problem: OptimizationProblem) -> BoolArray:
        """Boolean mask of shape ``shape``: the entries the problem holds fixed."""
        return np.zeros(self.shape, dtype=bool)

    def displacement(self, dx: FloatArray) -> float:
        """How far a step ``dx`` (flat) moves this block: the quantity ``steplimit`` bounds."""
        return float(np.max(np.abs(dx))) if dx.size else 0.0

    def start(self, x: FloatArray, state: State) -> None:
        """Remember what validity of later points is judged against (called when a run starts)."""
        return None

    def invalid_reason(self, state: State, previous: FloatArray) -> str | None:
        """Why the point in ``state`` may not be accepted after the block's values
        ``previous`` (flat) of the last accepted point; None if it may."""
        return None

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.name!r}, shape={self.shape})"


class VertexBlock(DofBlock):
    """The vertex positions of ``mesh``; a trial point that inverts or collapses an element
    (or, for a surface in 3D, flips a triangle) is refused."""

    name = "vertices"

    def __init__(self, mesh: Mesh) -> None:
        if not isinstance(mesh, Mesh):
            raise ParameterError(f"VertexBlock needs a Mesh, got {type(mesh).__name__}")
        self.mesh: Mesh = mesh
        self.work: Mesh = mesh.with_vertices(mesh.vertices)  # trial points: same topology and cache
        self.shape = mesh.vertices.shape
        self._reference_orientation: NDArray[np.int8] | None = None
        self._collapse: float | None = None
        self._normal_check = mesh.max_grade == 2 and mesh.dim == 3

    def get(self) -> FloatArray:
        return self.mesh.vertices.ravel().copy()

    def load(self, x: FloatArray, state: State) -> None:
        self.work.vertices = x.reshape(self.shape)
        state.mesh = self.work

    def commit(self, x: FloatArray) -> None:
        self.mesh.vertices = x.reshape(self.shape)

    def fixed(self, problem: OptimizationProblem) -> BoolArray:
        mask = np.zeros(self.shape, dtype=bool)
        mask[problem.fixed_vertices(self.mesh)] = True
        return mask

    def displacement(self, dx: FloatArray) -> float:
        d = dx.reshape(self.shape)
        return float(np.max(np.sqrt(np.einsum("ij,ij->i", d, d)))) if d.size else 0.0

    def start(self, x: FloatArray, state: State) -> None:
        m = state.mesh
        sizes: Any
        if m.max_grade >= 1 and m.max_grade == m.dim:
            signed = m.signed_measures()
            self._reference_orientation = np.sign(signed).astype(np.int8)
            sizes = np.abs(signed)
        else:
            self._reference_orientation = None
            sizes = m.measures(m.max_grade) if m.max_grade >= 1 else None
        if m.max_grade >= 1:
            # an element shrunk to round-off size is as bad as an inverted one
            self._collapse = 1e-10 * float(np.mean(sizes)) if sizes.size else 0.0
        else:
            self._collapse = None

    def _normals(self, V):
        X = V[self.mesh.cells(2)]
        return np.cross(X[:, 1] - X[:, 0], X[:, 2] - X[:, 0])

    def invalid_reason(self, state: State, previous: FloatArray) -> str | None:
        m = state.mesh
        if self._reference_orientation is not None:
            # one signed measure per element answers both questions (every trial point pays
            # for this check, so the geometry is computed once)
            signed = m.signed_measures()
            if self._collapse is not None:
                small = np.abs(signed) <= self._collapse
                if small.any():
                    return f"{int(small.sum())} element(s) would collapse"
            now = np.sign(signed)
            bad = (now != self._reference_orientation) | (now == 0)
            if bad.any():
                return f"{int(bad.sum())} element(s) would be inverted"
            return None
        if self._collapse is not None:
            small = m.measures(m.max_grade) <= self._collapse
            if small.any():
                return f"{int(small.sum())} element(s) would collapse"
        if self._normal_check:
            # a surface in 3D has no sign of its own: a step must not flip a triangle's normal
            dots = np.einsum("ij,ij->i", self._normals(m.vertices), self._normals(previous.reshape(self.shape)))
            if np.any(dots <= 0):
                return f"{int(np.sum(dots <= 0))} triangle(s) would be flipped or collapsed"
        return None


class FieldBlock(DofBlock):
    """The values of ``field``.  Trial values are written into the field, where functionals
    read them; the optimizer restores the last accepted values whatever ends a run."""

    def __init__(self, field: Field) -> None:
        if not isinstance(field, Field):
            raise ParameterError(f"FieldBlock needs a shapeopt Field, got {type(field).__name__}")
        self.field: Field = field
        self.shape = field.values.shape
        self.name = f"field (grade {field.grade})"

    @property
    def width(self) -> int:
        """Numbers per element of the field's grade."""
        return int(np.prod(self.shape[1:])) if len(self.shape) > 1 else 1

    def get(self) -> FloatArray:
        return self.field.values.ravel().copy()

    def load(self, x: FloatArray, state: State) -> None:
        self.field.values[...] = x.reshape(self.shape)

    def commit(self, x: FloatArray) -> None:
        self.field.values[...] = x.reshape(self.shape)

    def fixed(self, problem: OptimizationProblem) -> BoolArray:
        mask = np.zeros(self.shape, dtype=bool)
        ids = problem.fixed_vertices(self.field.mesh)
        if ids.size:
            if self.field.grade != 0:
                raise FieldError("fix() selects vertices; it can only fix a vertex (grade-0) field")
            mask[ids] = True
        return mask


class Unknowns(DofBlock):
    """Extra unknowns that are not a mesh or a field (bead centres, a rigid body's position,
    a plugin's parameters): an array the problem's terms read as ``state[unknowns]``.

    Parameters
    ----------
    values : array_like
        Initial values (any shape, float); ``unknowns.values`` always holds the accepted ones.
    name : str
        Shown in messages and reports.
    fixed : array_like of bool, optional
        Entries that never move (shape of ``values``).

    Examples
    --------
    >>> import shapeopt as so
    >>> u = so.Unknowns([[0.0, 0.0, 1.0]], name="anchor")
    >>> u.shape, u.size
    ((1, 3), 3)
    """

    def __init__(self, values: ArrayLike, name: str = "unknowns", fixed: ArrayLike | None = None) -> None:
        arr = np.array(values, dtype=float)
        if arr.ndim == 0:
            arr = arr.reshape(1)
        if not np.all(np.isfinite(arr)):
            raise ParameterError(f"Unknowns {name!r} must be finite, got {values!r}")
        self.values: FloatArray = arr
        self.shape = arr.shape
        self.name = str(name)
        mask = np.zeros(arr.shape, dtype=bool) if fixed is None else np.array(fixed, dtype=bool)
        if mask.shape != arr.shape:
            raise ParameterError(f"Unknowns {name!r}: fixed must have the shape of the values {arr.shape}, "
                                 f"got {mask.shape}")
        self._fixed = mask

    def get(self) -> FloatArray:
        return self.values.ravel().copy()

    def load(self, x: FloatArray, state: State) -> None:
        state.values[self] = x.reshape(self.shape)

    def commit(self, x: FloatArray) -> None:
        self.values = x.reshape(self.shape).copy()

    def fixed(self, problem: OptimizationProblem) -> BoolArray:
        return self._fixed.copy()


class State:
    """What terms and constraints see at one point.

    Attributes
    ----------
    mesh : Mesh or None
        The mesh to evaluate functionals on (a private copy holding the point's vertices
        when they are unknowns).
    x : ndarray
        The flat vector of the point (do not modify).
    """

    def __init__(self, mesh: Mesh | None, x: FloatArray, layout: DofLayout) -> None:
        # None only for a layout without a mesh, whose terms do not read it
        self.mesh: Mesh = mesh  # type: ignore[assignment]
        self.x: FloatArray = x
        self.layout: DofLayout = layout
        self.values: dict[Unknowns, FloatArray] = {}

    def __getitem__(self, unknowns: Unknowns) -> FloatArray:
        """Values of extra unknowns at this point (their accepted values if they are not
        being optimized)."""
        try:
            return self.values[unknowns]
        except KeyError:
            return unknowns.values


class DofLayout:
    """An ordered list of blocks laid out in one flat vector.

    Parameters
    ----------
    blocks : sequence of DofBlock
    mesh : Mesh, optional
        The mesh terms evaluate on when no block is a :class:`VertexBlock` (a field on a
        fixed mesh, say).
    """

    def __init__(self, blocks: Iterable[DofBlock], mesh: Mesh | None = None) -> None:
        blocks = list(blocks)
        if not blocks:
            raise ParameterError("a DofLayout needs at least one block of unknowns")
        for b in blocks:
            if not isinstance(b, DofBlock):
                raise ParameterError(f"a DofLayout holds DofBlocks, got {type(b).__name__}")
        if len({id(b) for b in blocks}) != len(blocks):
            raise ParameterError("a block appears twice in the DofLayout")
        vertex_blocks = [b for b in blocks if isinstance(b, VertexBlock)]
        if len(vertex_blocks) > 1:
            raise ParameterError("a DofLayout moves the vertices of one mesh at most")
        self.blocks: list[DofBlock] = blocks
        self.vertex_block: VertexBlock | None = vertex_blocks[0] if vertex_blocks else None
        self.mesh: Mesh | None = self.vertex_block.mesh if self.vertex_block is not None else mesh
        sizes = [b.size for b in blocks]
        self.offsets: NDArray[np.int_] = np.concatenate([[0], np.cumsum(sizes)]).astype(int)
        self.n: int = int(self.offsets[-1])
        self._index = {id(b): i for i, b in enumerate(blocks)}

    # -- where each block lives -----------------------------------------------------------
    def index(self, block: DofBlock) -> int | None:
        """Position of ``block`` in the layout (None if it is not part of it)."""
        return self._index.get(id(block))

    def __contains__(self, block: object) -> bool:
        return id(block) in self._index

    def slice(self, block: DofBlock) -> slice:
        i = self._index[id(block)]
        return slice(int(self.offsets[i]), int(self.offsets[i + 1]))

    def field_block(self, field: Field) -> FieldBlock | None:
        """The block holding ``field``'s values, or None."""
        for b in self.blocks:
            if isinstance(b, FieldBlock) and b.field is field:
                return b
        return None

    @property
    def shape(self) -> tuple[int, ...]:
        """Shape of a gradient or force: the block's own for a single block, else flat."""
        return self.blocks[0].shape if len(self.blocks) == 1 else (self.n,)

    # -- the flat vector --------------------------------------------------------------------
    def get(self) -> FloatArray:
        if len(self.blocks) == 1:
            return self.blocks[0].get()
        return np.concatenate([b.get() for b in self.blocks])

    def load(self, x: FloatArray) -> State:
        """The :class:`State` at ``x`` (trial values loaded into every block)."""
        state = State(self.mesh, x, self)
        for b, lo, hi in zip(self.blocks, self.offsets[:-1], self.offsets[1:]):
            b.load(x[lo:hi], state)
        return state

    def commit(self, x: FloatArray) -> None:
        for b, lo, hi in zip(self.blocks, self.offsets[:-1], self.offsets[1:]):
            b.commit(x[lo:hi])

    def free(self, problem: OptimizationProblem) -> BoolArray:
        """Flat boolean mask of the degrees of freedom the problem lets move."""
        return ~np.concatenate([b.fixed(problem).ravel() for b in self.blocks])

    def displacement(self, dx: FloatArray) -> float:
        return max(b.displacement(dx[lo:hi]) for b, lo, hi in zip(self.blocks, self.offsets[:-1], self.offsets[1:]))

    # -- assembly of per-block results ------------------------------------------------------
    def place_hessian(self, parts: Iterable[tuple[tuple[DofBlock, DofBlock], Any]]) -> sp.csr_matrix:
        """One sparse ``(n, n)`` matrix from ``[((block_a, block_b), matrix)]`` parts; an
        off-diagonal part is given once and placed with its transpose."""
        if len(self.blocks) == 1:
            H = None
            for _, M in parts:
                H = M if H is None else H + M
            return sp.csr_matrix((self.n, self.n)) if H is None else H.tocsr()
        grid: list[list[Any]] = [[None] * len(self.blocks) for _ in self.blocks]
        for (a, b), M in parts:
            i, j = self._index[id(a)], self._index[id(b)]
            if i > j:
                i, j, M = j, i, M.T
            grid[i][j] = M if grid[i][j] is None else grid[i][j] + M
            if i != j:
                grid[j][i] = grid[i][j].T
        for i, b in enumerate(self.blocks):
            if grid[i][i] is None:
                grid[i][i] = sp.csr_matrix((b.size, b.size))
        return sp.bmat(grid, format="csr")

    def place_columns(self, parts: Iterable[tuple[DofBlock, Any]], m: int) -> sp.csr_matrix:
        """One sparse ``(m, n)`` Jacobian from ``[(block, matrix (m, block.size))]`` parts."""
        if len(self.blocks) == 1:
            J = None
            for _, M in parts:
                J = M if J is None else J + M
            return sp.csr_matrix((m, self.n)) if J is None else J.tocsr()
        columns: list[Any] = [None] * len(self.blocks)
        for b, M in parts:
            i = self._index[id(b)]
            columns[i] = M if columns[i] is None else columns[i] + M
        columns = [sp.csr_matrix((m, b.size)) if c is None else c for b, c in zip(self.blocks, columns)]
        return sp.hstack(columns, format="csr")

    def __repr__(self) -> str:
        return f"DofLayout({', '.join(f'{b.name} {b.size}' for b in self.blocks)})"
