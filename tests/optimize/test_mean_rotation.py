"""MeanRotation: the rows against the moment computed independently, the weights against a
solid ball's inertia, translations invisible, the Jacobian against differences, and a gel whose
energy does not see rotations held by Newton at no cost."""

import numpy as np
import pytest
import scipy.spatial

import shapeopt as so
from shapeopt.constraints import MeanRotation
from shapeopt.errors import ParameterError
from test_contact_strategy import swelling_gel


def rotation(axis, angle):
    n = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -n[2], n[1]], [n[2], 0, -n[0]], [-n[1], n[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


@pytest.fixture(scope="module")
def lumpy_ball():
    """A ball with its vertices moved at random (no symmetry left)."""
    ball = so.meshgen.ball(1.0, h=0.45, seed=3)
    rng = np.random.default_rng(0)
    return ball.with_vertices(ball.vertices + 0.03 * rng.standard_normal(ball.vertices.shape))


def held(mesh, **kw):
    constraint = MeanRotation(**kw)
    so.OptimizationProblem(mesh).add_constraint(constraint)
    return constraint


def test_the_rows_are_the_weighted_moment_about_the_centroid(lumpy_ball):
    X = lumpy_ball.vertices
    rng = np.random.default_rng(1)
    w = rng.uniform(0.5, 2.0, len(X))
    hold = held(lumpy_ball, weights=w)
    assert np.allclose(hold.residual(lumpy_ball), 0.0, atol=1e-15)
    R = rotation([0.3, -1.0, 0.5], 0.4)
    x = X @ R.T + [0.2, -0.1, 0.7]  # turned and moved
    W = w / w.sum()
    a = X - W @ X
    expected = (W[:, None] * np.cross(a, x)).sum(axis=0)  # sum w (X - X_bar) x x, the target X's own (zero)
    assert np.allclose(hold.residual(lumpy_ball.with_vertices(x)), expected, rtol=1e-12, atol=1e-15)
    assert np.linalg.norm(expected) > 0.05


def test_translations_are_not_rotations(lumpy_ball):
    X = lumpy_ball.vertices
    hold = held(lumpy_ball)
    assert np.allclose(hold.residual(lumpy_ball.with_vertices(X + [1.0, -2.0, 0.5])), 0.0, atol=1e-14)
    # nor is a uniform swelling
    assert np.allclose(hold.residual(lumpy_ball.with_vertices(1.44 * X + [0.1, 0, 0])), 0.0, atol=1e-14)


def test_the_default_weights_give_a_solid_balls_inertia():
    # a uniform solid ball of radius R: sum w a x (Q a) = sin(angle) 2 R^2 / 5 n for a turn Q about n
    ball = so.meshgen.ball(1.0, h=0.25, seed=0)
    hold = held(ball)
    n = np.array([1.0, 2.0, -2.0]) / 3.0
    turned = ball.with_vertices(ball.vertices @ rotation(n, 0.3).T)
    assert np.allclose(hold.residual(turned), np.sin(0.3) * 0.4 * n, rtol=0.03, atol=2e-3)


def test_the_jacobian_matches_differences_of_the_residual(lumpy_ball):
    hold = held(lumpy_ball)
    prob = so.OptimizationProblem(lumpy_ball)
    prob.add_constraint(hold)
    target = so.ShapeOptimizer(prob, lumpy_ball).target
    x = lumpy_ball.vertices.ravel() + 0.01
    rows = target.constraint_rows(x)
    v = np.random.default_rng(2).standard_normal(x.size)
    eps = 1e-6
    plus = hold.residual(lumpy_ball.with_vertices((x + eps * v).reshape(-1, 3)))
    minus = hold.residual(lumpy_ball.with_vertices((x - eps * v).reshape(-1, 3)))
    assert np.allclose(rows.jacobian @ v, (plus - minus) / (2 * eps), rtol=1e-8, atol=1e-10)
    assert rows.dense.all() and not rows.onesided.any() and rows.m == 3
    assert target.constraint_curvature(x, rows, np.ones(3)).nnz == 0


def test_in_the_plane_one_row():
    rng = np.random.default_rng(4)
    r, t = np.sqrt(rng.uniform(0, 1, 80)), rng.uniform(0, 2 * np.pi, 80)
    P = np.c_[r * np.cos(t), r * np.sin(t)]
    disc = so.Mesh(P, scipy.spatial.Delaunay(P).simplices)
    hold = held(disc)
    c, s = np.cos(0.2), np.sin(0.2)
    turned = disc.with_vertices(P @ np.array([[c, -s], [s, c]]).T)
    w = np.zeros(len(P))
    np.add.at(w, disc.cells(2), disc.measures(2)[:, None] / 3)
    w /= w.sum()
    a = P - w @ P
    assert hold.residual(turned).shape == (1,)
    assert hold.residual(turned)[0] == pytest.approx(s * (w * (a**2).sum(axis=1)).sum(), rel=1e-12)


def test_held_a_freely_swelling_gel_ends_where_it_would_free():
    # a free gel may turn at no cost, an exact symmetry of the discrete problem too: holding its
    # rotation costs nothing, from a start turned away from the reference as well
    free_mesh, free_problem = swelling_gel(surface_h=0.6)
    free = so.ShapeOptimizer(free_problem, free_mesh)
    free.quiet = True
    free_result = free.newton(100, gtol=1e-10)
    mesh, problem = swelling_gel(surface_h=0.6)
    hold = MeanRotation()
    problem.add_constraint(hold)
    mesh.vertices = mesh.vertices @ rotation([1.0, 1.0, 0.0], 0.1).T
    assert np.linalg.norm(hold.residual(mesh)) > 1e-3
    opt = so.ShapeOptimizer(problem, mesh)
    opt.quiet = True
    result = opt.newton(100, gtol=1e-10)
    assert free_result.converged and result.converged
    assert result.energy == pytest.approx(free_result.energy, rel=1e-10)
    volume = so.Volume().total
    assert volume(mesh) == pytest.approx(volume(free_mesh), rel=1e-9)
    assert np.allclose(hold.residual(mesh), 0.0, atol=1e-10)


def test_errors_say_what_to_pass(lumpy_ball):
    with pytest.raises(ParameterError, match=r"\(nv, 2\) or \(nv, 3\)"):
        MeanRotation(np.zeros(5))
    with pytest.raises(ParameterError, match="positive"):
        MeanRotation(weights=-np.ones(lumpy_ball.nv))
    with pytest.raises(ParameterError, match="this mesh's vertices"):
        held(lumpy_ball, reference=np.zeros((3, 3)))
    with pytest.raises(ParameterError, match="add_constraint"):
        MeanRotation().residual(lumpy_ball)
