"""Element Hessians stored by their upper triangle, entry by entry: the fast exact assembly.

An element Hessian ``(k+1, dim, k+1, dim)`` is symmetric, so only its *upper entries* are
kept: every entry ``(a, i, b, j)`` of a vertex pair ``a < b`` and, of the diagonal vertex
blocks ``a == b``, the entries ``i <= j`` (78 of the 144 of a tetrahedron in 3D).  They are
stored *entry-major in chunks* of :data:`CHUNK` elements: entry ``r`` of elements
``c*CHUNK ... (c+1)*CHUNK - 1`` is one contiguous row, so a kernel writes each entry for a
whole chunk with one vectorized operation on long rows (the layout numpy is fast on), while
the scatter still reads the elements of a chunk together (the locality the sparse data
needs).  Elements past the last whole chunk form one shorter chunk.

The scatter (:func:`shapeopt.functionals.assemble.scatter_hessian`) sums the upper entries
into the CSR pattern and adds the transpose: ``H = S + S^T`` with the diagonal counted once.
Against the full ``(n, 144)`` blocks the kernel writes half as much and the scatter reads 78
entries per tetrahedron instead of 144; adding the transpose afterwards costs less than the
entries it saves (the measurements: docs/speed-accuracy.md).

Kernels build one with :meth:`PackedHessians.empty` and the two operations every Hessian
here is made of, :meth:`~PackedHessians.add_outer` (``s g g^T`` for a per-element gradient
``g``) and :meth:`~PackedHessians.add_linear` (entries linear in per-element coefficients,
through a constant basis); :meth:`~PackedHessians.full` unpacks to the ``(n, k+1, dim,
k+1, dim)`` blocks everything else reads.
"""

from __future__ import annotations

import functools
from typing import TYPE_CHECKING, Any, cast

import numpy as np
from numpy.typing import NDArray

from .._typing import FloatArray, IntArray

if TYPE_CHECKING:  # annotations only: the mesh caches the pattern the scatter fills
    from ..mesh.mesh import HessianPattern

__all__ = ["CHUNK", "PackedHessians", "upper_entries"]

CHUNK = 2048
"""Elements per chunk: a chunk's entry rows (78 x 2048 doubles for tetrahedra, 1.2 MB) stay in
the core's cache while the scatter reads them; the time hardly depends on the size around it
(docs/speed-accuracy.md)."""


@functools.lru_cache(maxsize=None)
def upper_entries(kp1: int, dim: int) -> tuple[IntArray, IntArray, IntArray]:
    """The upper entries of a ``(kp1 dim) x (kp1 dim)`` element Hessian in packed order:
    ``(flat, mirror_flat, is_diagonal)``, where ``flat`` are their positions ``(a dim + i)
    (kp1 dim) + b dim + j`` in the flattened block, ``mirror_flat`` the positions of their
    transposes, and ``is_diagonal`` marks ``a == b and i == j``."""
    a, i, b, j = (x.ravel() for x in np.meshgrid(range(kp1), range(dim), range(kp1), range(dim), indexing="ij"))
    keep = (a < b) | ((a == b) & (i <= j))
    m = kp1 * dim
    rows, cols = (a * dim + i)[keep], (b * dim + j)[keep]
    flat, mirror = rows * m + cols, cols * m + rows
    for arr in (flat, mirror):
        arr.setflags(write=False)
    diagonal = rows == cols
    diagonal.setflags(write=False)
    return flat, mirror, diagonal


class PackedHessians:
    """Upper entries of ``n`` element Hessians ``(kp1, dim, kp1, dim)``, chunked entry-major.

    ``data`` is one flat array; :attr:`parts` views it as ``(chunks, m, C)`` arrays (the
    whole chunks, then the shorter last one), ``m`` the number of upper entries.  ``written``
    says whether ``data`` holds values already (False: the first add writes, not adds).
    :meth:`split` views any per-element array ``(..., n)`` the same way, part by part, so a
    kernel's operations on whole parts line up with the entries.
    """

    def __init__(self, n: int, kp1: int, dim: int, data: FloatArray, chunk: int = CHUNK, written: bool = True) -> None:
        self.n, self.kp1, self.dim, self.chunk = int(n), int(kp1), int(dim), int(chunk)
        self.entries = upper_entries(self.kp1, self.dim)[0]
        self.m = self.entries.size
        if data.shape != (self.m * self.n,):
            raise ValueError(f"packed Hessians of {n} elements need {self.m * self.n} numbers, got {data.shape}")
        self.data = data
        self._bounds = _chunk_bounds(self.n, self.chunk)
        self.parts: list[FloatArray] = [
            data[lo * self.m:hi * self.m].reshape((hi - lo) // c, self.m, c) for lo, hi, c in self._bounds
        ]
        self._fresh = not written  # no entry written yet: the first add writes instead of adding

    @classmethod
    def from_full(cls, blocks: FloatArray, chunk: int = CHUNK) -> PackedHessians:
        """Pack whole (symmetric) blocks ``(n, kp1, dim, kp1, dim)``."""
        n, kp1, dim = blocks.shape[:3]
        flat = upper_entries(kp1, dim)[0]
        return cls(n, kp1, dim, _pack(blocks.reshape(n, -1)[:, flat], chunk), chunk)

    @classmethod
    def empty(cls, n: int, kp1: int, dim: int) -> PackedHessians:
        """Uninitialised storage for a kernel to fill (its first :meth:`add_outer` or
        :meth:`add_linear` writes every entry)."""
        m = upper_entries(kp1, dim)[0].size
        return cls(n, kp1, dim, np.empty(m * n), chunk=CHUNK, written=False)

    @property
    def written(self) -> bool:
        """Whether every entry holds a value (False until the first add of an :meth:`empty` one)."""
        return not self._fresh

    def section(self, part: slice) -> PackedHessians:
        """The elements ``part`` (a slice starting at a multiple of the chunk size) as packed
        Hessians of their own, sharing this one's storage: a kernel working through the batch
        in chunks fills it section by section (each section's first add writes).  Mark the
        whole written with :meth:`mark_written` when every section is."""
        lo, hi, _ = part.indices(self.n)
        if lo % self.chunk or part.step not in (None, 1):
            raise ValueError(f"a section of packed Hessians starts at a multiple of {self.chunk} elements, not {lo}")
        return PackedHessians(hi - lo, self.kp1, self.dim, self.data[lo * self.m:hi * self.m], self.chunk,
                              written=self.written)

    def mark_written(self) -> None:
        """Say that every entry holds a value (its sections wrote them)."""
        self._fresh = False

    def split(self, rows: FloatArray) -> list[FloatArray]:
        """Views of per-element values ``(..., n)`` as ``(..., chunks, C)``, one per part."""
        return [rows[..., lo:hi].reshape(rows.shape[:-1] + ((hi - lo) // c, c)) for lo, hi, c in self._bounds]

    def add_outer(self, g: FloatArray, scale: FloatArray) -> None:
        """Add ``scale[e] g_e g_e^T`` for per-element gradients ``g`` ``(k+1, dim, n)`` (any
        strided view: a coordinate-major ``(dim, k+1, n)`` array transposed is read in place)
        and per-element ``scale`` ``(n,)``."""
        a, i = np.divmod(self.entries // (self.kp1 * self.dim), self.dim)
        b, j = np.divmod(self.entries % (self.kp1 * self.dim), self.dim)
        scaled = g * scale
        for out, gp, sp_ in zip(self.parts, self.split(g), self.split(scaled)):
            if self._fresh:
                for r in range(self.m):
                    np.multiply(sp_[a[r], i[r]], gp[b[r], j[r]], out=out[:, r])
            else:
                tmp = np.empty(out.shape[::2])  # (chunks, C)
                for r in range(self.m):
                    np.multiply(sp_[a[r], i[r]], gp[b[r], j[r]], out=tmp)
                    out[:, r] += tmp
        self._fresh = False

    def add_linear(self, basis: FloatArray, coefficients: FloatArray) -> None:
        """Add entries linear in per-element coefficients: ``basis`` ``(K, (k+1 dim)^2)`` maps
        coefficients ``(K, n)`` to the flattened block (only its upper entries are used)."""
        B = np.ascontiguousarray(basis[:, self.entries].T)  # (m, K)
        for out, coef in zip(self.parts, self.split(coefficients)):
            if self._fresh:
                for c in range(out.shape[0]):
                    np.matmul(B, coef[:, c], out=out[c])
            else:
                tmp = np.empty(out.shape[1:])
                for c in range(out.shape[0]):
                    np.matmul(B, coef[:, c], out=tmp)
                    out[c] += tmp
        self._fresh = False

    def __mul__(self, factor: float) -> PackedHessians:
        return PackedHessians(self.n, self.kp1, self.dim, self.data * factor, self.chunk)

    __rmul__ = __mul__

    def __add__(self, other: PackedHessians) -> PackedHessians:
        self._check_compatible(other)
        return PackedHessians(self.n, self.kp1, self.dim, self.data + other.data, self.chunk)

    def __iadd__(self, other: PackedHessians) -> PackedHessians:
        self._check_compatible(other)
        self.data += other.data
        return self

    def _check_compatible(self, other):
        if (self.n, self.kp1, self.dim, self.chunk) != (other.n, other.kp1, other.dim, other.chunk):
            raise ValueError("packed Hessians of different elements cannot be added")

    def full(self) -> FloatArray:
        """The whole blocks, ``(n, kp1, dim, kp1, dim)``."""
        source = _full_from_upper(self.kp1, self.dim)
        out = np.empty((self.n, source.size))
        for (lo, hi, c), part in zip(self._bounds, self.parts):
            whole = np.take(part, source, axis=1)  # (chunks, m_full, C), entry-major
            out[lo:hi].reshape(part.shape[0], c, source.size)[...] = whole.transpose(0, 2, 1)
        return out.reshape(self.n, self.kp1, self.dim, self.kp1, self.dim)

    def scatter(self, pattern: HessianPattern) -> FloatArray:
        """CSR data of the assembled Hessian on ``pattern`` (the pattern of these elements)."""
        slots = pattern.derived(("packed", self.chunk), lambda: _packed_slots(pattern, self))
        S = cast("FloatArray", np.bincount(slots, weights=self.data, minlength=pattern.nnz))  # weighted: float
        mirror, diagonal = pattern.transpose_slots()
        data: FloatArray = np.take(S, mirror)
        data += S
        data[diagonal] = S[diagonal]
        return data


@functools.lru_cache(maxsize=None)
def _full_from_upper(kp1: int, dim: int) -> IntArray:
    """For every entry of the flattened block, the packed entry holding it (or its transpose)."""
    flat, mirror, _ = upper_entries(kp1, dim)
    source = np.empty((kp1 * dim) ** 2, dtype=np.intp)
    source[mirror] = np.arange(flat.size)
    source[flat] = np.arange(flat.size)
    source.setflags(write=False)
    return source


def _chunk_bounds(n: int, chunk: int) -> list[tuple[int, int, int]]:
    """``(first, stop, chunk size)`` of the whole chunks together and of the shorter last one."""
    whole = (n // chunk) * chunk
    return [(lo, hi, c) for lo, hi, c in ((0, whole, chunk), (whole, n, n - whole)) if hi > lo]


def _pack(values: NDArray[Any], chunk: int) -> NDArray[Any]:
    """Per-element rows ``(n, m)`` (any dtype) in the packed order, flat."""
    n, m = values.shape
    out = np.empty(n * m, dtype=values.dtype)
    for lo, hi, c in _chunk_bounds(n, chunk):
        out[lo * m:hi * m].reshape((hi - lo) // c, m, c)[...] = values[lo:hi].reshape((hi - lo) // c, c, m).transpose(0, 2, 1)
    return out


def _packed_slots(pattern: HessianPattern, packed: PackedHessians) -> IntArray:
    """CSR positions of the upper entries, in the packed order of ``packed``."""
    m_full = (packed.kp1 * packed.dim) ** 2
    if pattern.n_blocks != packed.n or pattern.slots.size != m_full * packed.n:
        raise ValueError("the Hessian pattern belongs to other elements")
    return _pack(pattern.slots.reshape(packed.n, m_full)[:, packed.entries], packed.chunk)
