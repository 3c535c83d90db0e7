"""Held constraint rows that each constrain one vertex, eliminated by projection.

A contact row of a fixed obstacle (a bead, a wall, a level set) depends on one vertex's
position only.  Newton can hold such rows without a penalty: per held vertex ``v`` with row
normals ``N_v`` (one row, or two or three in a crease), the step's normal part is fixed by
the linearized rows, ``N_v dx_v = -r_v`` (the least-norm ``dx_v = -G_v^+ N_v^T r_v`` with
``G_v = N_v^T N_v``), and the rest of the step lies in the tangent space, where the
projector ``P_v = I - G_v G_v^+`` keeps it.  Conjugate gradients then work on ``P A P``.

Why not the penalty ``rho J^T J`` (``rho`` ~1e6 times the Hessian's scale) the other rows
get: a factorization carrying it holds exactly the rows, and the normals, it was made with.
When a row is added or released, or a held vertex slides and its normal turns by ``delta``,
the factorization is off by ``rho delta`` against a Hessian of scale one, and conjugate
gradients with it stall: Newton had to factor again at nearly every step of an active-set
phase.  The projection keeps these rows out of what conjugate gradients see, so the
factorization stays a good preconditioner while the contacts change.  (Newton still factors
them with a penalty of 100 times the Hessian's scale, ``NewtonStepper.PROJECTED_PENALTY``,
which ``P A P`` does not see: it keeps the factorization of an exact Hessian that curves
down along the normals definite, yet small enough that a turned normal or a released row
costs conjugate gradients an iteration or two.  Without it the exact factorization was
indefinite at every active-set step and conjugate gradients ran to their limit; with the
Hessian's own scale, or 10^4 times it, the study's solves took other paths into other
equilibria; with 100 times it every case landed where the penalty does.  The figures:
docs/speed-accuracy.md.)
"""

from __future__ import annotations

import numpy as np

__all__ = ["VertexRows", "vertex_of_free_dofs"]


def vertex_of_free_dofs(layout, free):
    """``(vertex, first)``: for every free unknown the vertex it belongs to (-1 for unknowns
    of other blocks and of vertices with a fixed coordinate), and for every vertex the free
    index of its first coordinate (-1 unless all its coordinates are free)."""
    n_free = int(np.count_nonzero(free))
    vertex = np.full(n_free, -1, dtype=np.intp)
    block = layout.vertex_block
    if block is None:
        return vertex, np.zeros(0, dtype=np.intp)
    part = layout.slice(block)
    dim = block.mesh.dim
    whole = free[part].reshape(-1, dim).all(axis=1)  # vertices with every coordinate free
    free_index = np.cumsum(free) - 1  # full index -> free index (where free)
    first = np.full(whole.size, -1, dtype=np.intp)
    first[whole] = free_index[part.start + dim * np.flatnonzero(whole)]
    rows = first[whole][:, None] + np.arange(dim)
    vertex[rows.ravel()] = np.repeat(np.flatnonzero(whole), dim)
    return vertex, first


class VertexRows:
    """The held rows of ``J`` (free columns) that each touch one vertex, with residuals
    ``r``: :meth:`project` onto their tangent space, :meth:`normal_step` onto their bounds."""

    def __init__(self, J, r, vertex, first, dim, rcond=1e-10):
        J = J.tocsr()
        counts = np.diff(J.indptr)
        row = np.repeat(np.arange(J.shape[0]), counts)
        row_vertex = np.full(J.shape[0], -1, dtype=np.intp)
        row_vertex[row] = vertex[J.indices]
        held, owner = np.unique(row_vertex, return_inverse=True)
        self.index = first[held][:, None] + np.arange(dim)  # (h, dim) free indices of the held vertices
        normals = np.zeros((J.shape[0], dim))
        normals[row, J.indices - first[row_vertex[row]]] = J.data
        G = np.zeros((held.size, dim, dim))
        np.add.at(G, owner, normals[:, :, None] * normals[:, None, :])
        b = np.zeros((held.size, dim))
        np.add.at(b, owner, normals * r[:, None])
        G_pinv = np.linalg.pinv(G, rcond=rcond, hermitian=True)
        self.normal_part = G @ G_pinv  # projectors onto the normals' span
        self._normal = -np.einsum("hij,hj->hi", G_pinv, b)

    @staticmethod
    def local(J, vertex):
        """Which rows of ``J`` (free columns) touch exactly one vertex whose coordinates are
        all free (and nothing else)."""
        J = J.tocsr()
        counts = np.diff(J.indptr)
        ok = counts > 0
        if not J.nnz:
            return ok
        groups = vertex[J.indices]
        starts = J.indptr[:-1][ok]
        low = np.minimum.reduceat(groups, starts)
        high = np.maximum.reduceat(groups, starts)
        local = np.zeros(J.shape[0], dtype=bool)
        local[ok] = (low == high) & (low >= 0)
        return local

    def project(self, v):
        """``P v``: ``v`` without its components along the held vertices' normals."""
        out = np.array(v, dtype=float, copy=True)
        out[self.index] -= np.einsum("hij,hj->hi", self.normal_part, out[self.index])
        return out

    def normal_step(self, n):
        """The least-norm step of length ``n`` that puts every held row on its bound
        (linearized): ``N_v dx_v = -r_v`` per held vertex, zero elsewhere."""
        dx = np.zeros(n)
        dx[self.index] = self._normal
        return dx
