"""The simplicial mesh: vertex positions plus elements of each grade, with cached topology."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Callable, Iterable, Mapping, Sequence, cast

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray

from ..errors import MeshError
from .._typing import BoolArray, FloatArray, IntArray
from . import measure as _measure
from . import topology as _topology
from .scratch import scratch

if TYPE_CHECKING:  # annotations only: functionals are built on meshes
    from ..functionals.base import Functional

__all__ = ["ELEMENT_CHUNK", "HessianPattern", "Mesh", "WHOLE_BATCH", "gather_coordinates_T", "kernel_chunk",
           "signed_tet_volumes"]

_GRADE_NAMES = {0: "vertex", 1: "edge", 2: "triangle", 3: "tetrahedron"}
_GRADE_PLURALS = {0: "vertices", 1: "edges", 2: "triangles", 3: "tetrahedra"}


def _as_cells(array, grade, nv):
    try:
        cells = np.asarray(array)
    except Exception as exc:  # ragged lists
        raise MeshError(f"grade-{grade} elements are not a rectangular array: {exc}") from None
    if cells.size == 0:
        return np.zeros((0, grade + 1), dtype=np.int64)
    if cells.ndim == 1 and grade == 0:
        cells = cells[:, None]
    if cells.ndim != 2 or cells.shape[1] != grade + 1:
        raise MeshError(
            f"grade-{grade} elements must have shape (n, {grade + 1}) "
            f"({_GRADE_NAMES.get(grade, 'simplex')} vertex ids), got {cells.shape}"
        )
    if not np.issubdtype(cells.dtype, np.integer):
        if np.issubdtype(cells.dtype, np.floating) and np.all(np.isfinite(cells)) and np.all(cells == np.round(cells)):
            cells = cells.astype(np.int64)
        else:
            raise MeshError(f"grade-{grade} element ids must be integers, got dtype {cells.dtype}")
    cells = cells.astype(np.int64, copy=False)
    bad = np.flatnonzero((cells < 0).any(axis=1) | (cells >= nv).any(axis=1))
    if bad.size:
        e = int(bad[0])
        raise MeshError(
            f"grade-{grade} element {e} {cells[e].tolist()} refers to a vertex id outside 0..{nv - 1} "
            f"({bad.size} such element(s)); ids are 0-based"
        )
    if grade > 0:
        s = np.sort(cells, axis=1)
        rep = np.flatnonzero((s[:, 1:] == s[:, :-1]).any(axis=1))
        if rep.size:
            e = int(rep[0])
            raise MeshError(
                f"grade-{grade} element {e} {cells[e].tolist()} repeats a vertex "
                f"({rep.size} degenerate element(s)); remove or fix them"
            )
    return np.ascontiguousarray(cells)


def gather_coordinates_T(vertices: FloatArray, cells_T: IntArray, vertices_T: FloatArray | None = None,
                         out: FloatArray | None = None) -> FloatArray:
    """Coordinate-major element coordinates ``(dim, k+1, n)`` from ``vertices`` ``(nv, dim)``
    and contiguous vertex ids ``cells_T`` ``(k+1, n)``.

    One ``np.take`` per coordinate from a contiguous copy of that coordinate, written straight
    into the output: several times faster than gathering ``(n, k+1, dim)`` rows and
    transposing, or than stacking per-coordinate gathers.  ``mode="clip"`` because with the
    default ``"raise"`` numpy buffers ``out`` (a second copy); the ids are valid (the mesh
    checked them), so clipping never changes one.  ``vertices_T``: that contiguous
    ``vertices.T``, when the caller gathers several batches from the same vertices; ``out``:
    the array to write into (a scratch array, say).
    """
    VT = np.ascontiguousarray(vertices.T) if vertices_T is None else vertices_T
    out = np.empty((VT.shape[0],) + cells_T.shape) if out is None else out
    for j in range(VT.shape[0]):
        np.take(VT[j], cells_T, out=out[j], mode="clip")
    return out


ELEMENT_CHUNK = 4096
"""Elements per chunk for kernels that work through a batch in chunks: a chunk's per-element
arrays (32 KB each) stay in the cache and are reused, where whole-mesh temporaries are
allocated, page-faulted and handed back to the system every call.  Twice as many is no
faster on large batches and slower on small ones (the measurements: docs/speed-accuracy.md)."""

WHOLE_BATCH = 65536
"""Batches up to this many elements are computed whole by the chunked kernels
(:func:`kernel_chunk`): below it a chunk's fixed cost (a few dozen numpy calls) outweighs
what the cache saves, on the Hydrogel kernels and on relax steps; far above it chunks are
the faster (the measurements: docs/speed-accuracy.md)."""


def kernel_chunk(n: int, multiple: int = 1) -> int:
    """How many elements a chunked kernel computes at once on a batch of ``n``: the whole
    batch up to :data:`WHOLE_BATCH` elements, otherwise :data:`ELEMENT_CHUNK` rounded down
    to a multiple of ``multiple`` (at least one: packed Hessians are filled in sections of
    whole packed chunks)."""
    if n <= WHOLE_BATCH:
        return max(int(n), 1)
    return max(multiple, ELEMENT_CHUNK // multiple * multiple)


def signed_tet_volumes(vertices: FloatArray, cells_T: IntArray) -> FloatArray:
    """Signed volumes ``(n,)`` of the tetrahedra ``cells_T`` ``(4, n)``: the whole batch up to
    :data:`WHOLE_BATCH` tetrahedra, in chunks of :data:`ELEMENT_CHUNK` beyond
    (:func:`kernel_chunk`), with the coordinates and edges in scratch arrays
    (:mod:`~shapeopt.mesh.scratch`).

    Every trial point of every optimizer pays for these (the validity check).  Temporaries at
    the mesh's size would be allocated every call, and glibc hands them back to the kernel on
    ``free``, so the next call faulted their pages in again: in chunks they stay in the cache;
    below that size the scratch arrays keep them mapped, and the whole batch at once is the
    faster (the measurements: docs/speed-accuracy.md).
    """
    n = cells_T.shape[1]
    size = kernel_chunk(n)
    if n <= size:
        XT = gather_coordinates_T(vertices, cells_T, out=scratch("tet coordinates", (3, 4, n)))
        return _measure.signed_tet_volume_T(XT)
    vertices_T = np.ascontiguousarray(vertices.T)
    out = np.empty(n)
    for lo in range(0, n, size):
        part = cells_T[:, lo:lo + size]
        XT = gather_coordinates_T(vertices, part, vertices_T, out=scratch("tet coordinates", (3,) + part.shape))
        out[lo:lo + size] = _measure.signed_tet_volume_T(XT)
    return out


class HessianPattern:
    """The CSR sparsity pattern of a Hessian assembled from blocks on fixed ``cells``.

    Every pair of vertices sharing an element couples through a dense ``dim x dim`` block,
    so the pattern is found on the (small) vertex graph and expanded to degrees of freedom.
    ``slots`` gives, for every entry of the blocks ``(n, k+1, dim, k+1, dim)`` in C order,
    its position in the CSR data array: assembling is then a single ``np.bincount``
    (:func:`shapeopt.functionals.assemble.scatter_hessian`), many times faster than
    building a COO matrix and converting it.  Built once per topology by
    :meth:`Mesh.hessian_pattern`.
    """

    def __init__(self, cells: IntArray, nv: int, dim: int) -> None:
        n, kp1 = cells.shape
        self.shape: tuple[int, int] = (nv * dim, nv * dim)
        self.n_blocks: int = n
        # vertex pairs (u, v) of every element, and the vertex-level CSR they form
        u = np.repeat(cells, kp1, axis=1).ravel().astype(np.int64)
        v = np.tile(cells, (1, kp1)).ravel().astype(np.int64)
        keys = u * nv + v
        unique = np.unique(keys)
        vrow = unique // nv
        vindices = unique % nv
        degree = np.bincount(vrow, minlength=nv)
        vindptr = np.concatenate([[0], np.cumsum(degree)])
        pair_slot = np.searchsorted(unique, keys)  # position of each element pair in the vertex CSR
        q = pair_slot - vindptr[u]  # rank of v among u's neighbours
        # dof (dim*u + i, dim*v + j) sits at dim^2 vindptr[u] + i dim deg(u) + dim q + j
        i = np.arange(dim)[:, None]
        j = np.arange(dim)[None, :]
        base = (dim * dim * vindptr[u] + dim * q)[:, None, None]
        slots = base + i[None] * (dim * degree[u])[:, None, None] + j[None]
        # reorder to the block layout (n, a, i, b, j)
        self.slots: IntArray = slots.reshape(n, kp1, kp1, dim, dim).transpose(0, 1, 3, 2, 4).ravel()
        self.nnz: int = int(unique.size * dim * dim)
        row_lengths = np.repeat(dim * degree, dim)
        self.indptr: IntArray = np.concatenate([[0], np.cumsum(row_lengths)]).astype(np.int64)
        # column ids: for each vertex row u and component i, the neighbours' dofs in order
        cols = (dim * vindices[:, None] + np.arange(dim)).ravel()  # per vertex-CSR entry, dim columns
        starts = dim * vindptr[:nv]
        # each of a vertex's dim rows repeats that vertex's column list
        rep_start = np.repeat(starts, dim)
        rep_len = np.repeat(dim * degree, dim)
        offsets = np.arange(int(rep_len.sum())) - np.repeat(np.cumsum(rep_len) - rep_len, rep_len)
        self.indices: IntArray = cols[np.repeat(rep_start, rep_len) + offsets].astype(np.int64)

        self._derived: dict[Any, Any] = {}

    def csr(self, data: ArrayLike) -> sp.csr_matrix:
        """The CSR matrix with this pattern and the given ``(nnz,)`` data."""
        return sp.csr_matrix((data, self.indices, self.indptr), shape=self.shape)

    def derived(self, key: Any, build: Callable[[], Any]) -> Any:
        """``build()``, computed once and kept with the pattern under ``key``: index layouts
        that follow from the pattern alone (the packed Hessians' slots, say)."""
        try:
            return self._derived[key]
        except KeyError:
            value = self._derived[key] = build()
            return value

    def transpose_slots(self) -> tuple[IntArray, IntArray]:
        """``(mirror, diagonal)``: the position of every entry's transpose ``(j, i)`` (the
        pattern is symmetric), and the positions of the diagonal entries."""
        def build():
            rows = np.repeat(np.arange(self.shape[0]), np.diff(self.indptr))
            # entries sorted by (column, row) are the transposes of the entries in CSR order
            mirror = np.lexsort((rows, self.indices))
            return mirror, np.flatnonzero(rows == self.indices)
        return cast("tuple[IntArray, IntArray]", self.derived("transpose", build))


class Mesh:
    """A simplicial mesh in 1, 2 or 3 dimensions.

    Parameters
    ----------
    vertices : array_like, shape (nv, dim)
        Vertex positions, ``dim`` in {1, 2, 3}.  A 1D array is read as ``nv`` points on a line.
    cells : array_like or dict, optional
        Elements as integer vertex ids (0-based): either one array of shape ``(n, k+1)``
        (its grade is ``k``) or a dict ``{grade: array}``.  Omitted: a point cloud (grade 0).

    Notes
    -----
    Lower grades are derived on demand (:meth:`add_grade`, or implicitly by :meth:`cells`);
    connectivity is cached until the topology changes.  Vertex positions may be changed in
    place (``mesh.vertices[...] = ...``) or replaced (``mesh.vertices = new``) without
    invalidating the topology.

    Everything derived from the connectivity is computed on first use and cached per
    topology, shared by the :meth:`with_vertices` copies an optimizer makes: the incidence
    matrices, :meth:`boundary`, :meth:`oriented_boundary`, the coordinate-major index
    layout :meth:`cells_T`, the :meth:`hessian_pattern` of each grade, and each
    functional's own per-topology data (:meth:`prepared`, what
    :meth:`shapeopt.Functional.prepare` returns).
    """

    def __init__(self, vertices: ArrayLike, cells: ArrayLike | Mapping[int, ArrayLike] | None = None) -> None:
        V = np.asarray(vertices, dtype=float)
        if V.ndim == 1:
            V = V[:, None]
        if V.ndim != 2 or V.shape[1] not in (1, 2, 3):
            raise MeshError(f"vertices must have shape (nv, dim) with dim in 1..3, got {np.shape(vertices)}")
        if V.shape[0] == 0:
            raise MeshError("a mesh needs at least one vertex")
        bad = np.flatnonzero(~np.isfinite(V).all(axis=1))
        if bad.size:
            raise MeshError(f"vertex {int(bad[0])} has a non-finite coordinate {V[bad[0]].tolist()}")
        self._vertices = np.ascontiguousarray(V)
        self._cells: dict[int, IntArray] = {}
        self._given: set[int] = set()
        if cells is not None:
            items: Iterable[tuple[Any, Any]]
            if isinstance(cells, dict):
                items = cells.items()
            else:
                arr = np.asarray(cells)
                if arr.ndim != 2:
                    raise MeshError(f"cells must be an (n, k+1) array or a dict {{grade: array}}, got shape {arr.shape}")
                items = [(arr.shape[1] - 1, arr)]
            for grade, arr in items:
                grade = int(grade)
                if grade < 0 or grade > 3:
                    raise MeshError(f"grade must be between 0 and 3, got {grade}")
                if grade > self.dim:
                    raise MeshError(
                        f"grade-{grade} elements cannot live in {self.dim} dimension(s); "
                        f"give vertices with at least {grade} coordinates"
                    )
                if grade == 0:
                    continue
                self._cells[grade] = _as_cells(arr, grade, self.nv)
                self._given.add(grade)
        self._cells[0] = np.arange(self.nv, dtype=np.int64)[:, None]
        self._cache: dict[tuple[Any, ...], Any] = {}

    # -- basic properties ---------------------------------------------------------------
    @property
    def vertices(self) -> FloatArray:
        """Vertex positions, float array ``(nv, dim)``."""
        return self._vertices

    @vertices.setter
    def vertices(self, value: ArrayLike) -> None:
        V = np.asarray(value, dtype=float)
        if V.shape != self._vertices.shape:
            raise MeshError(f"new vertices must have shape {self._vertices.shape}, got {V.shape}")
        self._vertices = np.array(V, dtype=float, order="C")

    @property
    def dim(self) -> int:
        """Spatial dimension (number of coordinates per vertex)."""
        return self._vertices.shape[1]

    @property
    def nv(self) -> int:
        """Number of vertices."""
        return self._vertices.shape[0]

    @property
    def max_grade(self) -> int:
        """The highest grade present (0 for a point cloud)."""
        return max(self._cells)

    @property
    def grades(self) -> list[int]:
        """Grades currently stored (given or derived), ascending."""
        return sorted(self._cells)

    def cells(self, k: int) -> IntArray:
        """Grade-k elements ``(n_k, k+1)``; derived from a higher grade if not yet present."""
        k = int(k)
        if k not in self._cells:
            self.add_grade(k)
        return self._cells[k]

    def count(self, k: int) -> int:
        """Number of grade-k elements (derived on demand)."""
        return self.cells(k).shape[0]

    def add_grade(self, k: int) -> Mesh:
        """Derive grade-k elements from the highest grade present; idempotent.

        The derived elements are sorted vertex-id rows in lexicographic order, so the result
        does not depend on the element orientation or the order of derivation.  Returns the
        mesh, so calls can chain.
        """
        k = int(k)
        if k in self._cells:
            return self
        top = self.max_grade
        if k < 0 or k > 3:
            raise MeshError(f"grade must be between 0 and 3, got {k}")
        if k > top:
            raise MeshError(
                f"cannot derive grade {k} from a mesh whose highest grade is {top}: "
                f"grade-{k} elements must be given when the mesh is made"
            )
        faces, inverse = _topology.faces_of(self._cells[top], k)
        self._cells[k] = faces
        # adding a grade changes nothing cached about the other grades
        self._cache[("faces_of", k, top)] = inverse
        return self

    def copy(self) -> Mesh:
        """A deep copy (vertices and elements); cached topology is shared safely."""
        new = Mesh.__new__(Mesh)
        new._vertices = self._vertices.copy()
        new._cells = {k: v.copy() for k, v in self._cells.items()}
        new._given = set(self._given)
        new._cache = dict(self._cache)  # values are never mutated in place
        return new

    def with_vertices(self, vertices: ArrayLike) -> Mesh:
        """A copy of this mesh with other vertex positions (same topology, shared cache)."""
        new = Mesh.__new__(Mesh)
        new._vertices = self._vertices  # replaced just below through the validating setter
        new._cells = self._cells
        new._given = self._given
        new._cache = self._cache
        new.vertices = vertices
        return new

    def _cached(self, key, build):
        try:
            return self._cache[key]
        except KeyError:
            value = self._cache[key] = build()
            return value

    # -- per-topology data for kernels and assembly ---------------------------------------------
    def cells_T(self, k: int) -> IntArray:
        """``cells(k).T`` as a contiguous ``(k+1, n_k)`` array: the index layout that the
        coordinate-major kernels (``Elements.XT``) and the scatter read row by row."""
        k = int(k)
        return self._cached(("cells_T", k), lambda: np.ascontiguousarray(self.cells(k).T))

    def hessian_pattern(self, k: int) -> HessianPattern:
        """The :class:`HessianPattern` of Hessians assembled from blocks on all grade-k elements."""
        k = int(k)
        return self._cached(("hessian_pattern", k), lambda: HessianPattern(self.cells(k), self.nv, self.dim))

    def prepared(self, functional: Functional, grade: int) -> Any:
        """``functional.prepare(self, grade)``, computed once for this topology.

        This is where :meth:`shapeopt.Functional.prepared` keeps every functional's
        per-topology data.  Like the connectivity it is shared by :meth:`with_vertices` copies,
        so ``prepare`` may read the connectivity only (never the vertex positions), and its
        result is never changed in place.  An entry belongs to one functional object and grade
        and keeps that functional alive as long as the topology.
        """
        grade = int(grade)
        # keyed by identity (functionals need not be hashable); the entry holds the
        # functional, so its id cannot be reused while the entry exists
        key = ("prepared", id(functional), grade)
        return self._cached(key, lambda: (functional, functional.prepare(self, grade)))[1]

    # -- connectivity -------------------------------------------------------------------
    def incidence(self, low: int, high: int) -> sp.csr_matrix:
        """Sparse ``(n_low, n_high)`` 0/1 matrix: which grade-``low`` elements bound which
        grade-``high`` elements.  ``incidence(0, k)`` says which elements touch each vertex."""
        low, high = int(low), int(high)
        if low >= high:
            raise MeshError(f"incidence needs low < high, got {low} and {high}")

        def build():
            if low == 0:
                return _topology.vertex_incidence(self.cells(high), self.nv)
            return _topology.incidence(self.cells(low), self.cells(high), self.nv)

        return self._cached(("incidence", low, high), build)

    def connectivity(self, k: int, via: int | None = None) -> sp.csr_matrix:
        """Sparse ``(n_k, n_k)`` matrix: elements of grade k sharing a grade-``via`` face
        (default: vertices for k = 0 via edges)."""
        k = int(k)
        if k == 0:
            via = 1 if via is None else via
            A = self.incidence(0, via)
            C = (A @ A.T).tocsr()
        else:
            via = k - 1 if via is None else via
            A = self.incidence(via, k) if via > 0 else self.incidence(0, k)
            C = (A.T @ A).tocsr()
        C.setdiag(0)
        C.eliminate_zeros()
        C.data[:] = 1
        return C

    def boundary(self, k: int | None = None) -> IntArray:
        """Ids of the grade-k elements on the boundary.

        The boundary consists of the faces of the top grade that belong to exactly one
        cell, together with their vertices and edges.  ``k`` defaults to ``max_grade - 1``.
        """
        top = self.max_grade
        if top == 0:
            raise MeshError("a point cloud has no boundary")
        k = top - 1 if k is None else int(k)
        if k >= top:
            raise MeshError(f"boundary elements have grade < {top}, got {k}")

        def build():
            A = self.incidence(top - 1, top) if top - 1 > 0 else self.incidence(0, top)
            faces = np.flatnonzero(np.asarray(A.sum(axis=1)).ravel() == 1)
            if k == top - 1:
                return faces
            face_cells = self.cells(top - 1)[faces]
            if k == 0:
                return np.unique(face_cells)
            B = self.incidence(k, top - 1)
            return np.unique(B[:, faces].tocoo().row)

        return self._cached(("boundary", k), build)

    def oriented_boundary(self) -> IntArray:
        """The boundary faces as vertex-id rows ``(n_faces, dim)``, each ordered so that its
        normal points out of the mesh.

        For a full-dimensional mesh (tetrahedra in 3D, triangles in 2D): the faces of
        :meth:`boundary`, in that order, with the first two vertices swapped where the
        sorted row would face inwards.  The normal of a triangle ``(a, b, c)`` is
        ``cross(b - a, c - a)``; that of an edge ``(a, b)`` is ``b - a`` rotated clockwise.
        The orientation is decided from the vertex positions of the first call and then
        cached with the topology (it changes only where an element inverts).
        """
        top = self.max_grade
        if self.dim not in (2, 3) or top != self.dim:
            raise MeshError(
                f"oriented boundary faces need tetrahedra in 3D or triangles in 2D, got {self!r}"
            )

        def build():
            faces_ids = self.boundary(top - 1)
            faces = self.cells(top - 1)[faces_ids]
            owner = self.incidence(top - 1, top)[faces_ids].tocsr()
            owner.sort_indices()
            # a boundary face has exactly one owner element: its one stored column
            element = owner.indices[owner.indptr[:-1]]
            cells = self.cells(top)[element]
            # the vertex of the owner that is not on the face
            opposite = cells.sum(axis=1) - faces.sum(axis=1)
            V = self._vertices
            X = V[faces]
            if top == 3:
                n = 0.5 * np.cross(X[:, 1] - X[:, 0], X[:, 2] - X[:, 0])
            else:
                t = X[:, 1] - X[:, 0]
                n = np.c_[t[:, 1], -t[:, 0]]
            inward = np.einsum("nd,nd->n", n, V[opposite] - V[faces[:, 0]]) > 0
            oriented = faces.copy()
            oriented[inward, 0], oriented[inward, 1] = faces[inward, 1], faces[inward, 0]
            return oriented

        return self._cached(("oriented_boundary",), build)

    # -- geometry -----------------------------------------------------------------------
    def element_coordinates(self, k: int, ids: IntArray | BoolArray | Sequence[int] | None = None) -> FloatArray:
        """Stacked coordinates ``(n, k+1, dim)`` of grade-k elements (all, or ``ids``)."""
        cells = self.cells(k)
        if ids is not None:
            cells = cells[ids]
        return self._vertices[cells]

    def element_coordinates_T(self, k: int) -> FloatArray:
        """Coordinate-major coordinates ``(dim, k+1, n)`` of every grade-k element: row
        ``[j, a]`` is coordinate j of vertex a of each element, contiguous (the layout of the
        fast kernels, :func:`gather_coordinates_T`)."""
        return gather_coordinates_T(self._vertices, self.cells_T(k))

    def measures(self, k: int | None = None) -> FloatArray:
        """Unsigned measure of every grade-k element (default: top grade)."""
        k = self.max_grade if k is None else int(k)
        if k == 3 and self.dim == 3:
            return np.abs(signed_tet_volumes(self._vertices, self.cells_T(3)))
        return _measure.measure(self.element_coordinates(k))

    def signed_measures(self, k: int | None = None) -> FloatArray:
        """Signed measures for grade k == dim (orientation of each element)."""
        k = self.max_grade if k is None else int(k)
        if k != self.dim:
            raise MeshError(f"signed measures need grade == dim, got grade {k} in {self.dim}D")
        if k == 3:
            # every optimizer step checks these: the coordinate-major kernel is much the faster
            return signed_tet_volumes(self._vertices, self.cells_T(3))
        return _measure.signed_measure(self.element_coordinates(k))

    def orientation(self, k: int | None = None) -> NDArray[np.int8]:
        """Sign (+1/-1, 0 if degenerate) of each top-dimensional element."""
        return np.sign(self.signed_measures(k)).astype(np.int8)

    def inverted(self, reference: Mesh, k: int | None = None) -> BoolArray:
        """Boolean mask: elements whose orientation differs from that in ``reference``.

        Meshes read from files mix orientations, so inversion is a sign change relative to a
        reference state with the same topology, never the raw sign.
        """
        k = self.max_grade if k is None else int(k)
        ref = reference.orientation(k)
        now = self.orientation(k)
        return (now != ref) | (now == 0)

    def bounding_box(self) -> tuple[FloatArray, FloatArray]:
        """``(lower, upper)`` corners of the vertices."""
        return self._vertices.min(axis=0), self._vertices.max(axis=0)

    def __repr__(self) -> str:
        parts = ", ".join(f"{self.count(k)} {_GRADE_PLURALS[k]}" for k in self.grades if k > 0)
        return f"Mesh({self.nv} vertices in {self.dim}D" + (f", {parts}" if parts else "") + ")"
