"""The one place where per-element results become per-vertex arrays and sparse matrices."""

import numpy as np
import scipy.sparse as sp

__all__ = ["HessianPattern", "dof_index", "scatter_gradient", "scatter_hessian", "scatter_values"]


def dof_index(cells, dim):
    """Flat vertex-major degree-of-freedom ids ``v*dim + j``, shape ``(n, k+1, dim)``."""
    return cells[:, :, None] * dim + np.arange(dim)


def scatter_gradient(cells, grads, nv, cells_T=None):
    """Sum element gradients ``(n, k+1, dim)`` onto vertices: returns ``(nv, dim)``.

    ``grads`` may be any strided view of that shape; a coordinate-major one (the transpose of
    a contiguous ``(dim, k+1, n)`` array, as the fast kernels return) is scattered row by row
    without a copy, using ``cells_T`` (``cells.T`` contiguous) when given.
    """
    dim = grads.shape[-1]
    GT = grads.transpose(2, 1, 0)
    if GT.flags.c_contiguous:
        index = (np.ascontiguousarray(cells.T) if cells_T is None else cells_T).ravel()
        out = np.empty((nv, dim))
        for j in range(dim):
            out[:, j] = np.bincount(index, weights=GT[j].ravel(), minlength=nv)
        return out
    index = dof_index(cells, dim)
    flat = np.bincount(index.ravel(), weights=np.ascontiguousarray(grads).ravel(), minlength=nv * dim)
    return flat.reshape(nv, dim)


def scatter_values(cells, values, nv):
    """Sum per-element-vertex values ``(n, k+1, *shape)`` onto vertices: ``(nv, *shape)``."""
    shape = values.shape[2:]
    width = int(np.prod(shape)) if shape else 1
    index = (cells[:, :, None] * width + np.arange(width)).ravel()
    flat = np.bincount(index, weights=values.reshape(-1), minlength=nv * width)
    return flat.reshape((nv,) + shape)


class HessianPattern:
    """The sparsity pattern of a Hessian assembled from blocks on fixed ``cells``.

    Built once per topology (it sorts every block entry into CSR order); each assembly is
    then a single ``np.bincount`` into the CSR data array, several times faster than
    building a COO matrix and converting it.
    """

    def __init__(self, cells, nv, dim):
        n, kp1 = cells.shape
        m = kp1 * dim
        self.shape = (nv * dim, nv * dim)
        self.n_blocks = n
        idx = dof_index(cells, dim).reshape(n, m)
        rows = np.repeat(idx, m, axis=1).ravel()
        cols = np.tile(idx, (1, m)).ravel()
        structure = sp.coo_matrix((np.ones(rows.size), (rows, cols)), shape=self.shape).tocsr()
        structure.sort_indices()
        self.indices = structure.indices.astype(np.int64)
        self.indptr = structure.indptr.astype(np.int64)
        self.nnz = self.indices.size
        # CSR entries in order have increasing keys row * N + col: each block entry finds its slot
        row_of_entry = np.repeat(np.arange(self.shape[0], dtype=np.int64), np.diff(self.indptr))
        csr_keys = row_of_entry * self.shape[1] + self.indices
        self._slot = np.searchsorted(csr_keys, rows.astype(np.int64) * self.shape[1] + cols)

    def assemble(self, blocks):
        """CSR matrix from blocks ``(n, k+1, dim, k+1, dim)`` on this pattern's cells."""
        data = np.bincount(self._slot, weights=blocks.reshape(-1), minlength=self.nnz)
        return sp.csr_matrix((data, self.indices, self.indptr), shape=self.shape)


def scatter_hessian(cells, blocks, nv, dim=None, pattern=None):
    """Assemble Hessian blocks ``(n, k+1, dim, k+1, dim)`` into a sparse CSR matrix of size
    ``(nv*dim, nv*dim)``, vertex-major, duplicates summed.  ``pattern`` may pass a cached
    :class:`HessianPattern` for these cells."""
    if pattern is not None:
        return pattern.assemble(blocks)
    n, kp1, d = blocks.shape[:3]
    dim = d if dim is None else dim
    m = kp1 * d
    idx = dof_index(cells, d).reshape(n, m)
    rows = np.repeat(idx, m, axis=1).ravel()
    cols = np.tile(idx, (1, m)).ravel()
    H = sp.coo_matrix((blocks.reshape(-1), (rows, cols)), shape=(nv * dim, nv * dim))
    return H.tocsr()
