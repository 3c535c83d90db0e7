"""The one place where per-element results become per-vertex arrays and sparse matrices."""

from __future__ import annotations

from typing import TYPE_CHECKING, cast

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike

from .._typing import FloatArray, IntArray
from .packed import PackedHessians

if TYPE_CHECKING:  # annotations only: the mesh caches the pattern the scatter fills
    from ..mesh.mesh import HessianPattern

__all__ = ["dof_index", "element_jacobian", "scatter_element_values", "scatter_gradient", "scatter_hessian",
           "scatter_values"]


def dof_index(cells: IntArray, dim: int) -> IntArray:
    """Flat vertex-major degree-of-freedom ids ``v*dim + j``, shape ``(n, k+1, dim)``."""
    return cells[:, :, None] * dim + np.arange(dim)


def scatter_gradient(
    cells: IntArray, grads: FloatArray, nv: int, cells_T: IntArray | None = None, by_slot: bool = False
) -> FloatArray:
    """Sum element gradients ``(n, k+1, dim)`` onto vertices: returns ``(nv, dim)``.

    ``grads`` may be any strided view of that shape; a coordinate-major one (the transpose of
    a contiguous ``(dim, k+1, n)`` array, as the fast kernels return) is scattered row by row
    without a copy, using ``cells_T`` (``cells.T`` contiguous) when given.

    ``by_slot=True`` sums each local vertex slot ``a`` with its own bincount and adds the
    ``k+1`` partial sums in slot order.  The result is the same up to rounding; for
    two-vertex elements with gradients ``(f, -f)`` it rounds exactly as
    ``bincount(i, f) - bincount(j, f)``, which is what ``shapeopt_hydrogel``'s
    ``PairwisePotential`` has always computed: the Thomson bead placement it drives has
    rotationally degenerate minima, so a change in the last bit of a gradient moves the beads.
    """
    dim = grads.shape[-1]
    if by_slot:
        out = np.zeros((nv, dim))
        for a in range(cells.shape[1]):
            for j in range(dim):
                out[:, j] += np.bincount(cells[:, a], weights=grads[:, a, j], minlength=nv)
        return out
    GT = grads.transpose(2, 1, 0)
    if GT.flags.c_contiguous:
        index = (np.ascontiguousarray(cells.T) if cells_T is None else cells_T).ravel()
        out = np.empty((nv, dim))
        for j in range(dim):
            out[:, j] = np.bincount(index, weights=GT[j].ravel(), minlength=nv)
        return out
    index = dof_index(cells, dim)
    flat = np.bincount(index.ravel(), weights=np.ascontiguousarray(grads).ravel(), minlength=nv * dim)
    return cast("FloatArray", flat.reshape(nv, dim))  # a weighted bincount is float


def element_jacobian(cells: IntArray, grads: FloatArray, n_columns: int, width: int | None = None) -> sp.csr_matrix:
    """Sparse ``(n, n_columns)`` matrix whose row ``e`` is element ``e``'s gradient
    ``grads[e]`` (``(k+1, width)`` per element) placed at its vertices' entries
    ``v*width + j``: the Jacobian of per-element values, one row per element."""
    n = cells.shape[0]
    width = grads.shape[-1] if width is None else width
    cols = dof_index(cells, width).reshape(n, -1)
    rows = np.repeat(np.arange(n), cols.shape[1])
    return sp.csr_matrix((grads.reshape(n, -1).ravel(), (rows, cols.ravel())), shape=(n, n_columns))


def _scatter_rows(rows, values, n):
    """Sum ``values`` ``(*rows.shape, *shape)`` into rows ``rows`` of an ``(n, *shape)`` zero array."""
    shape = values.shape[rows.ndim:]
    width = int(np.prod(shape)) if shape else 1
    index = (rows.reshape(-1, 1) * width + np.arange(width)).ravel()
    flat = np.bincount(index, weights=values.reshape(-1), minlength=n * width)
    return flat.reshape((n,) + shape)


def scatter_values(cells: IntArray, values: FloatArray, nv: int) -> FloatArray:
    """Sum per-element-vertex values ``(n, k+1, *shape)`` onto vertices: ``(nv, *shape)``."""
    return _scatter_rows(cells, values, nv)


def scatter_element_values(ids: ArrayLike, values: ArrayLike, n: int) -> FloatArray:
    """Per-element values ``(m, *shape)`` of the grade-k elements ``ids`` as an array over the
    whole grade, ``(n, *shape)``: zero for the elements not in ``ids`` (a repeated id sums)."""
    return _scatter_rows(np.asarray(ids), np.asarray(values, dtype=float), n)


def scatter_hessian(
    cells: IntArray,
    blocks: FloatArray | PackedHessians,
    nv: int,
    dim: int | None = None,
    pattern: HessianPattern | None = None,
    by_slot: bool = False,
) -> sp.csr_matrix:
    """Assemble Hessian blocks ``(n, k+1, dim, k+1, dim)`` into a sparse CSR matrix of size
    ``(nv*dim, nv*dim)``, vertex-major, duplicates summed.  ``blocks`` may also be
    :class:`~shapeopt.functionals.packed.PackedHessians` (the upper entries only), scattered
    with their own slots and the transpose added when ``pattern`` is given.  ``pattern`` may pass the
    :class:`~shapeopt.mesh.mesh.HessianPattern` of these cells (``mesh.hessian_pattern(k)``
    when they are all the grade-k elements): the blocks are then summed into its CSR data
    with one bincount.

    ``by_slot=True`` lists the entries grouped by slot pair rather than element by element:
    every element's diagonal blocks ``(a, a)`` first, then the off-diagonal ones ``(a, b)``
    in row-major order.  scipy sums duplicates in an order that follows the input, so this
    fixes the rounding the pair potential's Hessian has always had (see
    :func:`scatter_gradient` for why the bead placement needs that).
    """
    if isinstance(blocks, PackedHessians):
        if pattern is not None:
            return pattern.csr(blocks.scatter(pattern))
        blocks = blocks.full()
    if pattern is not None:
        return pattern.csr(np.bincount(pattern.slots, weights=blocks.reshape(-1), minlength=pattern.nnz))
    n, kp1, d = blocks.shape[:3]
    dim = d if dim is None else dim
    if by_slot:
        slots = [(a, a) for a in range(kp1)] + [(a, b) for a in range(kp1) for b in range(kp1) if a != b]
        dofs = dof_index(cells, d)
        rows = np.concatenate([np.repeat(dofs[:, a], d, axis=1).ravel() for a, _ in slots])
        cols = np.concatenate([np.tile(dofs[:, b], (1, d)).ravel() for _, b in slots])
        values = np.concatenate([blocks[:, a, :, b].ravel() for a, b in slots])
        return sp.coo_matrix((values, (rows, cols)), shape=(nv * dim, nv * dim)).tocsr()
    m = kp1 * d
    idx = dof_index(cells, d).reshape(n, m)
    rows = np.repeat(idx, m, axis=1).ravel()
    cols = np.tile(idx, (1, m)).ravel()
    H = sp.coo_matrix((blocks.reshape(-1), (rows, cols)), shape=(nv * dim, nv * dim))
    return H.tocsr()
