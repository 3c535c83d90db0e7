"""The functional protocol: per-element kernels in, totals, gradients and Hessians out.

A functional is an integral over the elements of one grade.  A subclass writes pure,
vectorized kernels that see an :class:`Elements` batch (stacked coordinates ``X`` of shape
``(n, k+1, dim)``, vertex ids, gathered field values and per-element data) and return

* ``element_values(el)`` -> ``(n,)``
* ``element_gradients(el)`` -> ``(values (n,), gradients (n, k+1, dim))``
* ``element_hessians(el)`` -> ``(n, k+1, dim, k+1, dim)`` (optional)
* ``element_packed_hessians(el)`` -> the same, upper entries only, as
  :class:`~shapeopt.functionals.packed.PackedHessians` (optional; the fast exact assembly)
* ``element_field_gradients(el)`` -> one array per field in ``self.fields`` (optional)
* ``element_field_hessians(el)`` -> one array of Hessian blocks per field (optional):
  ``(n, k+1, w, k+1, w)`` for a vertex field with ``w`` numbers per vertex, ``(n, w, w)``
  for a field on the elements themselves

and, where they need them, two kinds of precomputed data:

* ``element_data(mesh, grade)`` -> per-element arrays for the whole grade (reference
  measures, say), sliced to the selection: ``el.data``;
* ``prepare(mesh, grade)`` -> whatever the kernels need that follows from the connectivity
  alone (neighbour lists, index arrays, a default selection).  The base class computes it
  once per mesh topology and keeps it with the mesh under one key, ``(functional, grade)``
  (:meth:`~shapeopt.Mesh.prepared`), so the ``mesh.with_vertices`` copies an optimizer makes
  share it; kernels read it as ``el.prepared`` (for the whole grade, not sliced), and
  functionals that override the public methods call ``self.prepared(mesh)``.  ``prepare``
  must not read the vertex positions.

Arrays that belong to the mesh itself (``mesh.cells_T(k)``, ``mesh.hessian_pattern(k)``,
``mesh.boundary(k)``, ``mesh.oriented_boundary()``, the incidence matrices) are Mesh
methods, cached per topology the same way: a functional never keeps its own cache on the
mesh.

The base class turns those into ``integrand``, ``total``, ``gradient``, ``hessian`` and
``field_gradient``, applies selections, and owns the scatter to vertices
(:mod:`shapeopt.functionals.assemble`).  Kernels never see selections or prefactors.

Functionals that are not sums over elements (all-pairs interactions, say) override the
public methods directly and keep the same signatures.
"""

from __future__ import annotations

import functools
from typing import TYPE_CHECKING, Any, Callable, Iterator, Sequence

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from ..errors import FieldError, FunctionalError, SelectionError
from .._typing import FloatArray, IntArray
from ..mesh.mesh import gather_coordinates_T, kernel_chunk
from ..mesh.scratch import scratch
from . import assemble
from .packed import PackedHessians

if TYPE_CHECKING:
    from ..field import Field
    from ..mesh.mesh import Mesh
    from ..selection import Selection

__all__ = ["Elements", "Functional", "psd_blocks"]

_UNSET = object()


def psd_blocks(blocks: FloatArray) -> FloatArray:
    """Project Hessian blocks ``(n, k+1, dim, k+1, dim)`` onto the PSD cone, element by element
    (one batched symmetric eigendecomposition): each block minus its negative spectral part.

    The Hessian of an energy that does not change when its element is translated maps
    every translation to zero; for such elements the eigenproblem is solved on the
    ``(k+1) dim - dim`` directions orthogonal to translations (9 x 9 instead of 12 x 12 for
    a tetrahedron), which gives the same projection for less.  The other elements (a
    gravity-like term) are decomposed whole."""
    shape = blocks.shape
    n, kp1, dim = shape[:3]
    m = kp1 * dim
    B = blocks.reshape(n, m, m)
    B = 0.5 * (B + B.transpose(0, 2, 1))
    invariant = _translation_invariant(B, kp1, dim) if kp1 > 1 else np.zeros(n, dtype=bool)
    if invariant.all():
        return _without_negative_part(B, _translation_complement(kp1, dim)).reshape(shape)
    if invariant.any():
        B[invariant] = _without_negative_part(B[invariant], _translation_complement(kp1, dim))
        B[~invariant] = _without_negative_part(B[~invariant])
        return B.reshape(shape)
    return _without_negative_part(B).reshape(shape)


def _without_negative_part(B: FloatArray, Q: FloatArray | None = None) -> FloatArray:
    """The symmetric blocks ``B`` ``(n, m, m)`` minus their negative spectral parts, in place.

    With ``Q`` (``(m, r)``, orthonormal columns spanning everything ``B`` acts on) the
    eigenproblem is the ``r x r`` one of ``Q^T B Q``.  Only the negative eigenpairs are used
    (two or three of nine for a swollen gel's tetrahedron), so the correction costs a
    fraction of rebuilding ``V max(w, 0) V^T``, and the positive part is kept as it was."""
    n, m = B.shape[0], B.shape[1]
    if n == 0:
        return B
    if Q is None:
        R = B
    else:
        r = Q.shape[1]
        # Q^T B Q as two long products with the constant Q ((B Q)^T Q = Q^T B Q: B is symmetric)
        BQ = (B.reshape(n * m, m) @ Q).reshape(n, m, r)
        R = (BQ.transpose(0, 2, 1).reshape(n * r, m) @ Q).reshape(n, r, r)
    w, U = np.linalg.eigh(R)
    k = int(np.count_nonzero(w < 0.0, axis=1).max())  # eigh sorts ascending: negatives first
    if k == 0:
        return B
    wn = np.minimum(w[:, :k], 0.0)
    Un = U[:, :, :k]  # (n, r, k)
    # V = Q U, built as (n, k, m) rows with one matrix product
    VT = Un.transpose(0, 2, 1) if Q is None else (Un.transpose(0, 2, 1).reshape(n * k, -1) @ Q.T).reshape(n, k, m)
    B -= np.matmul(VT.transpose(0, 2, 1) * wn[:, None, :], VT)
    return B


def _translation_invariant(B: FloatArray, kp1: int, dim: int) -> NDArray[np.bool_]:
    """Which symmetric ``(m, m)`` element blocks map every rigid translation to zero (to
    round-off, 1e-10 of the block's largest entry)."""
    n, m = B.shape[0], B.shape[1]
    T = np.tile(np.eye(dim), (kp1, 1))
    image = np.abs(B.reshape(n * m, m) @ T).reshape(n, -1).max(axis=1)
    flat = B.reshape(n, -1)
    scale = np.maximum(flat.max(axis=1), -flat.min(axis=1))  # max |B| without a block-sized temporary
    return image <= 1e-10 * scale


@functools.lru_cache(maxsize=None)
def _translation_complement(kp1: int, dim: int) -> FloatArray:
    """An orthonormal basis ``(m, m - dim)`` of the directions of ``kp1`` vertices in
    ``dim`` dimensions that are orthogonal to all rigid translations."""
    T = np.tile(np.eye(dim), (kp1, 1)) / np.sqrt(kp1)
    w, V = np.linalg.eigh(np.eye(kp1 * dim) - T @ T.T)
    Q = np.ascontiguousarray(V[:, w > 0.5])
    Q.flags.writeable = False
    return Q


class Elements:
    """A batch of grade-k elements as a kernel sees it.

    ``X`` ``(n, k+1, dim)`` and the coordinate-major ``XT`` ``(dim, k+1, n)`` are gathered on
    first use, and ``prepared`` (the functional's per-topology data) is fetched on first use,
    so a kernel pays only for what it reads.
    """

    def __init__(
        self,
        mesh: Mesh,
        grade: int,
        ids: IntArray,
        cells: IntArray,
        fields: tuple[NDArray[Any], ...] = (),
        data: dict[str, NDArray[Any]] | None = None,
        cells_T: IntArray | None = None,
        prepare: Callable[[], Any] | None = None,
        vertices_T: FloatArray | None = None,
    ) -> None:
        self.mesh: Mesh = mesh
        self.grade: int = grade
        self.ids: IntArray = ids  # (n,) element ids within the grade
        self.cells: IntArray = cells  # (n, k+1) vertex ids
        self.fields: tuple[NDArray[Any], ...] = fields  # per field: (n, k+1, *shape) vertex fields, (n, *shape) grade-k fields
        self.data: dict[str, NDArray[Any]] = {} if data is None else data  # per-element arrays restricted to ids
        self._cells_T = cells_T
        self._prepare = prepare  # () -> the functional's prepared data
        self._prepared: Any = _UNSET
        self._X: FloatArray | None = None
        self._XT: FloatArray | None = None
        self._vertices_T = vertices_T  # mesh.vertices.T contiguous, when the chunks of one batch share it

    @property
    def prepared(self) -> Any:
        """What the functional's ``prepare`` step gave for this mesh's topology (``None``
        without one); for the whole grade, whatever the selection."""
        if self._prepared is _UNSET:
            self._prepared = None if self._prepare is None else self._prepare()
        return self._prepared

    @property
    def n(self) -> int:
        return self.ids.shape[0]

    @property
    def cells_T(self) -> IntArray:
        """``cells.T`` as a contiguous ``(k+1, n)`` array."""
        if self._cells_T is None:
            self._cells_T = np.ascontiguousarray(self.cells.T)
        return self._cells_T

    @property
    def X(self) -> FloatArray:
        """Stacked coordinates ``(n, k+1, dim)``."""
        if self._X is None:
            self._X = self.mesh.vertices[self.cells]
        return self._X

    @property
    def XT(self) -> FloatArray:
        """Coordinate-major coordinates ``(dim, k+1, n)``: ``XT[j, a]`` is coordinate j of
        vertex a of every element, contiguous."""
        if self._XT is None:
            self._XT = gather_coordinates_T(self.mesh.vertices, self.cells_T, self._vertices_T)
        return self._XT

    def scratch_XT(self) -> FloatArray:
        """:attr:`XT` for a kernel that is done with the coordinates before it returns: when
        they have not been gathered yet, gathered into this thread's scratch array
        (:mod:`shapeopt.mesh.scratch`: reused from call to call, so large batches do not
        fault fresh pages in every call) and not kept by the batch."""
        if self._XT is not None:
            return self._XT
        dim = self.mesh.vertices.shape[1]
        out = scratch("element coordinates", (dim,) + self.cells_T.shape)
        return gather_coordinates_T(self.mesh.vertices, self.cells_T, self._vertices_T, out=out)

    def chunks(self, size: int) -> Iterator[tuple[slice, Elements]]:
        """The batch as consecutive batches of at most ``size`` elements, with the slice of
        this batch each covers: ``(part, chunk)`` pairs (views of this one's ids, cells,
        fields and data; coordinates gathered per chunk).  A batch of at most ``size``
        elements is its own one chunk."""
        if self.n <= size:
            yield slice(0, self.n), self
            return
        cells_T = self.cells_T
        vertices_T = np.ascontiguousarray(self.mesh.vertices.T)
        for lo in range(0, self.n, size):
            part = slice(lo, min(lo + size, self.n))
            yield part, Elements(self.mesh, self.grade, self.ids[part], self.cells[part],
                                 fields=tuple(f[part] for f in self.fields),
                                 data={key: value[part] for key, value in self.data.items()},
                                 cells_T=cells_T[:, part], prepare=self._prepare, vertices_T=vertices_T)


class Functional:
    """Base class of every functional (built-in or plugin).

    Class attributes a subclass may set:

    ``grade``
        the grade it integrates over; ``None`` means the mesh's top grade.
    ``fields``
        the :class:`~shapeopt.Field` objects the integrand depends on: a tuple, empty by
        default (a class attribute, so a subclass's ``__init__`` need not call the base's); a
        functional of fields sets ``self.fields = (field,)`` in its own.
    ``elementwise``
        True when ``element_values`` computes every element from that element's own rows of
        the batch alone (coordinates, vertex ids, fields, ``data``; not ``prepared`` data
        for the whole grade) and warns of nothing: :meth:`total` may then evaluate a large
        batch in chunks (:func:`~shapeopt.mesh.mesh.kernel_chunk`), whose temporaries stay
        in the cache instead of being allocated (and page-faulted) at the size of the mesh.
        False by default.
    """

    grade: int | None = None
    elementwise: bool = False
    fields: tuple[Field, ...] = ()

    # -- what a subclass provides -------------------------------------------------------
    def element_values(self, el: Elements) -> FloatArray:
        return self.element_gradients(el)[0]

    def element_gradients(self, el: Elements) -> tuple[FloatArray, FloatArray]:
        raise FunctionalError(f"{type(self).__name__} does not provide a gradient kernel")

    def element_hessians(self, el: Elements) -> FloatArray:
        raise FunctionalError(f"{type(self).__name__} has no Hessian; use a gradient-based method")

    def element_packed_hessians(self, el: Elements) -> PackedHessians | None:
        """Optional fast path: the same Hessians as :meth:`element_hessians`, upper entries
        only (:class:`~shapeopt.functionals.packed.PackedHessians`), or None where the
        kernel has none for this batch.  Used for the exact Hessian (:meth:`exact_element_hessians`)."""
        return None

    def element_field_gradients(self, el: Elements) -> Sequence[FloatArray]:
        raise FunctionalError(f"{type(self).__name__} does not depend on a field")

    def element_field_hessians(self, el: Elements) -> Sequence[FloatArray]:
        raise FunctionalError(f"{type(self).__name__} has no field Hessian; use a gradient-based method")

    def element_data(self, mesh: Mesh, grade: int) -> dict[str, NDArray[Any]]:
        """Per-element arrays for the whole grade (e.g. reference measures); sliced to the
        selection before the kernels see them."""
        return {}

    def prepare(self, mesh: Mesh, grade: int) -> Any:
        """Data that follows from the connectivity alone (``None``: nothing to prepare).

        Called once per mesh topology by :meth:`prepared`; must not read the vertex positions
        (the result is shared by every mesh with this topology) and is never changed in place.
        """
        return None

    def default_selection(self, mesh: Mesh) -> Selection | None:
        """Selection used when none is given (``None``: every element)."""
        return None

    @property
    def has_hessian(self) -> bool:
        """Whether an exact Hessian is available."""
        own = type(self).element_hessians is not Functional.element_hessians
        return own or type(self).hessian is not Functional.hessian

    @property
    def has_field_hessian(self) -> bool:
        """Whether an exact Hessian with respect to the field values is available."""
        own = type(self).element_field_hessians is not Functional.element_field_hessians
        return own or type(self).field_hessian is not Functional.field_hessian

    # -- the machinery ------------------------------------------------------------------
    def prepared(self, mesh: Mesh, grade: int | None = None) -> Any:
        """This functional's :meth:`prepare` result for ``mesh``'s topology, computed once
        and kept with the mesh (:meth:`shapeopt.Mesh.prepared`).  ``grade`` defaults to
        :meth:`element_grade`."""
        k = self.element_grade(mesh) if grade is None else int(grade)
        return mesh.prepared(self, k)

    def element_grade(self, mesh: Mesh) -> int:
        """The grade this functional integrates over on ``mesh``."""
        k = mesh.max_grade if self.grade is None else int(self.grade)
        if k > mesh.max_grade:
            raise FunctionalError(
                f"{type(self).__name__} integrates over grade-{k} elements, but this mesh's highest "
                f"grade is {mesh.max_grade} ({mesh!r})"
            )
        return k

    def _selected_ids(self, mesh, k, selection):
        if selection is None:
            selection = self.default_selection(mesh)
        if selection is None:
            return None
        if selection.mesh is not mesh and selection.mesh.nv != mesh.nv:
            raise SelectionError("the selection belongs to a different mesh")
        return selection.ids(k)

    def elements(self, mesh: Mesh, selection: Selection | None = None) -> Elements:
        """The :class:`Elements` batch for ``mesh`` restricted to ``selection``."""
        k = self.element_grade(mesh)
        ids = self._selected_ids(mesh, k, selection)
        all_cells = mesh.cells(k)
        if ids is None:
            ids = np.arange(all_cells.shape[0])
            cells = all_cells
            cells_T = mesh.cells_T(k)
            data = self.element_data(mesh, k)
        else:
            cells = all_cells[ids]
            cells_T = None
            data = {key: value[ids] for key, value in self.element_data(mesh, k).items()}
        fields = tuple(self._gather_field(f, mesh, k, cells, ids) for f in self.fields)
        return Elements(mesh, k, ids, cells, fields=fields, data=data, cells_T=cells_T,
                        prepare=lambda: self.prepared(mesh, k))

    @staticmethod
    def _gather_field(f, mesh, k, cells, ids):
        if f.grade == 0:
            if f.values.shape[0] != mesh.nv:
                raise FieldError(f"vertex field has {f.values.shape[0]} values, the mesh has {mesh.nv} vertices")
            return f.values[cells]
        if f.grade == k:
            return f.values[ids]
        raise FieldError(f"a grade-{f.grade} field cannot be used by a functional on grade {k}")

    # -- public API ---------------------------------------------------------------------
    def integrand(self, mesh: Mesh, selection: Selection | None = None) -> FloatArray:
        """One value per grade-k element (zero outside the selection)."""
        el = self.elements(mesh, selection)
        return assemble.scatter_element_values(el.ids, self.element_values(el), mesh.count(el.grade))

    def total(self, mesh: Mesh, selection: Selection | None = None) -> float:
        """The functional's value: the sum of its integrand."""
        el = self.elements(mesh, selection)
        if self.elementwise:
            # in the kernels' chunks (kernel_chunk), whose temporaries stay in the cache: larger
            # chunks were slower (docs/speed-accuracy.md)
            return float(sum(np.sum(self.element_values(chunk)) for _, chunk in el.chunks(kernel_chunk(el.n))))
        return float(np.sum(self.element_values(el)))

    def value_and_gradient(self, mesh: Mesh, selection: Selection | None = None) -> tuple[float, FloatArray]:
        """``(total, gradient)`` in one pass; gradient has the shape of ``mesh.vertices``."""
        el = self.elements(mesh, selection)
        values, grads = self.element_gradients(el)
        g = assemble.scatter_gradient(el.cells, grads, mesh.nv, cells_T=el.cells_T)
        return float(np.sum(values)), g

    def gradient(self, mesh: Mesh, selection: Selection | None = None) -> FloatArray:
        """d total / d vertex positions, shape ``(nv, dim)``."""
        return self.value_and_gradient(mesh, selection)[1]

    def hessian(self, mesh: Mesh, selection: Selection | None = None, psd: bool = False) -> sp.csr_matrix:
        """Sparse ``(nv*dim, nv*dim)`` Hessian, vertex-major.

        With ``psd=True`` every element's block is projected onto the positive semidefinite
        cone first (negative eigenvalues set to zero), so the sum is positive semidefinite:
        the convex model Newton falls back on where the exact Hessian is indefinite.
        """
        el = self.elements(mesh, selection)
        blocks = psd_blocks(self.element_hessians(el)) if psd else self.exact_element_hessians(el)
        pattern = mesh.hessian_pattern(el.grade) if el.cells is mesh.cells(el.grade) else None
        return assemble.scatter_hessian(el.cells, blocks, mesh.nv, pattern=pattern)

    def exact_element_hessians(self, el: Elements) -> FloatArray | PackedHessians:
        """The batch's exact Hessians in the cheapest form the kernels give: packed where
        :meth:`element_packed_hessians` has them, whole blocks otherwise (what the scatter
        takes; not meant to be overridden)."""
        packed = self.element_packed_hessians(el)
        return self.element_hessians(el) if packed is None else packed

    def field_index(self, field: Field) -> int:
        """Position of ``field`` in ``self.fields`` (the kernels' per-field outputs follow it)."""
        for index, f in enumerate(self.fields):
            if f is field:
                return index
        raise FieldError(f"{type(self).__name__} does not depend on this field")

    def field_gradient(self, mesh: Mesh, field: Field, selection: Selection | None = None) -> FloatArray:
        """d total / d field values, shape of ``field.values``."""
        index = self.field_index(field)
        el = self.elements(mesh, selection)
        grads = self.element_field_gradients(el)[index]
        if field.grade == 0:
            return assemble.scatter_values(el.cells, grads, mesh.nv)
        return assemble.scatter_element_values(el.ids, grads, field.values.shape[0])

    def field_hessian(self, mesh: Mesh, field: Field, selection: Selection | None = None, psd: bool = False) -> sp.csr_matrix:
        """Sparse Hessian with respect to ``field``'s values (flattened, element-major);
        ``psd=True`` projects every element's block onto the PSD cone first."""
        index = self.field_index(field)
        el = self.elements(mesh, selection)
        blocks = self.element_field_hessians(el)[index]
        if field.grade == 0:
            blocks = blocks.reshape(el.n, el.cells.shape[1], field.values[0].size, el.cells.shape[1], -1)
            cells, count = el.cells, mesh.nv
        else:
            blocks = blocks.reshape(el.n, 1, field.values[0].size, 1, -1)
            cells, count = el.ids[:, None], mesh.count(field.grade)
        if psd:
            blocks = psd_blocks(blocks)
        return assemble.scatter_hessian(cells, blocks, count)

    def __repr__(self) -> str:
        params = {k: v for k, v in vars(self).items() if not k.startswith("_") and k != "fields"}
        inner = ", ".join(f"{k}={v!r}" for k, v in params.items() if np.ndim(v) == 0)
        return f"{type(self).__name__}({inner})"
