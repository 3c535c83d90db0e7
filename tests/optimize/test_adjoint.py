"""The adjoint sensitivities of a constrained minimum (shapeopt.optimize.adjoint) against exact
derivatives: the least perimeter of a polygon enclosing an area, minimized again, and a
renumbering of its vertices that must change nothing."""

import numpy as np
import pytest

import shapeopt as so
from shapeopt.errors import ParameterError
from shapeopt.optimize.adjoint import adjoint

N = 24


def _loop(order=None):
    """An ellipse of ``N`` vertices, numbered in ``order`` (default: around it)."""
    t = np.linspace(0, 2 * np.pi, N, endpoint=False)
    order = np.arange(N) if order is None else np.asarray(order)
    vertices = np.empty((N, 2))
    vertices[order] = np.c_[np.cos(t), 0.6 * np.sin(t)]
    return so.Mesh(vertices, [[order[i], order[(i + 1) % N]] for i in range(N)])


def _problem(mesh, area):
    problem = so.OptimizationProblem(mesh)
    problem.add_energy(so.Length())
    problem.add_constraint(so.AreaEnclosed(), target=area)
    return problem


def _solved(area, mesh=None):
    mesh = _loop() if mesh is None else mesh
    opt = so.ShapeOptimizer(_problem(mesh, area), mesh)
    opt.quiet = True
    opt.etol = 0.0  # the force test alone: the rates below are those of a minimum
    result = opt.newton(200)
    assert result.converged, result.message
    return mesh


def test_the_least_perimeter_moves_with_its_area_as_the_regular_polygon_says():
    # the minimizer is the regular N-gon, whose perimeter grows as sqrt(area): dL/dA = L / (2 A)
    area = 2.0
    mesh = _solved(area)
    adj = adjoint(_problem(mesh, area), mesh, so.Length())
    L = so.Length().total(mesh)
    assert L == pytest.approx(2 * N * np.sin(np.pi / N) * np.sqrt(2 * area / (N * np.sin(2 * np.pi / N))), rel=1e-9)
    rate = adj.derivative(lambda t: _problem(mesh, area + t), 1e-5)
    assert rate == pytest.approx(L / (2 * area), rel=1e-7)
    assert adj.residual < 1e-8
    assert adj.active.sum() == 1


def test_the_rate_agrees_with_minimizing_again():
    area, h = 2.0, 1e-4
    mesh = _solved(area)
    rate = adjoint(_problem(mesh, area), mesh, so.Length()).derivative(lambda t: _problem(mesh, area + t), 1e-5)
    lengths = [so.Length().total(_solved(area + s * h, mesh.copy())) for s in (1, -1)]
    assert rate == pytest.approx((lengths[0] - lengths[1]) / (2 * h), rel=1e-6)


def test_the_numbering_of_the_vertices_does_not_change_the_rate():
    area = 2.0
    rates = []
    for order in (None, np.random.default_rng(5).permutation(N)):
        mesh = _solved(area, _loop(order))
        rates.append(adjoint(_problem(mesh, area), mesh, so.Length()).derivative(lambda t: _problem(mesh, area + t), 1e-5))
    assert rates[1] == pytest.approx(rates[0], rel=1e-9)


def test_a_perturbed_problem_with_other_rows_is_refused():
    area = 2.0
    mesh = _solved(area)
    adj = adjoint(_problem(mesh, area), mesh, so.Length())
    with pytest.raises(ParameterError, match="same constraints"):
        adj.derivative(lambda t: _free(mesh), 1e-5)


def _free(mesh):
    problem = so.OptimizationProblem(mesh)
    problem.add_energy(so.Length())
    return problem


def test_a_parameter_block_must_be_among_the_unknowns():
    mesh = _solved(2.0)
    with pytest.raises(ParameterError, match="not among the problem's unknowns"):
        adjoint(_problem(mesh, 2.0), mesh, so.Length(), parameters=(so.Unknowns(np.zeros((1, 2))),))


def test_superlu_solves_the_adjoint_where_mkl_is_not_installed(monkeypatch):
    from shapeopt.optimize import pardiso

    area = 2.0
    mesh = _solved(area)
    rates = []
    for mkl in (True, False):
        if not mkl:
            monkeypatch.setattr(pardiso, "load_mkl", lambda: None)
        adj = adjoint(_problem(mesh, area), mesh, so.Length())
        rates.append(adj.derivative(lambda t: _problem(mesh, area + t), 1e-5))
        assert adj.residual < 1e-10
    assert rates[1] == pytest.approx(rates[0], rel=1e-10)
