"""Degrees of freedom as blocks: the layout, extra unknowns coupled to vertices through a
term with mixed Hessian blocks (one Newton solve), fields through Newton, and the free mask."""

import numpy as np
import pytest
import scipy.sparse as sp

import shapeopt as so
from shapeopt.dofs import DofLayout, FieldBlock, Unknowns, VertexBlock
from shapeopt.testing import check_problem_derivatives


class AnchorSprings(so.Term):
    """``k/2 sum_i |x_i - a|^2``: every vertex tied to a movable anchor ``a`` (Unknowns)."""

    def __init__(self, anchor, k=1.0):
        self.anchor, self.k = anchor, k

    def gradients(self, state, layout):
        X, a = state.mesh.vertices, state[self.anchor][0]
        D = X - a
        value = 0.5 * self.k * float(np.sum(D * D))
        parts = []
        if layout.vertex_block is not None:
            parts.append((layout.vertex_block, self.k * D))
        if self.anchor in layout:
            parts.append((self.anchor, -self.k * D.sum(axis=0)[None, :]))
        return value, parts

    def hessians(self, state, layout, psd=False):
        nv, dim = state.mesh.vertices.shape
        vb = layout.vertex_block
        return [((vb, vb), self.k * sp.identity(nv * dim, format="csr")),
                ((self.anchor, self.anchor), self.k * nv * sp.identity(dim, format="csr")),
                ((vb, self.anchor), sp.csr_matrix(-self.k * np.tile(np.eye(dim), (nv, 1))))]

    def has_hessian(self, layout):
        return True


class Tethers(so.Term):
    """``K/2 sum_i |x_i - p_i|^2``: every vertex tied to its own fixed point ``p_i``."""

    def __init__(self, points, K=1.0):
        self.points, self.K = np.asarray(points, float), K

    def gradients(self, state, layout):
        D = state.mesh.vertices - self.points
        return 0.5 * self.K * float(np.sum(D * D)), [(layout.vertex_block, self.K * D)]

    def hessians(self, state, layout, psd=False):
        return [((layout.vertex_block, layout.vertex_block), self.K * sp.identity(self.points.size, format="csr"))]

    def has_hessian(self, layout):
        return True


def anchored_points(k=2.0, K=3.0, seed=0):
    rng = np.random.default_rng(seed)
    P = rng.normal(size=(7, 3))
    mesh = so.Mesh(P + 0.3 * rng.normal(size=P.shape))  # points only (grade 0)
    anchor = Unknowns([[1.0, -2.0, 0.5]], name="anchor")
    prob = so.OptimizationProblem(mesh)
    prob.add_unknowns(anchor)
    prob.add_energy(AnchorSprings(anchor, k))
    prob.add_energy(Tethers(P, K))
    opt = so.ShapeOptimizer(prob, mesh)
    opt.quiet = True
    return mesh, anchor, P, opt


def test_layout_places_blocks_in_one_vector():
    mesh, anchor, _, opt = anchored_points()
    layout = opt.layout
    assert [type(b) for b in layout.blocks] == [VertexBlock, Unknowns]
    assert layout.n == mesh.nv * 3 + 3 and layout.slice(anchor) == slice(21, 24)
    x = layout.get()
    assert np.array_equal(x[:21], mesh.vertices.ravel()) and np.array_equal(x[21:], anchor.values.ravel())
    with pytest.raises(so.ParameterError, match="twice"):
        DofLayout([anchor, anchor])


def test_mixed_vertex_and_unknowns_derivatives_are_exact():
    *_, opt = anchored_points()
    g_err, h_err = check_problem_derivatives(opt)
    assert g_err < 1e-8 and h_err < 1e-8


def test_newton_moves_vertices_and_the_anchor_together_to_the_analytic_minimum():
    k, K = 2.0, 3.0
    mesh, anchor, P, opt = anchored_points(k, K)
    res = opt.newton(20, etol=0.0, gtol=1e-12, steplimit=0.0)
    assert res.converged and res.method == "newton" and res.n_hessian > 0
    # a quadratic energy: each step is exact but for the Levenberg-Marquardt shift (1e-3 of
    # the Hessian's scale at the start, shrinking with the residual squared)
    assert res.iterations <= 5
    # stationarity: a = mean(x) = mean(p), and x_i = (k a + K p_i) / (k + K)
    a = P.mean(axis=0)
    assert np.allclose(anchor.values[0], a, atol=1e-12)
    assert np.allclose(mesh.vertices, (k * a + K * P) / (k + K), atol=1e-12)


def test_fixed_unknowns_stay():
    mesh, anchor, P, _ = anchored_points()
    anchor2 = Unknowns(anchor.values, name="anchor", fixed=[[True, True, True]])
    prob = so.OptimizationProblem(mesh)
    prob.add_unknowns(anchor2)
    prob.add_energy(AnchorSprings(anchor2, 2.0))
    prob.add_energy(Tethers(P, 3.0))
    opt = so.ShapeOptimizer(prob, mesh)
    opt.quiet = True
    opt.newton(20, etol=0.0, gtol=1e-12)
    assert np.array_equal(anchor2.values, anchor.values)
    assert np.allclose(mesh.vertices, (2.0 * anchor.values + 3.0 * P) / 5.0, atol=1e-12)


def test_a_field_problem_runs_newton_with_field_hessians():
    # the Dirichlet energy of a field on [0, 1] with both ends held: the linear profile
    m = so.Mesh(np.linspace(0, 1, 21)[:, None], [[i, i + 1] for i in range(20)])
    phi = so.Field(m, np.sin(7 * m.vertices[:, 0]) + 2.0)
    phi.values[0], phi.values[-1] = 1.0, 3.0
    prob = so.OptimizationProblem(m)
    prob.add_energy(so.GradSq(phi))
    prob.add_energy(so.NormSq(phi), prefactor=0.0)  # a field Hessian of a second functional
    prob.fix([0, 20])
    opt = so.FieldOptimizer(prob, phi)
    opt.quiet = True
    g_err, h_err = check_problem_derivatives(opt)
    assert g_err < 1e-7 and h_err < 1e-7
    res = opt.newton(10, etol=0.0, gtol=1e-10, steplimit=0.0)
    assert res.method == "newton" and res.converged and res.iterations <= 5
    assert np.allclose(phi.values, 1.0 + 2.0 * m.vertices[:, 0], atol=1e-10)


def test_a_mixed_vertex_and_field_functional_without_mixed_blocks_falls_back():
    m = so.Mesh(np.linspace(0, 1, 6)[:, None], [[i, i + 1] for i in range(5)])
    phi = so.Field(m, m.vertices[:, 0] ** 2)
    prob = so.OptimizationProblem(m)
    prob.add_energy(so.GradSq(phi))
    layout = DofLayout([VertexBlock(m), FieldBlock(phi)])
    opt = so.optimize.Optimizer(prob, layout)
    assert not opt.target.has_hessian and "GradSq" in opt.target.missing_hessians()
    g_err, h_err = check_problem_derivatives(opt)
    assert g_err < 1e-7 and h_err is None
