"""The one place where per-element results become per-vertex arrays and sparse matrices."""

import numpy as np
import scipy.sparse as sp

__all__ = ["dof_index", "scatter_gradient", "scatter_hessian", "scatter_values"]


def dof_index(cells, dim):
    """Flat vertex-major degree-of-freedom ids ``v*dim + j``, shape ``(n, k+1, dim)``."""
    return cells[:, :, None] * dim + np.arange(dim)


def scatter_gradient(cells, grads, nv, index=None):
    """Sum element gradients ``(n, k+1, dim)`` onto vertices: returns ``(nv, dim)``.

    ``index`` may pass a precomputed :func:`dof_index` of ``cells`` (cached by the mesh).
    """
    dim = grads.shape[-1]
    if index is None:
        index = dof_index(cells, dim)
    flat = np.bincount(index.ravel(), weights=grads.ravel(), minlength=nv * dim)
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
