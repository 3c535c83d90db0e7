"""Constraint machinery on flat vectors and small meshes: joint projection, several local
constraints per vertex, one-sided active sets with release, reprojection and its warning."""

import warnings

import numpy as np
import pytest
import scipy.sparse as sp

import shapeopt as so
from shapeopt import constraints as C
from shapeopt_hydrogel.potentials import ScalarPotential


def rows(residual, J, onesided=None):
    residual = np.asarray(residual, dtype=float)
    onesided = np.zeros(residual.size, bool) if onesided is None else np.asarray(onesided)
    return C.ConstraintRows(residual, sp.csr_matrix(np.asarray(J, dtype=float)), onesided)


def test_joint_projection_removes_all_non_orthogonal_normals():
    rng = np.random.default_rng(1)
    J = np.array([[1.0, 0.0, 0.0, 0.0], [1.0, 1.0, 0.0, 0.0]])  # far from orthogonal
    g = rng.normal(size=4)
    p, lam = C.project(g, sp.csr_matrix(J), np.ones(4, bool))
    assert np.allclose(J @ p, 0.0, atol=1e-12)
    assert np.allclose(p, [0.0, 0.0, g[2], g[3]])
    # one-at-a-time removal (Morpho's) would leave a normal component: the joint one does not
    one_at_a_time = g - J[0] * (J[0] @ g) / (J[0] @ J[0])
    one_at_a_time -= J[1] * (J[1] @ one_at_a_time) / (J[1] @ J[1])
    assert abs(J[0] @ one_at_a_time) > 1e-3
    assert np.allclose(g - J.T @ lam, p)


def test_fixed_dofs_do_not_move_and_are_excluded_from_the_gram_matrix():
    J = sp.csr_matrix(np.array([[1.0, 1.0, 1.0]]))
    free = np.array([True, True, False])
    p, _ = C.project(np.array([1.0, 0.0, 5.0]), J, free)
    assert p[2] == 0.0 and p[:2] @ [1.0, 1.0] == pytest.approx(0.0)


def test_one_sided_rows_are_active_at_the_bound_and_released_when_pulled_away():
    J = [[0.0, 1.0]]  # the constraint is y >= 0
    at_bound = rows([0.0], J, [True])
    pushed_in = np.array([0.3, 1.0])  # gradient +y: descent -g pushes into the wall
    p, active, lam = C.project_with_active_set(pushed_in, at_bound, np.ones(2, bool), 1e-8)
    assert active.tolist() == [True] and lam[0] > 0 and np.allclose(p, [0.3, 0.0])
    pulled_away = np.array([0.3, -1.0])
    p, active, _ = C.project_with_active_set(pulled_away, at_bound, np.ones(2, bool), 1e-8)
    assert active.tolist() == [False] and np.allclose(p, pulled_away)
    off_bound = rows([0.5], J, [True])
    _, active, _ = C.project_with_active_set(pushed_in, off_bound, np.ones(2, bool), 1e-8)
    assert not active.any()


def test_a_vertex_on_two_level_sets_reprojects_onto_their_intersection():
    mesh = so.Mesh(np.array([[0.9, 0.3, 0.4], [0.2, -1.1, 0.1]]))
    prob = so.OptimizationProblem(mesh)
    prob.add_local_constraint(ScalarPotential(lambda x: np.sum(x * x, axis=1) - 1.0))
    prob.add_local_constraint(ScalarPotential(lambda x: x[:, 2]))
    target = so.ShapeOptimizer(prob, mesh).target
    x, r, violation, steps = C.reproject(target.get(), target.constraint_rows, target.free, 1e-12, 20)
    V = x.reshape(-1, 3)
    assert violation <= 1e-12 and steps > 1
    assert np.allclose(np.linalg.norm(V, axis=1), 1.0) and np.allclose(V[:, 2], 0.0)
    # block diagonal: each row touches the coordinates of one vertex only
    cols = [set(r.jacobian[i].indices // 3) for i in range(r.m)]
    assert r.m == 4 and all(len(c) == 1 for c in cols)


def test_reprojection_warns_when_capped():
    mesh = so.Mesh(np.array([[3.0, 0.0, 0.0]]))
    prob = so.OptimizationProblem(mesh)
    prob.add_local_constraint(ScalarPotential(lambda x: np.sum(x * x, axis=1) - 1.0))
    target = so.ShapeOptimizer(prob, mesh).target
    with pytest.warns(so.ShapeOptWarning, match="maxconstraintsteps=1"):
        _, _, violation, _ = C.reproject(target.get(), target.constraint_rows, target.free, 1e-12, 1)
    assert violation > 1e-3
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        C.reproject(target.get(), target.constraint_rows, target.free, 1e-12, 20)


def test_a_held_contact_whose_row_turns_void_is_released():
    """A surface's face row turns void when its contact slides onto an edge (the edge's row
    holds it then): reprojection must not hold the void row at its bound.  Held, it counted
    as a violation of 1e30 and every trial step that slid a contact was rejected."""
    from shapeopt.constraints.rows import VOID, ConstraintRows

    def rows(x):
        # row 0: a contact on its bound (x0 = 0); row 1: void at x (its contact moved away)
        J = sp.csr_matrix(np.array([[1.0, 0.0], [0.0, 1.0]]))
        return ConstraintRows(np.array([x[0], VOID]), J, np.array([True, True]))

    x, r, violation, steps = C.reproject(np.array([1e-3, 0.5]), rows, np.array([True, True]), 1e-12, 5,
                                         hold=np.array([True, True]))
    assert violation <= 1e-12 and steps == 1
    np.testing.assert_allclose(x, [0.0, 0.5], atol=1e-15)  # the held contact on its bound; the void row untouched


def test_local_rows_of_higher_grade_elements_use_element_gradients():
    mesh = so.Mesh([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]], [[0, 1], [1, 2], [2, 3], [3, 0]])
    prob = so.OptimizationProblem(mesh)
    lc = prob.add_local_constraint(so.Length(), target=1.0)
    r = so.ShapeOptimizer(prob, mesh).target.constraint_rows(mesh.vertices.ravel())
    assert r.span(lc) == slice(0, 4)
    assert np.allclose(r.residual, 0.0)
    assert r.jacobian.shape == (4, 8) and r.jacobian.nnz == 4 * 4
    assert np.allclose(r.jacobian.toarray().sum(axis=1), 0.0)  # translation invariance


def test_the_multipliers_solve_holds_dense_and_redundant_rows():
    """``gram_solve`` on the sparse path (more than 64 rows): many local rows, a few that touch
    every unknown (a mean rotation held), and rows repeated (a contact seen by a vertex and its
    faces): the multipliers reproduce the right-hand side in the rows' span."""
    rng = np.random.default_rng(3)
    n, local = 600, 300
    rows = [sp.random(1, n, density=6 / n, random_state=rng) for _ in range(local)]
    dense = sp.csr_matrix(rng.normal(size=(3, n)))
    J = sp.vstack(rows + [dense, rows[0], rows[5]]).tocsr()  # two repeated rows
    g = rng.normal(size=n)
    b = J @ g  # consistent: in the span of the rows
    lam = C.gram_solve(J, b)
    assert np.linalg.norm(J @ (J.T @ lam) - b) <= 1e-8 * np.linalg.norm(b)
    # the projection removes g's part in the rows' span exactly as a dense least-squares does
    expected, *_ = np.linalg.lstsq(J.toarray().T, g, rcond=None)
    np.testing.assert_allclose(J.T @ lam, J.T @ expected, atol=1e-8 * np.linalg.norm(g))
