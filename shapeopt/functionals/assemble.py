"""The one place where per-element results become per-vertex arrays and sparse matrices."""

import numpy as np
import scipy.sparse as sp

__all__ = ["dof_index", "scatter_gradient", "scatter_hessian", "scatter_values"]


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


def scatter_hessian(cells, blocks, nv, dim=None):
    """Assemble Hessian blocks ``(n, k+1, dim, k+1, dim)`` into a sparse CSR matrix of size
    ``(nv*dim, nv*dim)``, vertex-major, duplicates summed."""
    n, kp1, d = blocks.shape[:3]
    dim = d if dim is None else dim
    m = kp1 * d
    idx = dof_index(cells, d).reshape(n, m)
    rows = np.repeat(idx, m, axis=1).ravel()
    cols = np.tile(idx, (1, m)).ravel()
    H = sp.coo_matrix((blocks.reshape(-1), (rows, cols)), shape=(nv * dim, nv * dim))
    return H.tocsr()
