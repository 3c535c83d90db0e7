"""Isoparametric quadratic (10-node) tetrahedra on the vertices of a once-refined mesh.

A tetrahedral mesh refined once (:func:`~shapeopt.mesh.refine.refine`) has, besides the
coarse vertices, one vertex per coarse edge.  Read together, the four corners and six edge
vertices of each coarse tetrahedron are the nodes of a quadratic (P2) element, and the map

    x(xi) = sum_a x_a N_a(xi),     N_corner = l (2 l - 1),   N_edge(i, j) = 4 l_i l_j

(barycentric ``l``) is a curved tetrahedron through them.  With the boundary edges' vertices
projected onto the true surface (``refine(..., project=...)``), the *reference* body is
curved too (isoparametric geometry): its volume converges like ``h^4`` where the polyhedron's
converges like ``h^2``, and a deformation is quadratic inside each element where the refined
mesh's linear elements are piecewise linear on the same vertices.

The refined mesh itself stays what every linear tool sees (its boundary triangles for the
one-sided constraints and the geometry checks, its tetrahedra for output): the quadratic
elements are a second, higher-order reading of the same unknowns, used by the functionals of
:mod:`shapeopt.functionals.quadratic`.

Integrals are taken by a quadrature rule in the reference element ``xi``; everything a
functional needs at a point is the Jacobian ``G = dx/dxi`` (3 x 3) of the current state and
``G0 = dX/dxi`` of the reference.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.sparse as sp

from ..errors import MeshError, ParameterError
from .._typing import FloatArray, IntArray

__all__ = ["QuadraticTetrahedra", "quadratic_boundary", "quadratic_shape_gradients", "det3", "cofactor3", "det3_hessian"]

#: the local edges of a tetrahedron whose vertices are nodes 4..9 (the order of
#: :func:`~shapeopt.mesh.refine.refine`'s midpoints)
EDGE_NODES = ((0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3))

_BARYCENTRIC_GRADIENTS = np.array([[-1.0, -1.0, -1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])

# the Levi-Civita symbol: d2 det(G) / dG_ij dG_kl = eps_ikm eps_jln G_mn
_EPS = np.zeros((3, 3, 3))
for _i, _j, _k in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
    _EPS[_i, _j, _k], _EPS[_i, _k, _j] = 1.0, -1.0


def quadratic_shape_gradients(points: FloatArray) -> FloatArray:
    """``(q, 10, 3)``: the gradients with respect to ``xi = (l1, l2, l3)`` of the ten
    quadratic shape functions at barycentric ``points`` ``(q, 4)`` (corners, then the edge
    nodes in :data:`EDGE_NODES` order)."""
    lam = np.asarray(points, dtype=float)
    dl = _BARYCENTRIC_GRADIENTS
    dN = np.empty((lam.shape[0], 10, 3))
    for a in range(4):
        dN[:, a] = (4.0 * lam[:, a] - 1.0)[:, None] * dl[a]
    for k, (i, j) in enumerate(EDGE_NODES):
        dN[:, 4 + k] = 4.0 * (lam[:, i, None] * dl[j] + lam[:, j, None] * dl[i])
    return dN


def det3(G: FloatArray) -> FloatArray:
    """Determinants of stacked 3 x 3 matrices ``(..., 3, 3)``, written out (faster than
    ``np.linalg.det`` for many small matrices)."""
    return (G[..., 0, 0] * (G[..., 1, 1] * G[..., 2, 2] - G[..., 1, 2] * G[..., 2, 1])
            - G[..., 0, 1] * (G[..., 1, 0] * G[..., 2, 2] - G[..., 1, 2] * G[..., 2, 0])
            + G[..., 0, 2] * (G[..., 1, 0] * G[..., 2, 1] - G[..., 1, 1] * G[..., 2, 0]))


def cofactor3(G: FloatArray) -> FloatArray:
    """Cofactor matrices ``d det(G) / dG = det(G) G^-T`` of stacked 3 x 3 matrices (defined
    for singular ones too)."""
    C = np.empty_like(G)
    for i in range(3):
        i1, i2 = (i + 1) % 3, (i + 2) % 3
        for j in range(3):
            j1, j2 = (j + 1) % 3, (j + 2) % 3
            C[..., i, j] = G[..., i1, j1] * G[..., i2, j2] - G[..., i1, j2] * G[..., i2, j1]
    return C


def det3_hessian(G: FloatArray) -> FloatArray:
    """``(..., 3, 3, 3, 3)``: ``d2 det(G) / dG_ij dG_kl = eps_ikm eps_jln G_mn``, linear in ``G``."""
    return np.einsum("ikm,jln,...mn->...ijkl", _EPS, _EPS, G, optimize=True)


class QuadraticTetrahedra:
    """The quadratic tetrahedra of a once-refined mesh and a quadrature rule on them.

    Parameters
    ----------
    nodes : array ``(n, 10)``
        Vertex ids of each element's nodes: its four corners, then its edge vertices in
        :data:`EDGE_NODES` order (:attr:`~shapeopt.mesh.refine.Refinement.nodes`).
    reference_vertices : array ``(nv, 3)``
        The reference state, in which the elements' Jacobians ``G0`` are taken.
    order : int
        Polynomial degree the quadrature rule integrates exactly (default 3: the volume of a
        quadratic element, whose Jacobian determinant is cubic, exactly).

    Attributes
    ----------
    weights : ndarray ``(q,)``
        The rule's weights in ``xi`` (summing to 1/6, the reference element's volume).
    shape_gradients : ndarray ``(q, 10, 3)``
    sign : ndarray ``(n,)``
        Each element's orientation in the reference (+1 or -1).
    reference_measures : ndarray ``(n, q)``
        ``V0`` per element and point: ``weight * |det G0|``, summing to the reference volume.
    """

    def __init__(self, nodes: Any, reference_vertices: Any, order: int = 3) -> None:
        from ..quadrature import simplex_rule

        nodes = np.asarray(nodes, dtype=np.int64)
        X = np.asarray(reference_vertices, dtype=float)
        if nodes.ndim != 2 or nodes.shape[1] != 10:
            raise MeshError(f"quadratic tetrahedra need 10 node ids per element, got an array of shape {nodes.shape}")
        if X.ndim != 2 or X.shape[1] != 3:
            raise MeshError(f"quadratic tetrahedra live in 3D: reference vertices of shape (nv, 3), got {X.shape}")
        if nodes.size and (nodes.min() < 0 or nodes.max() >= X.shape[0]):
            raise MeshError(f"quadratic element node ids must lie in [0, {X.shape[0]}), got [{nodes.min()}, {nodes.max()}]")
        if int(order) < 1:
            raise ParameterError(f"the quadrature order must be >= 1, got {order!r}")
        points, weights = simplex_rule(3, int(order))
        self.nodes: IntArray = nodes
        self.nv: int = X.shape[0]
        self.order: int = int(order)
        self.weights: FloatArray = np.asarray(weights, dtype=float) / 6.0
        self.shape_gradients: FloatArray = quadratic_shape_gradients(points)
        G0 = self.jacobians(X)
        det0 = det3(G0)
        sign = np.sign(det0[:, 0])
        bad = np.flatnonzero(~(det0 * sign[:, None] > 0).all(axis=1))
        if bad.size:
            raise MeshError(
                f"quadratic element {int(bad[0])} is inverted or degenerate in the reference at a quadrature point "
                f"({bad.size} such element(s)): its edge nodes bend it too far for its size; refine the coarse "
                "mesh before curving it")
        self.sign: FloatArray = sign
        self.reference_measures: FloatArray = self.weights * np.abs(det0)
        self.reference_jacobians: FloatArray = G0
        self.reference_inverses: FloatArray = np.asarray(np.linalg.inv(G0), dtype=float)

    @classmethod
    def of_refinement(cls, refinement: Any, order: int = 3) -> QuadraticTetrahedra:
        """The quadratic elements of a :class:`~shapeopt.mesh.refine.Refinement` (a coarse
        mesh's tetrahedra, read on the fine mesh's vertices)."""
        if 3 not in refinement.nodes:
            raise MeshError("the refinement has no tetrahedra: quadratic tetrahedra need a refined 3D mesh")
        return cls(refinement.nodes[3], refinement.mesh.vertices, order=order)

    @property
    def n(self) -> int:
        """The number of elements."""
        return int(self.nodes.shape[0])

    def check_vertices(self, vertices: Any) -> FloatArray:
        """``vertices`` as a float array, checked to be a state of these elements' vertices."""
        x = np.asarray(vertices, dtype=float)
        if x.shape != (self.nv, 3):
            raise MeshError(f"these quadratic elements live on {self.nv} vertices in 3D; got vertices of shape {x.shape}")
        return x

    def jacobians(self, vertices: Any) -> FloatArray:
        """``G = dx/dxi`` ``(n, q, 3, 3)`` at every element's quadrature points."""
        x = np.asarray(vertices, dtype=float)[self.nodes]  # (n, 10, 3)
        return np.einsum("nai,qaj->nqij", x, self.shape_gradients, optimize=True)

    def measures(self, vertices: Any) -> FloatArray:
        """``(n, q)``: each point's current measure, ``weight * sign * det G`` (negative where
        an element is inverted relative to the reference)."""
        G = self.jacobians(self.check_vertices(vertices))
        return self.weights * self.sign[:, None] * det3(G)

    def volume(self, vertices: Any) -> float:
        """The body's volume in the state ``vertices`` (exact for the default rule)."""
        return float(self.measures(vertices).sum())

    def scatter_gradient(self, dW: FloatArray) -> FloatArray:
        """Sum point gradients ``dW/dG`` ``(n, q, 3, 3)`` onto the vertices: ``(nv, 3)``."""
        g = np.einsum("nqij,qaj->nai", dW, self.shape_gradients, optimize=True)
        flat = np.bincount((self.nodes[:, :, None] * 3 + np.arange(3)).ravel(), weights=g.ravel(),
                           minlength=3 * self.nv)
        return np.asarray(flat, dtype=float).reshape(self.nv, 3)

    def element_hessians(self, d2W: FloatArray) -> FloatArray:
        """``(n, 10, 3, 10, 3)``: element Hessian blocks from the point Hessians
        ``d2W / dG_ij dG_kl`` ``(n, q, 3, 3, 3, 3)``."""
        return np.einsum("nqijkl,qaj,qbl->naibk", d2W, self.shape_gradients, self.shape_gradients, optimize=True)

    def scatter_hessian(self, blocks: FloatArray) -> sp.csr_matrix:
        """Assemble element blocks ``(n, 10, 3, 10, 3)`` into the ``(3 nv, 3 nv)`` Hessian."""
        from ..functionals.assemble import scatter_hessian

        return scatter_hessian(self.nodes, blocks, self.nv, dim=3)


def quadratic_boundary(elements: QuadraticTetrahedra) -> tuple[IntArray, IntArray, IntArray]:
    """The curved boundary of quadratic tetrahedra as its features: ``(corners (c,),
    edges (e, 3), faces (f, 6))`` node ids — a corner node; an edge's two corner nodes and its
    middle node; a face's corners ``0, 1, 2`` and its edge nodes ``01, 12, 02`` (the order of
    :mod:`shapeopt.geometry.quadratic_distance`)."""
    nodes = elements.nodes
    local = {(0, 1): 4, (0, 2): 5, (0, 3): 6, (1, 2): 7, (1, 3): 8, (2, 3): 9}
    faces = np.concatenate([nodes[:, [i, j, k, local[(i, j)], local[(j, k)], local[(i, k)]]]
                            for i, j, k in ((0, 1, 2), (0, 1, 3), (0, 2, 3), (1, 2, 3))])
    _, inverse, counts = np.unique(np.sort(faces[:, :3], axis=1), axis=0, return_inverse=True, return_counts=True)
    faces = faces[counts[inverse.ravel()] == 1]
    edges = np.concatenate([faces[:, [0, 1, 3]], faces[:, [1, 2, 4]], faces[:, [0, 2, 5]]])
    ends = np.sort(edges[:, :2], axis=1)
    _, first = np.unique(ends, axis=0, return_index=True)
    edges = edges[np.sort(first)]
    corners = np.unique(faces[:, :3])
    return corners, edges, faces
