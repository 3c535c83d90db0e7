"""One smooth constraint per bead: exact rows, curvature and barrier; a vertex in the crease
between two overlapping beads holds on both, where the beads' union has a kink."""

import numpy as np
import pytest

import shapeopt as so
from shapeopt.testing import check_problem_derivatives
from shapeopt_hydrogel import Beads
from shapeopt_hydrogel.bead_contacts import BeadContacts


def points(seed=0, n=9):
    return so.Mesh(np.random.default_rng(seed).normal(size=(n, 3)) * 1.5)


def test_rows_jacobian_and_curvature_are_exact():
    mesh = points()
    centers = np.array([[0.0, 0.0, 0.0], [1.2, 0.3, -0.4], [-0.5, 1.0, 0.8]])
    contacts = BeadContacts(centers, 0.7)
    prob = so.OptimizationProblem(mesh)
    prob.add_constraint(contacts)
    target = so.ShapeOptimizer(prob, mesh).target
    x = mesh.vertices.ravel().copy()
    rows = target.constraint_rows(x)
    assert rows.m == 9 * 3 and rows.onesided.all() and rows.span(contacts) == slice(0, 27)
    d = x[:, None] - centers.ravel()[None]  # not used: direct check below
    V = mesh.vertices
    expected = (np.sum((V[:, None, :] - centers[None]) ** 2, axis=2) / 0.49 - 1.0).ravel()
    assert np.allclose(rows.residual, expected, rtol=1e-14)
    h = 1e-6
    J = rows.jacobian.toarray()
    for k in range(x.size):
        xp, xm = x.copy(), x.copy()
        xp[k] += h
        xm[k] -= h
        numeric = (target.constraint_rows(xp).residual - target.constraint_rows(xm).residual) / (2 * h)
        assert np.allclose(J[:, k], numeric, atol=1e-7)
    w = np.random.default_rng(1).normal(size=rows.m)
    H = target.constraint_curvature(x, rows, w).toarray()
    for k in range(x.size):
        xp, xm = x.copy(), x.copy()
        xp[k] += h
        xm[k] -= h
        numeric = (w @ target.constraint_rows(xp).jacobian - w @ target.constraint_rows(xm).jacobian) / (2 * h)
        assert np.allclose(H[:, k], numeric, atol=1e-6)


def test_barrier_derivatives_are_exact_within_its_range():
    centers = np.array([[0.0, 0.0, 0.0], [1.3, 0.0, 0.0]])
    rng = np.random.default_rng(2)
    u = rng.normal(size=(6, 3))
    u /= np.linalg.norm(u, axis=1)[:, None]
    mesh = so.Mesh(0.7 * u * (1.0 + 0.02 * rng.random((6, 1))))  # inside the barrier's range of bead 0
    contacts = BeadContacts(centers, 0.7)
    prob = so.OptimizationProblem(mesh)
    prob.add_energy(contacts.barrier(gap=0.1, stiffness=0.3))
    opt = so.ShapeOptimizer(prob, mesh)
    assert opt.total_energy() > 0
    g_err, h_err = check_problem_derivatives(opt, h=1e-7)
    assert g_err < 1e-6 and h_err < 1e-5


def test_a_vertex_in_the_crease_of_two_overlapping_beads_rests_on_both():
    # two beads of radius 1 whose centres are 1.6 apart overlap; a vertex pulled towards the
    # midpoint of their centres ends on the circle where the spheres meet, at distance
    # sqrt(1 - 0.8^2) = 0.6 from the axis, with both rows active
    centers = np.array([[-0.8, 0.0, 0.0], [0.8, 0.0, 0.0]])
    for method in ("newton", "relax"):
        mesh = so.Mesh(np.array([[0.05, 0.9, 0.1]]))
        prob = so.OptimizationProblem(mesh)
        prob.add_energy(so.functionals.get("ScalarPotential")(lambda x, y, z: 0.5 * (x * x + y * y + z * z)))
        contacts = prob.add_constraint(Beads(centers, 1.0).constraint())
        opt = so.ShapeOptimizer(prob, mesh)
        opt.quiet = True
        res = opt.minimize(method, 3000 if method == "relax" else 50, etol=0.0, gtol=1e-8)
        assert res.converged, (method, res)
        x = mesh.vertices[0]
        assert abs(x[0]) < 1e-6 and np.hypot(x[1], x[2]) == pytest.approx(0.6, abs=1e-8)
        assert res.active == 2 and res.min_multiplier > 0  # both beads push
        assert isinstance(contacts, BeadContacts)


def test_bad_input():
    with pytest.raises(so.ParameterError, match="radius"):
        BeadContacts([[0, 0, 0]], 0.0)
    with pytest.raises(so.ParameterError, match="centers"):
        BeadContacts(np.zeros((0, 3)), 1.0)
