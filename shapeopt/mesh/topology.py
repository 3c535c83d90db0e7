"""Connectivity of simplicial meshes: sub-elements, incidence matrices, boundaries.

Pure functions of integer cell arrays; :class:`~shapeopt.mesh.Mesh` caches their results.
"""

from __future__ import annotations

from itertools import combinations

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike

from .._typing import IntArray

__all__ = ["faces_of", "vertex_incidence", "incidence", "boundary_faces"]


def faces_of(cells: ArrayLike, k: int) -> tuple[IntArray, IntArray]:
    """All grade-k sub-simplices of ``cells`` (shape ``(n, K+1)``).

    Returns ``(faces, inverse)``: the unique faces as sorted vertex-id rows in lexicographic
    order (so the result is deterministic and independent of the cell orientation), and for
    each cell the index of each of its ``C(K+1, k+1)`` faces, shape ``(n, C)``.
    """
    cells = np.asarray(cells)
    n, kp1 = cells.shape
    combos = list(combinations(range(kp1), k + 1))
    local = cells[:, combos]  # (n, C, k+1)
    local = np.sort(local, axis=-1).reshape(-1, k + 1).astype(np.int64, copy=False)
    # one integer per sorted row, ordered as the rows are lexicographically: np.unique then
    # sorts integers instead of comparing rows (axis=0), which is much slower and is left to
    # ids too large to pack into one int64
    base = int(local.max()) + 1 if local.size else 1
    if base ** (k + 1) > np.iinfo(np.int64).max:
        faces, inverse = np.unique(local, axis=0, return_inverse=True)
        return faces.astype(np.int64), inverse.reshape(n, len(combos))
    keys = local[:, 0].copy()
    for j in range(1, k + 1):
        keys *= base
        keys += local[:, j]
    unique_keys, inverse = np.unique(keys, return_inverse=True)
    faces = np.empty((unique_keys.size, k + 1), dtype=np.int64)
    for j in range(k, -1, -1):
        unique_keys, faces[:, j] = np.divmod(unique_keys, base)
    return faces, inverse.reshape(n, len(combos))


def vertex_incidence(cells: ArrayLike, nv: int) -> sp.csr_matrix:
    """Sparse ``(nv, n)`` matrix with a 1 where vertex v belongs to element e."""
    cells = np.asarray(cells)
    n, kp1 = cells.shape
    rows = cells.ravel()
    cols = np.repeat(np.arange(n), kp1)
    return sp.csr_matrix((np.ones(rows.size, dtype=np.int64), (rows, cols)), shape=(nv, n))


def incidence(low_cells: IntArray, high_cells: IntArray, nv: int) -> sp.csr_matrix:
    """Sparse ``(n_low, n_high)`` 0/1 matrix: low element i is a face of high element j."""
    k = low_cells.shape[1] - 1
    A = vertex_incidence(low_cells, nv)
    B = vertex_incidence(high_cells, nv)
    shared = (A.T @ B).tocoo()
    keep = shared.data == k + 1
    return sp.csr_matrix(
        (np.ones(int(keep.sum()), dtype=np.int64), (shared.row[keep], shared.col[keep])),
        shape=(low_cells.shape[0], high_cells.shape[0]),
    )


def boundary_faces(cells: IntArray) -> IntArray:
    """Faces (grade K-1) of ``cells`` that belong to exactly one cell, sorted rows."""
    faces, inverse = faces_of(cells, cells.shape[1] - 2)
    counts = np.bincount(inverse.ravel(), minlength=faces.shape[0])
    return faces[counts == 1]
