"""Measures of simplices (length, area, volume) with exact gradients and Hessians.

Every kernel takes stacked element coordinates ``X`` of shape ``(n, k+1, dim)`` and works on
all ``n`` elements at once.  Gradients have the shape of ``X``; Hessian blocks have shape
``(n, k+1, dim, k+1, dim)`` (vertex a, coordinate i, vertex b, coordinate j).

Unsigned measures follow Morpho.  Signed measures exist where they are meaningful (a
k-simplex in k dimensions: an edge on a line, a triangle in the plane, a tetrahedron in
space) and are the determinant of the edge vectors divided by k!; their sign is the
element's orientation, used to detect inversion relative to a reference state.

The general case (a k-simplex in dim > k, e.g. a triangle in 3D) uses the Gram matrix
``G = E E^T`` of the edge vectors ``E = X[:, 1:] - X[:, :1]``:  ``m = sqrt(det G) / k!``,
``dm/dE = m G^-1 E`` and

    d2m / dE_ai dE_bj = m [P_ai P_bj - P_bi P_aj + Ginv_ab (delta_ij - Pi_ij)]

with ``P = G^-1 E`` and ``Pi = E^T G^-1 E`` the projector onto the element's span.
"""

from __future__ import annotations

from math import factorial

import numpy as np

from .._typing import FloatArray
from .scratch import scratch

__all__ = [
    "add_tet_volume_hessian",
    "edge_vectors",
    "measure",
    "measure_gradient",
    "measure_hessian",
    "signed_measure",
    "signed_measure_gradient",
    "signed_tet_volume_T",
    "signed_tet_volume_gradient_T",
]


def edge_vectors(X: FloatArray) -> FloatArray:
    """Edge vectors from vertex 0: shape ``(n, k, dim)``."""
    return X[:, 1:, :] - X[:, :1, :]


def _spread_edge_gradient(dE):
    """Gradient w.r.t. edge vectors ``(n, k, d)`` -> w.r.t. the k+1 vertices."""
    n, k, d = dE.shape
    out = np.empty((n, k + 1, d), dtype=dE.dtype)
    out[:, 1:, :] = dE
    out[:, 0, :] = -dE.sum(axis=1)
    return out


def _spread_edge_hessian(HE):
    """Hessian w.r.t. edge vectors ``(n, k, d, k, d)`` -> w.r.t. vertices.

    With ``E = D X``, ``D = [-1 | I]``, the vertex Hessian is ``D^T HE D`` per coordinate pair.
    """
    n, k, d, _, _ = HE.shape
    H = np.zeros((n, k + 1, d, k + 1, d), dtype=HE.dtype)
    H[:, 1:, :, 1:, :] = HE
    row = HE.sum(axis=1)  # (n, d, k, d): sum over the first edge index
    H[:, 0, :, 1:, :] = -row
    col = HE.sum(axis=3)  # (n, k, d, d)
    H[:, 1:, :, 0, :] = -col
    H[:, 0, :, 0, :] = HE.sum(axis=(1, 3))
    return H


def _triple(a, b, c):
    return np.einsum("ni,ni->n", a, np.cross(b, c))


def signed_measure(X: FloatArray) -> FloatArray:
    """Signed measure of k-simplices in k dimensions (``X.shape[1] - 1 == X.shape[2]``)."""
    n, kp1, d = X.shape
    k = kp1 - 1
    if k != d:
        raise ValueError(f"signed measure needs a {d}-simplex in {d} dimensions, got k={k}")
    E = edge_vectors(X)
    if k == 1:
        return E[:, 0, 0]
    if k == 2:
        return 0.5 * (E[:, 0, 0] * E[:, 1, 1] - E[:, 0, 1] * E[:, 1, 0])
    if k == 3:
        return _triple(E[:, 0], E[:, 1], E[:, 2]) / 6.0
    return np.linalg.det(E) / factorial(k)


def signed_measure_gradient(X: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Signed measure and its gradient for k-simplices in k dimensions."""
    n, kp1, d = X.shape
    k = kp1 - 1
    E = edge_vectors(X)
    if k == 1:
        dE = np.ones_like(E)
        value = E[:, 0, 0]
    elif k == 2:
        value = 0.5 * (E[:, 0, 0] * E[:, 1, 1] - E[:, 0, 1] * E[:, 1, 0])
        dE = 0.5 * np.stack(
            [np.stack([E[:, 1, 1], -E[:, 1, 0]], axis=-1), np.stack([-E[:, 0, 1], E[:, 0, 0]], axis=-1)],
            axis=1,
        )
    elif k == 3:
        c12 = np.cross(E[:, 1], E[:, 2])
        c20 = np.cross(E[:, 2], E[:, 0])
        c01 = np.cross(E[:, 0], E[:, 1])
        value = np.einsum("ni,ni->n", E[:, 0], c12) / 6.0
        dE = np.stack([c12, c20, c01], axis=1) / 6.0
    else:
        det = np.linalg.det(E)
        value = det / factorial(k)
        dE = det[:, None, None] * np.linalg.inv(E).transpose(0, 2, 1) / factorial(k)
    return value, _spread_edge_gradient(dE)


def _signed_hessian_edges(E):
    """d2(signed measure)/dE dE for k = d in {1, 2, 3} (multilinear: constant in E for k=2)."""
    n, k, d = E.shape
    HE = np.zeros((n, k, d, k, d))
    if k == 2:
        # m = (E00 E11 - E01 E10) / 2
        HE[:, 0, 0, 1, 1] = HE[:, 1, 1, 0, 0] = 0.5
        HE[:, 0, 1, 1, 0] = HE[:, 1, 0, 0, 1] = -0.5
    elif k == 3:
        # m = E0 . (E1 x E2) / 6: d2m/dE_a dE_b = [E_c]_x with sign of the permutation
        def skew(v):
            z = np.zeros_like(v[:, 0])
            return np.stack(
                [
                    np.stack([z, -v[:, 2], v[:, 1]], axis=-1),
                    np.stack([v[:, 2], z, -v[:, 0]], axis=-1),
                    np.stack([-v[:, 1], v[:, 0], z], axis=-1),
                ],
                axis=1,
            )

        # d/dE0 d/dE1 of E0.(E1 x E2) = d/dE1 (E1 x E2)... = -[E2]x as matrix M_ij = dE0_i dE1_j
        for a, b, c, sign in ((0, 1, 2, 1), (1, 2, 0, 1), (2, 0, 1, 1)):
            # E_a . (E_b x E_c): d2/dE_a,i dE_b,j = eps_ijl E_c,l = -[E_c]x_ij
            M = -skew(E[:, c]) * sign / 6.0
            HE[:, a, :, b, :] = M
            HE[:, b, :, a, :] = M.transpose(0, 2, 1)
    return HE


def measure(X: FloatArray) -> FloatArray:
    """Unsigned measure of each simplex: length, area, volume (any k <= dim)."""
    n, kp1, d = X.shape
    k = kp1 - 1
    if k == 0:
        return np.ones(n)
    if k == d:
        return np.abs(signed_measure(X))
    E = edge_vectors(X)
    if k == 1:
        return np.sqrt(np.einsum("ni,ni->n", E[:, 0], E[:, 0]))
    if k == 2 and d == 3:
        c = np.cross(E[:, 0], E[:, 1])
        return 0.5 * np.sqrt(np.einsum("ni,ni->n", c, c))
    G = np.einsum("nai,nbi->nab", E, E)
    return np.sqrt(np.clip(np.linalg.det(G), 0.0, None)) / factorial(k)


def measure_gradient(X: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Unsigned measure and its gradient w.r.t. the element's vertices."""
    n, kp1, d = X.shape
    k = kp1 - 1
    if k == 0:
        return np.ones(n), np.zeros_like(X)
    if k == d:
        value, grad = signed_measure_gradient(X)
        sign = np.sign(value)
        return np.abs(value), grad * sign[:, None, None]
    E = edge_vectors(X)
    if k == 1:
        e = E[:, 0]
        length = np.sqrt(np.einsum("ni,ni->n", e, e))
        with np.errstate(invalid="ignore", divide="ignore"):
            u = np.where(length[:, None] > 0, e / length[:, None], 0.0)
        return length, np.stack([-u, u], axis=1)
    if k == 2 and d == 3:
        c = np.cross(E[:, 0], E[:, 1])
        norm = np.sqrt(np.einsum("ni,ni->n", c, c))
        with np.errstate(invalid="ignore", divide="ignore"):
            nhat = np.where(norm[:, None] > 0, c / norm[:, None], 0.0)
        # dA/dx_a = (1/2) nhat x (x_c - x_b) for the opposite edge, counter-clockwise
        g0 = 0.5 * np.cross(nhat, X[:, 2] - X[:, 1])
        g1 = 0.5 * np.cross(nhat, X[:, 0] - X[:, 2])
        g2 = 0.5 * np.cross(nhat, X[:, 1] - X[:, 0])
        return 0.5 * norm, np.stack([g0, g1, g2], axis=1)
    G = np.einsum("nai,nbi->nab", E, E)
    value = np.sqrt(np.clip(np.linalg.det(G), 0.0, None)) / factorial(k)
    P = np.linalg.solve(G, E)
    return value, _spread_edge_gradient(value[:, None, None] * P)


def _skew(v):
    """Cross-product matrices ``[v]_x`` ``(n, 3, 3)``: ``[v]_x w = v x w``."""
    S = np.zeros(v.shape + (3,))
    S[:, 0, 1], S[:, 0, 2] = -v[:, 2], v[:, 1]
    S[:, 1, 0], S[:, 1, 2] = v[:, 2], -v[:, 0]
    S[:, 2, 0], S[:, 2, 1] = -v[:, 1], v[:, 0]
    return S


def _add_tet_volume_hessian_blocks(H, X, scale):
    """:func:`add_tet_volume_hessian` block by block (the definition; any memory layout)."""
    E = X[:, 1:, :] - X[:, :1, :]
    s = scale[:, None, None]
    S1, S2, S3 = (_skew(E[:, a]) * s for a in range(3))
    blocks = {(1, 2): -S3, (1, 3): S2, (2, 3): -S1, (0, 1): S2 - S3, (0, 2): S3 - S1, (0, 3): S1 - S2}
    for (a, b), B in blocks.items():
        H[:, a, :, b, :] += B
        H[:, b, :, a, :] -= B


def _tet_volume_hessian_basis():
    """``(9, 144)``: row ``3 c + l`` is ``d2(6 V_signed)`` when the edge vectors are the unit
    vector ``E_c = e_l``.  The Hessian is linear in the edges, so for any tetrahedron it is
    ``E.ravel() @ basis``: one matrix product instead of twelve strided block updates."""
    X = np.zeros((9, 4, 3))
    for c in range(3):
        for axis in range(3):
            X[3 * c + axis, c + 1, axis] = 1.0
    H = np.zeros((9, 4, 3, 4, 3))
    _add_tet_volume_hessian_blocks(H, X, np.ones(9))
    return H.reshape(9, 144)


_TET_VOLUME_HESSIAN_BASIS = _tet_volume_hessian_basis()
# the same with rows 3 l + c: the order of coordinate-major edges (tet_edges_T)
TET_VOLUME_HESSIAN_BASIS_T = _TET_VOLUME_HESSIAN_BASIS.reshape(3, 3, 144).transpose(1, 0, 2).reshape(9, 144)
TET_VOLUME_HESSIAN_BASIS_T.setflags(write=False)


def tet_edges_T(XT: FloatArray) -> FloatArray:
    """Edge vectors ``x_c - x_0`` of coordinate-major tetrahedra ``XT`` ``(3, 4, n)`` as
    ``(9, n)`` rows ``3 l + (c - 1)`` (coordinate l of edge c): with
    :data:`TET_VOLUME_HESSIAN_BASIS_T`, ``d2(6 V_signed) = basis^T @ edges`` per element."""
    return np.subtract(XT[:, 1:, :], XT[:, :1, :]).reshape(9, XT.shape[2])


def add_tet_volume_hessian(H: FloatArray, X: FloatArray, scale: FloatArray) -> None:
    """``H += scale * d2(6 V_signed)`` for tetrahedra ``X`` ``(n, 4, 3)``, in place.

    The signed volume is trilinear in the edges ``E_a = x_a - x_0``: with ``S_a = [E_a]_x``,
    every diagonal block vanishes, ``d2(6V)/dx_1 dx_2 = -S_3``, ``d2(6V)/dx_1 dx_3 = S_2``,
    ``d2(6V)/dx_2 dx_3 = -S_1``, and the blocks with vertex 0 follow from translation
    invariance; ``B_ba = B_ab^T = -B_ab``.  Being linear in the edges, it is computed as the
    scaled edges times a constant basis (:func:`_tet_volume_hessian_basis`).
    """
    if not H.flags.c_contiguous:
        _add_tet_volume_hessian_blocks(H, X, scale)
        return
    n = X.shape[0]
    E = (X[:, 1:, :] - X[:, :1, :]).reshape(n, 9) * scale[:, None]
    flat = H.reshape(n, 144)
    flat += E @ _TET_VOLUME_HESSIAN_BASIS


def measure_hessian(X: FloatArray) -> FloatArray:
    """Hessian blocks ``(n, k+1, dim, k+1, dim)`` of the unsigned measure."""
    n, kp1, d = X.shape
    k = kp1 - 1
    if k == 0:
        return np.zeros((n, 1, d, 1, d))
    if k == 3 and d == 3:
        H = np.zeros((n, 4, 3, 4, 3))
        add_tet_volume_hessian(H, X, np.sign(signed_measure(X)) / 6.0)
        return H
    E = edge_vectors(X)
    if k == d and k <= 3:
        sign = np.sign(signed_measure(X))
        HE = _signed_hessian_edges(E) * sign[:, None, None, None, None]
        return _spread_edge_hessian(HE)
    G = np.einsum("nai,nbi->nab", E, E)
    Ginv = np.linalg.inv(G)
    m = np.sqrt(np.clip(np.linalg.det(G), 0.0, None)) / factorial(k)
    P = Ginv @ E  # (n, k, d)
    Pi = np.einsum("nai,naj->nij", E, P)
    eye = np.eye(d)
    HE = (
        np.einsum("nai,nbj->naibj", P, P)
        - np.einsum("nbi,naj->naibj", P, P)
        + np.einsum("nab,nij->naibj", Ginv, eye[None] - Pi)
    ) * m[:, None, None, None, None]
    return _spread_edge_hessian(HE)


# -- coordinate-major kernels -----------------------------------------------------------------
# The same measures on coordinates laid out as ``XT`` of shape ``(dim, k+1, n)`` (``XT[j, a]``
# is coordinate j of vertex a of every element).  Each row is contiguous, so the arithmetic
# runs on long unit-stride arrays: several times faster than on ``(n, k+1, dim)`` for large
# meshes.  Gradients come back in the same layout; ``G.transpose(2, 1, 0)`` is the usual
# ``(n, k+1, dim)`` gradient, which the assembly scatters without copying.

_CYCLIC = ((1, 2), (2, 0), (0, 1))


def _tet_edges_T(XT):
    """Edge vectors from vertex 0, ``E[j, a] = XT[j, a+1] - XT[j, 0]``: ``(3, 3, n)``, in
    this thread's scratch array (:mod:`~shapeopt.mesh.scratch`): the callers here finish with
    the edges before they return."""
    E = scratch("tet edges", (3, 3, XT.shape[2]))
    np.subtract(XT[:, 1:, :], XT[:, :1, :], out=E)
    return E


def _tet_det_T(E, cofactor=None, out=None):
    """``det[e0, e1, e2]`` of coordinate-major edges ``E`` ``(3, 3, n)``, expanded along the
    first edge; ``cofactor`` (``(3, n)``: ``e1 x e2``) is used when the caller has it;
    written into ``out`` when given.

    Written into reused buffers: on large meshes every fresh temporary costs page faults,
    which made this several times slower than the arithmetic.
    """
    n = E.shape[2]
    det, t = (np.empty(n) if out is None else out), np.empty(n)
    if cofactor is not None:
        np.multiply(E[0, 0], cofactor[0], out=det)
        for j in (1, 2):
            np.multiply(E[j, 0], cofactor[j], out=t)
            det += t
        return det
    u = np.empty(n)
    for j, (p, q) in enumerate(_CYCLIC):
        # component j of e1 x e2, times component j of e0, accumulated in this order
        np.multiply(E[p, 1], E[q, 2], out=t)
        np.multiply(E[q, 1], E[p, 2], out=u)
        t -= u
        if j == 0:
            np.multiply(E[0, 0], t, out=det)
        else:
            t *= E[j, 0]
            det += t
    return det


def signed_tet_volume_T(XT: FloatArray) -> FloatArray:
    """Signed volumes ``(n,)`` of tetrahedra from coordinate-major ``XT`` ``(3, 4, n)``."""
    det = _tet_det_T(_tet_edges_T(XT))
    det /= 6.0
    return det


def _tet_cofactors_T(XT, G=None):
    """Edges ``E`` (in the scratch array of :func:`_tet_edges_T`: the caller finishes with them
    before it returns) and an array ``G`` ``(3, 4, n)`` (the one given, or a new one) whose slots
    1..3 hold the cofactors of the edges (``G[:, a+1]`` = the cross product of the other two
    edges, cyclic): the gradient of ``det`` with respect to vertex a+1.  Slot 0 is left for
    the caller."""
    n = XT.shape[2]
    E = _tet_edges_T(XT)
    G = np.empty((3, 4, n)) if G is None else G
    tmp = np.empty(n)
    for a, (b, c) in enumerate(_CYCLIC):
        for j, (p, q) in enumerate(_CYCLIC):
            out = G[j, a + 1]
            np.multiply(E[p, b], E[q, c], out=out)
            np.multiply(E[q, b], E[p, c], out=tmp)
            out -= tmp
    return E, G


def _finish_tet_gradient(G, scale):
    """Scale the cofactors in slots 1..3 of ``G`` by ``scale`` (a number or ``(n,)``) and put
    minus their sum in slot 0 (the edges are differences from vertex 0)."""
    G[:, 1:] *= scale
    # -(G1 + G2 + G3), summed pairwise in that order (a reduction over the middle axis is slower)
    first = G[:, 0]
    np.add(G[:, 1], G[:, 2], out=first)
    first += G[:, 3]
    np.negative(first, out=first)
    return G


def signed_tet_volume_gradient_T(
    XT: FloatArray, out: tuple[FloatArray, FloatArray] | None = None
) -> tuple[FloatArray, FloatArray]:
    """Signed volumes ``(n,)`` and their gradients ``(3, 4, n)`` from coordinate-major
    tetrahedron coordinates ``XT`` ``(3, 4, n)``; written into ``out = (volumes, gradients)``
    when given (views of larger arrays, say: a kernel working through a batch in chunks)."""
    V, G = (None, None) if out is None else out
    E, G = _tet_cofactors_T(XT, G)
    det = _tet_det_T(E, cofactor=G[:, 1], out=V)
    det /= 6.0
    return det, _finish_tet_gradient(G, 1.0 / 6.0)


def _tet_volume_gradient_T(XT):
    E, G = _tet_cofactors_T(XT)
    det = _tet_det_T(E, cofactor=G[:, 1])
    # d|V|/dx = sign(V) dV/dx: the sign and the 1/6 are one multiplication
    scale = np.sign(det)
    scale *= 1.0 / 6.0
    _finish_tet_gradient(G, scale)
    np.abs(det, out=det)
    det /= 6.0
    return det, G


def _triangle_area_gradient_T(XT):
    n = XT.shape[2]
    E = XT[:, 1:, :] - XT[:, :1, :]  # (3, 2, n)
    c = np.empty((3, n))
    for j, (p, q) in enumerate(_CYCLIC):
        c[j] = E[p, 0] * E[q, 1] - E[q, 0] * E[p, 1]
    norm = np.sqrt(c[0] ** 2 + c[1] ** 2 + c[2] ** 2)
    with np.errstate(invalid="ignore", divide="ignore"):
        inv = np.where(norm > 0, 0.5 / norm, 0.0)
    nh = c * inv  # unit normal / 2
    G = np.empty((3, 3, n))
    for a, (b, c_) in enumerate(_CYCLIC):
        # dA/dx_a = (1/2) nhat x (x_c - x_b)
        d = XT[:, c_, :] - XT[:, b, :]
        for j, (p, q) in enumerate(_CYCLIC):
            G[j, a] = nh[p] * d[q] - nh[q] * d[p]
    return 0.5 * norm, G


def measure_gradient_T(XT: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Unsigned measure and gradient on coordinate-major input ``XT`` ``(dim, k+1, n)``.

    Returns ``(values (n,), gradient (dim, k+1, n))``.
    """
    d, kp1, _ = XT.shape
    k = kp1 - 1
    if k == 3 and d == 3:
        return _tet_volume_gradient_T(XT)
    if k == 2 and d == 3:
        return _triangle_area_gradient_T(XT)
    value, grad = measure_gradient(XT.transpose(2, 1, 0))
    return value, np.ascontiguousarray(grad.transpose(2, 1, 0))


def measure_T(XT: FloatArray) -> FloatArray:
    """Unsigned measure on coordinate-major input ``XT`` ``(dim, k+1, n)``."""
    d, kp1, _ = XT.shape
    if kp1 == 4 and d == 3:
        volume = signed_tet_volume_T(XT)
        return np.abs(volume, out=volume)
    return measure(XT.transpose(2, 1, 0))
