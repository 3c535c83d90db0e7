"""Curvature energies of curves and surfaces, as Morpho defines them, with exact gradients.

Both functionals are sums over vertices (Morpho's ``LineCurvatureSq`` and ``MeanCurvatureSq``
in ``src/geometry/functionals/curvature.c``), so they override the public methods of
:class:`~shapeopt.Functional` with the same signatures; ``integrand`` returns one value per
vertex and selections select vertices.  Per-vertex quantities are assembled with one scatter
each and the chain rule goes back through per-element kernels: no Python loop over elements.
"""

import numpy as np

from ..errors import FunctionalError
from ..mesh import measure as _m
from . import assemble
from .base import Functional

__all__ = ["LineCurvatureSq", "MeanCurvatureSq"]

# Morpho skips a vertex whose adjacent edges are shorter than this (MORPHO_EPS).
_EPS = np.finfo(float).eps


class _VertexFunctional(Functional):
    """A functional whose integrand is one value per vertex (grade 0).

    Subclasses define ``_evaluate(mesh, weights, want_gradient)`` returning the per-vertex
    values ``(nv,)`` and, if asked, the gradient of ``sum(weights * values)``.
    """

    grade = 0

    def element_grade(self, mesh):
        return 0

    def _vertex_weights(self, mesh, selection):
        """``(nv,)`` 1.0 for the vertices whose terms count, else 0.0."""
        ids = self._selected_ids(mesh, 0, selection)
        if ids is None:
            return np.ones(mesh.nv)
        weights = np.zeros(mesh.nv)
        weights[ids] = 1.0
        return weights

    def integrand(self, mesh, selection=None):
        """One value per vertex (zero outside the selection)."""
        weights = self._vertex_weights(mesh, selection)
        return self._evaluate(mesh, weights, False)[0] * weights

    def total(self, mesh, selection=None):
        """Sum of the per-vertex integrand."""
        return float(np.sum(self.integrand(mesh, selection)))

    def value_and_gradient(self, mesh, selection=None):
        """``(total, gradient)``; the gradient has the shape of ``mesh.vertices``."""
        weights = self._vertex_weights(mesh, selection)
        values, grad = self._evaluate(mesh, weights, True)
        return float(np.sum(values * weights)), grad


def _as_3d(vectors):
    """Pad ``(n, dim)`` vectors with zeros to 3 components (cross products in 1D/2D)."""
    if vectors.shape[1] == 3:
        return vectors
    return np.concatenate([vectors, np.zeros((vectors.shape[0], 3 - vectors.shape[1]))], axis=1)


class LineCurvatureSq(_VertexFunctional):
    """Integrated squared curvature of a curve made of edges (Morpho's ``LineCurvatureSq``).

    At a vertex joining two edges of lengths ``l1``, ``l2`` that turn by the angle ``theta``
    (zero for a straight continuation) the integrand is

        theta^2 / l,   l = (l1 + l2) / 2,

    the squared curvature ``(theta/l)^2`` times the vertex's share ``l`` of the length.  End
    points and junctions (one or three or more edges) contribute zero, as in Morpho.  For a
    regular n-gon inscribed in a circle of radius R the total is
    ``(2 pi)^2 / (n 2 R sin(pi/n)) -> 2 pi / R``.

    Works on edges in 2D and 3D (and 1D, where every angle is 0 or pi).  The gradient is exact:
    ``d theta^2/dp = 2 (theta/sin theta)(cos theta p^ - q^)/|p|`` for the incoming edge vector
    ``p`` and outgoing ``q``, which stays finite on straight curves.
    """

    def prepare(self, mesh, grade):
        """For every vertex with exactly two edges: its neighbours ``a``, ``b`` and itself ``v``."""
        edges = mesh.cells(1)
        v = edges.ravel()
        other = edges[:, ::-1].ravel()
        order = np.argsort(v, kind="stable")
        counts = np.bincount(v, minlength=mesh.nv)
        starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
        middle = np.flatnonzero(counts == 2)
        neighbours = other[order]
        return {"a": neighbours[starts[middle]], "v": middle, "b": neighbours[starts[middle] + 1]}

    def _evaluate(self, mesh, weights, want_gradient):
        if mesh.max_grade < 1:
            raise FunctionalError(f"LineCurvatureSq needs edges; this mesh has none ({mesh!r})")
        triplets = self.prepared(mesh)
        a, v, b = triplets["a"], triplets["v"], triplets["b"]
        X = mesh.vertices
        p = X[v] - X[a]  # incoming edge
        q = X[b] - X[v]  # outgoing edge
        lp = np.sqrt(np.einsum("ni,ni->n", p, p))
        lq = np.sqrt(np.einsum("ni,ni->n", q, q))
        ok = (lp >= _EPS) & (lq >= _EPS)
        lp_safe = np.where(ok, lp, 1.0)
        lq_safe = np.where(ok, lq, 1.0)
        cross = np.cross(_as_3d(p), _as_3d(q))
        sin_part = np.sqrt(np.einsum("ni,ni->n", cross, cross))
        cos_part = np.einsum("ni,ni->n", p, q)
        theta = np.arctan2(sin_part, cos_part)
        length = 0.5 * (lp_safe + lq_safe)
        term = np.where(ok, theta**2 / length, 0.0)
        values = np.bincount(v, weights=term, minlength=mesh.nv)
        if not want_gradient:
            return values, None
        w = weights[v] * ok
        phat = p / lp_safe[:, None]
        qhat = q / lq_safe[:, None]
        cos_t = np.cos(theta)[:, None]
        sin_t = np.sin(theta)
        # theta / sin(theta), finite at theta = 0 (straight); a curve folding back exactly
        # (theta = pi) has no defined gradient direction and is given none.
        small = sin_t < 1e-6
        ratio = np.where(small, np.where(theta < 1.0, 1.0 + theta**2 / 6.0, 0.0), theta / np.where(small, 1.0, sin_t))
        dtheta2_dp = 2.0 * ratio[:, None] * (cos_t * phat - qhat) / lp_safe[:, None]
        dtheta2_dq = 2.0 * ratio[:, None] * (cos_t * qhat - phat) / lq_safe[:, None]
        coef = (theta**2 / length**2)[:, None]
        df_dp = (w / length)[:, None] * dtheta2_dp - 0.5 * w[:, None] * coef * phat
        df_dq = (w / length)[:, None] * dtheta2_dq - 0.5 * w[:, None] * coef * qhat
        cells = np.stack([a, v, b], axis=1)
        grads = np.stack([-df_dp, df_dp - df_dq, df_dq], axis=1)
        return values, assemble.scatter_gradient(cells, grads, mesh.nv)

    def __repr__(self):
        return "LineCurvatureSq()"


def _area_directional_gradient(X, L):
    """Gradient w.r.t. ``X`` of ``sum_a L_a . dA/dx_a`` for triangles ``X`` ``(n, 3, dim)``.

    This is the triangle-area Hessian applied to the vectors ``L`` ``(n, 3, dim)`` without
    forming it: with ``c = e1 x e2`` (``e1 = x1 - x0``, ``e2 = x2 - x0``), ``A = |c|/2`` and
    ``u = dc[L] = (L1 - L0) x e2 + e1 x (L2 - L0)``, the directional derivative is
    ``phi = n . u / 2`` and ``d phi = (u_perp . dc / |c| + n . du) / 2``, ``u_perp`` the part of
    ``u`` normal to ``n``.  Planar (2D) triangles are handled in 3D with a zero z.
    """
    dim = X.shape[2]
    if dim < 3:
        pad = [(0, 0), (0, 0), (0, 3 - dim)]
        X, L = np.pad(X, pad), np.pad(L, pad)
    e1 = X[:, 1] - X[:, 0]
    e2 = X[:, 2] - X[:, 0]
    l1 = L[:, 1] - L[:, 0]
    l2 = L[:, 2] - L[:, 0]
    c = np.cross(e1, e2)
    norm = np.sqrt(np.einsum("ni,ni->n", c, c))
    ok = norm > 0
    safe = np.where(ok, norm, 1.0)[:, None]
    normal = c / safe
    u = np.cross(l1, e2) + np.cross(e1, l2)
    w = (u - np.einsum("ni,ni->n", normal, u)[:, None] * normal) / safe
    g1 = 0.5 * (np.cross(e2, w) + np.cross(l2, normal))
    g2 = 0.5 * (np.cross(w, e1) + np.cross(normal, l1))
    g1[~ok] = 0.0
    g2[~ok] = 0.0
    out = np.stack([-(g1 + g2), g1, g2], axis=1)
    return out[:, :, :dim]


class MeanCurvatureSq(_VertexFunctional):
    """Integrated squared mean curvature of a triangulated surface (Morpho's ``MeanCurvatureSq``).

    At vertex v, with ``g_v`` the gradient of the total area with respect to ``x_v`` (the
    discrete mean-curvature normal, ``g_v ~ 2 H A_v n``) and ``A_v`` one third of the area of
    the triangles around v, the integrand is

        |g_v|^2 / (4 A_v)  ~  H^2 A_v,

    with ``H = (k1 + k2)/2`` the mean of the principal curvatures, so the total approximates
    ``integral of H^2 dA``: ``4 pi`` for any sphere.  Boundary vertices are included, as in
    Morpho (where ``g_v`` also carries the boundary's in-plane pull); select the interior to
    leave them out.  Vertices without triangles contribute zero.

    The gradient is exact: with ``lambda_v = g_v/(2 A_v)`` and ``c_v = |g_v|^2/(12 A_v^2)``,
    each triangle t contributes ``sum_a lambda_a . d2A_t/dx_a dx - (sum_a c_a) dA_t/dx``
    (a over its vertices), the triangle-area Hessian applied to ``lambda`` in closed form.
    """

    def _evaluate(self, mesh, weights, want_gradient):
        if mesh.max_grade < 2:
            raise FunctionalError(f"MeanCurvatureSq needs triangles; this mesh's highest grade is {mesh.max_grade}")
        tris = mesh.cells(2)
        nv = mesh.nv
        X = mesh.vertices[tris]
        area, dA = _m.measure_gradient(X)
        g = assemble.scatter_gradient(tris, dA, nv)
        vertex_area = np.bincount(tris.ravel(), weights=np.repeat(area / 3.0, 3), minlength=nv)
        ok = vertex_area > 0
        A_safe = np.where(ok, vertex_area, 1.0)
        g2 = np.einsum("vi,vi->v", g, g)
        values = np.where(ok, g2 / (4.0 * A_safe), 0.0)
        if not want_gradient:
            return values, None
        w = weights * ok
        lam = (w / (2.0 * A_safe))[:, None] * g  # d value / d g_v
        c = w * g2 / (12.0 * A_safe**2)  # -(d value / d A_v) / 3
        grads = _area_directional_gradient(X, lam[tris]) - c[tris].sum(axis=1)[:, None, None] * dA
        return values, assemble.scatter_gradient(tris, grads, nv)

    def __repr__(self):
        return "MeanCurvatureSq()"
