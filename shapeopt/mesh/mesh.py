"""The simplicial mesh: vertex positions plus elements of each grade, with cached topology."""

import numpy as np

from ..errors import MeshError
from . import measure as _measure
from . import topology as _topology

__all__ = ["Mesh"]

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


class Mesh:
    """A simplicial mesh in 1, 2 or 3 dimensions.

    Parameters
    ----------
    vertices : array_like, shape (nv, dim)
        Vertex positions, ``dim`` in {1, 2, 3}.  A 1D array is read as ``nv`` points on a line.
    cells : array_like or dict, optional
        Elements as integer vertex ids (0-based): either one array of shape ``(n, k+1)``
        (its grade is ``k``) or a dict ``{grade: array}``.  Omitted: a point cloud (grade 0).

    Lower grades are derived on demand (:meth:`add_grade`, or implicitly by :meth:`cells`);
    connectivity is cached until the topology changes.  Vertex positions may be changed in
    place (``mesh.vertices[...] = ...``) or replaced (``mesh.vertices = new``) without
    invalidating the topology.
    """

    def __init__(self, vertices, cells=None):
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
        self._cells = {}
        self._given = set()
        if cells is not None:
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
        self._cache = {}

    # -- basic properties ---------------------------------------------------------------
    @property
    def vertices(self):
        """Vertex positions, float array ``(nv, dim)``."""
        return self._vertices

    @vertices.setter
    def vertices(self, value):
        V = np.asarray(value, dtype=float)
        if V.shape != self._vertices.shape:
            raise MeshError(f"new vertices must have shape {self._vertices.shape}, got {V.shape}")
        self._vertices = np.array(V, dtype=float, order="C")

    @property
    def dim(self):
        """Spatial dimension (number of coordinates per vertex)."""
        return self._vertices.shape[1]

    @property
    def nv(self):
        """Number of vertices."""
        return self._vertices.shape[0]

    @property
    def max_grade(self):
        """The highest grade present (0 for a point cloud)."""
        return max(self._cells)

    @property
    def grades(self):
        """Grades currently stored (given or derived), ascending."""
        return sorted(self._cells)

    def has_grade(self, k):
        return k in self._cells

    def cells(self, k):
        """Grade-k elements ``(n_k, k+1)``; derived from a higher grade if not yet present."""
        k = int(k)
        if k not in self._cells:
            self.add_grade(k)
        return self._cells[k]

    def count(self, k):
        """Number of grade-k elements (derived on demand)."""
        return self.cells(k).shape[0]

    def add_grade(self, k):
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

    def copy(self):
        """A deep copy (vertices and elements); cached topology is shared safely."""
        new = Mesh.__new__(Mesh)
        new._vertices = self._vertices.copy()
        new._cells = {k: v.copy() for k, v in self._cells.items()}
        new._given = set(self._given)
        new._cache = dict(self._cache)  # values are never mutated in place
        return new

    def with_vertices(self, vertices):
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

    # -- connectivity -------------------------------------------------------------------
    def incidence(self, low, high):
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

    def connectivity(self, k, via=None):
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

    def boundary(self, k=None):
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

    # -- geometry -----------------------------------------------------------------------
    def element_coordinates(self, k, ids=None):
        """Stacked coordinates ``(n, k+1, dim)`` of grade-k elements (all, or ``ids``)."""
        cells = self.cells(k)
        if ids is not None:
            cells = cells[ids]
        return self._vertices[cells]

    def measures(self, k=None):
        """Unsigned measure of every grade-k element (default: top grade)."""
        k = self.max_grade if k is None else int(k)
        return _measure.measure(self.element_coordinates(k))

    def signed_measures(self, k=None):
        """Signed measures for grade k == dim (orientation of each element)."""
        k = self.max_grade if k is None else int(k)
        if k != self.dim:
            raise MeshError(f"signed measures need grade == dim, got grade {k} in {self.dim}D")
        return _measure.signed_measure(self.element_coordinates(k))

    def orientation(self, k=None):
        """Sign (+1/-1, 0 if degenerate) of each top-dimensional element."""
        return np.sign(self.signed_measures(k)).astype(np.int8)

    def inverted(self, reference, k=None):
        """Boolean mask: elements whose orientation differs from that in ``reference``.

        Meshes read from files mix orientations, so inversion is a sign change relative to a
        reference state with the same topology, never the raw sign.
        """
        k = self.max_grade if k is None else int(k)
        ref = reference.orientation(k)
        now = self.orientation(k)
        return (now != ref) | (now == 0)

    def bounding_box(self):
        """``(lower, upper)`` corners of the vertices."""
        return self._vertices.min(axis=0), self._vertices.max(axis=0)

    def __repr__(self):
        parts = ", ".join(f"{self.count(k)} {_GRADE_PLURALS[k]}" for k in self.grades if k > 0)
        return f"Mesh({self.nv} vertices in {self.dim}D" + (f", {parts}" if parts else "") + ")"
