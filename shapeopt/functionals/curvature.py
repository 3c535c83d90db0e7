"""Curvature energies of curves and surfaces, as Morpho defines them, with exact gradients.

Both functionals are sums over vertices (Morpho's ``LineCurvatureSq`` and ``MeanCurvatureSq``
in ``src/geometry/functionals/curvature.c``), so they override the public methods of
:class:`~shapeopt.Functional` with the same signatures; ``integrand`` returns one value per
vertex and selections select vertices.  Per-vertex quantities are assembled with one scatter
each and the chain rule goes back through per-element kernels: no Python loop over elements.
``LineCurvatureSq`` also has an exact Hessian: each vertex term depends on the vertex and its
two neighbours only, so its blocks are assembled like those of a three-vertex element.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Callable

import numpy as np
import scipy.sparse as sp

from .._typing import FloatArray

from ..errors import FunctionalError
from ..mesh import measure as _m
from . import assemble
from .base import Functional, psd_blocks

if TYPE_CHECKING:
    from ..mesh.mesh import Mesh
    from ..selection import Selection

__all__ = ["LineCurvatureSq", "MeanCurvatureSq"]

# Morpho skips a vertex whose adjacent edges are shorter than this (MORPHO_EPS).
_EPS = np.finfo(float).eps


class _VertexFunctional(Functional):
    """A functional whose integrand is one value per vertex (grade 0).

    Subclasses define ``_evaluate(mesh, weights, want_gradient)`` returning the per-vertex
    values ``(nv,)`` and, if asked, the gradient of ``sum(weights * values)``.
    """

    grade = 0
    _evaluate: Callable[[Mesh, FloatArray, bool], tuple[FloatArray, Any]]

    def element_grade(self, mesh: Mesh) -> int:
        return 0

    def _vertex_weights(self, mesh, selection):
        """``(nv,)`` 1.0 for the vertices whose terms count, else 0.0."""
        ids = self._selected_ids(mesh, 0, selection)
        if ids is None:
            return np.ones(mesh.nv)
        weights = np.zeros(mesh.nv)
        weights[ids] = 1.0
        return weights

    def integrand(self, mesh: Mesh, selection: Selection | None = None) -> FloatArray:
        """One value per vertex (zero outside the selection)."""
        weights = self._vertex_weights(mesh, selection)
        return self._evaluate(mesh, weights, False)[0] * weights

    def total(self, mesh: Mesh, selection: Selection | None = None) -> float:
        """Sum of the per-vertex integrand."""
        return float(np.sum(self.integrand(mesh, selection)))

    def value_and_gradient(self, mesh: Mesh, selection: Selection | None = None) -> tuple[float, FloatArray]:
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
    ``p`` and outgoing ``q``, which stays finite on straight curves.  So is the Hessian
    (:meth:`hessian`, one 3x3-vertex block per curve vertex), so ``newton`` can use it.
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

    def _turns(self, mesh):
        """Per two-edge vertex: the neighbour ids, the edge vectors ``p`` (in) and ``q`` (out),
        their lengths, unit vectors and the turning angle, and which vertices count (Morpho
        skips a vertex with an edge shorter than its epsilon)."""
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
        lp = np.where(ok, lp, 1.0)
        lq = np.where(ok, lq, 1.0)
        cross = np.cross(_as_3d(p), _as_3d(q))
        theta = np.arctan2(np.sqrt(np.einsum("ni,ni->n", cross, cross)), np.einsum("ni,ni->n", p, q))
        return {"a": a, "v": v, "b": b, "ok": ok, "theta": theta, "lp": lp, "lq": lq,
                "phat": p / lp[:, None], "qhat": q / lq[:, None], "length": 0.5 * (lp + lq)}

    @staticmethod
    def _angle_factors(theta):
        """``theta / sin(theta)`` and ``beta = 2 (sin - theta cos) / sin^3``, the first and
        second derivatives of ``theta^2`` with respect to ``cos(theta)`` up to sign and a
        factor 2, by their series where the closed forms cancel (nearly straight curves).  A
        curve folding back exactly (theta = pi) has no defined direction and is given zero."""
        sin_t = np.sin(theta)
        small = theta < 2e-2
        folded = ~small & (sin_t < 1e-6)
        safe = np.where(small | folded, 1.0, sin_t)
        t2 = theta**2
        ratio = np.where(small, 1.0 + t2 / 6.0 + 7.0 * t2**2 / 360.0 + 31.0 * t2**3 / 15120.0, theta / safe)
        beta = np.where(small, 2.0 / 3.0 + 4.0 * t2 / 15.0 + 4.0 * t2**2 / 63.0 + 8.0 * t2**3 / 675.0,
                        2.0 * (safe - theta * np.cos(theta)) / safe**3)
        return np.where(folded, 0.0, ratio), np.where(folded, 0.0, beta)

    def _evaluate(self, mesh, weights, want_gradient):
        t = self._turns(mesh)
        a, v, b, ok, theta, length = t["a"], t["v"], t["b"], t["ok"], t["theta"], t["length"]
        term = np.where(ok, theta**2 / length, 0.0)
        values = np.bincount(v, weights=term, minlength=mesh.nv)
        if not want_gradient:
            return values, None
        w = weights[v] * ok
        phat, qhat, lp, lq = t["phat"], t["qhat"], t["lp"], t["lq"]
        cos_t = np.cos(theta)[:, None]
        ratio = self._angle_factors(theta)[0][:, None]
        # theta^2 = arccos(c)^2 with c = phat . qhat: d theta^2 = -2 (theta / sin theta) dc,
        # finite on straight curves
        dtheta2_dp = 2.0 * ratio * (cos_t * phat - qhat) / lp[:, None]
        dtheta2_dq = 2.0 * ratio * (cos_t * qhat - phat) / lq[:, None]
        coef = (theta**2 / length**2)[:, None]
        df_dp = (w / length)[:, None] * dtheta2_dp - 0.5 * w[:, None] * coef * phat
        df_dq = (w / length)[:, None] * dtheta2_dq - 0.5 * w[:, None] * coef * qhat
        cells = np.stack([a, v, b], axis=1)
        grads = np.stack([-df_dp, df_dp - df_dq, df_dq], axis=1)
        return values, assemble.scatter_gradient(cells, grads, mesh.nv)

    def hessian(self, mesh: Mesh, selection: Selection | None = None, psd: bool = False) -> sp.csr_matrix:
        """Sparse ``(nv*dim, nv*dim)`` Hessian, vertex-major, exact.

        Each two-edge vertex's term ``theta^2 / l`` depends on its edge vectors ``p`` and
        ``q`` only.  Its Hessian in ``(p, q)`` combines the derivatives of ``theta^2`` as a
        function of ``c = cos theta`` (``-2 theta/sin theta`` and ``beta``, see
        :meth:`_angle_factors`), those of ``c = phat . qhat`` and those of ``l = (|p| + |q|)/2``;
        ``p = x_v - x_a``, ``q = x_b - x_v`` turn it into one ``3x3`` block of ``dim x dim``
        blocks per vertex over ``(a, v, b)``, scattered like any element Hessian.
        ``psd=True`` projects each block onto the positive semidefinite cone first.
        """
        t = self._turns(mesh)
        dim = mesh.dim
        weights = self._vertex_weights(mesh, selection)
        w = weights[t["v"]] * t["ok"]
        theta, L = t["theta"], t["length"]
        P, Q, ph, qh = t["lp"], t["lq"], t["phat"], t["qhat"]
        c = np.cos(theta)
        ratio, beta = self._angle_factors(theta)
        alpha = -2.0 * ratio  # d theta^2 / dc
        eye = np.eye(dim)
        outer = lambda u, z: np.einsum("ni,nj->nij", u, z)  # noqa: E731
        # first derivatives of c, theta^2 and l with respect to (p, q): shape (n, 2, dim)
        dc = np.stack([(qh - c[:, None] * ph) / P[:, None], (ph - c[:, None] * qh) / Q[:, None]], axis=1)
        dT = alpha[:, None, None] * dc
        dL = 0.5 * np.stack([ph, qh], axis=1)
        # second derivatives, (n, 2, dim, 2, dim)
        cI = c[:, None, None] * eye
        pq_sym = outer(ph, qh) + outer(qh, ph)
        d2c = np.empty((theta.size, 2, dim, 2, dim))
        d2c[:, 0, :, 0] = (3.0 * c[:, None, None] * outer(ph, ph) - cI - pq_sym) / (P**2)[:, None, None]
        d2c[:, 1, :, 1] = (3.0 * c[:, None, None] * outer(qh, qh) - cI - pq_sym) / (Q**2)[:, None, None]
        cross_block = (eye - outer(ph, ph) - outer(qh, qh) + c[:, None, None] * outer(ph, qh)) / (P * Q)[:, None, None]
        d2c[:, 0, :, 1] = cross_block
        d2c[:, 1, :, 0] = cross_block.transpose(0, 2, 1)
        d2L = np.zeros_like(d2c)
        d2L[:, 0, :, 0] = 0.5 * (eye - outer(ph, ph)) / P[:, None, None]
        d2L[:, 1, :, 1] = 0.5 * (eye - outer(qh, qh)) / Q[:, None, None]
        s = lambda arr: arr[:, None, None, None, None]  # noqa: E731
        pair = lambda u, z: u[:, :, :, None, None] * z[:, None, None, :, :]  # noqa: E731
        T = theta**2
        # E = T / L:  d2E = d2T / L - (dT dL + dL dT) / L^2 + 2 T dL dL / L^3 - T d2L / L^2
        K = s(alpha / L) * d2c + s(beta / L) * pair(dc, dc)
        K -= (pair(dT, dL) + pair(dL, dT)) / s(L**2)
        K += s(2.0 * T / L**3) * pair(dL, dL) - s(T / L**2) * d2L
        K *= s(w)
        # (p, q) -> (x_a, x_v, x_b): p = x_v - x_a, q = x_b - x_v
        Kpp, Kpq, Kqp, Kqq = K[:, 0, :, 0], K[:, 0, :, 1], K[:, 1, :, 0], K[:, 1, :, 1]
        blocks = np.empty((theta.size, 3, dim, 3, dim))
        blocks[:, 0, :, 0] = Kpp
        blocks[:, 0, :, 1] = Kpq - Kpp
        blocks[:, 0, :, 2] = -Kpq
        blocks[:, 1, :, 0] = Kqp - Kpp
        blocks[:, 1, :, 1] = Kpp - Kpq - Kqp + Kqq
        blocks[:, 1, :, 2] = Kpq - Kqq
        blocks[:, 2, :, 0] = -Kqp
        blocks[:, 2, :, 1] = Kqp - Kqq
        blocks[:, 2, :, 2] = Kqq
        if psd:
            blocks = psd_blocks(blocks)
        cells = np.stack([t["a"], t["v"], t["b"]], axis=1)
        return assemble.scatter_hessian(cells, blocks, mesh.nv)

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
