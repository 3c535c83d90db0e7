"""The LinearSolver seam: the backends agree, say when a matrix is indefinite, and Newton
uses whichever it is given (a registered name or an instance)."""

import numpy as np
import pytest
import scipy.sparse as sp

import shapeopt as so
from shapeopt.optimize import LINEAR_SOLVERS, LinearSolver
from shapeopt.optimize.linalg import DenseSolver, Factorization, SuperLU, get_linear_solver


def spd(n=30, seed=0):
    rng = np.random.default_rng(seed)
    B = sp.random(n, n, density=0.2, random_state=rng) + sp.identity(n)
    return (B @ B.T + sp.identity(n)).tocsr(), rng


@pytest.mark.parametrize("backend", [SuperLU(), DenseSolver()], ids=["superlu", "dense"])
def test_backends_solve_the_sparse_plus_low_rank_matrix(backend):
    A, rng = spd()
    U = rng.normal(size=(2, 30))
    rho = 1e3
    full = A.toarray() + rho * U.T @ U
    b = rng.normal(size=30)
    f = backend.setup(A, low_rank=(U, rho))
    assert f.ok and f.positive_definite
    assert np.allclose(full @ f.apply(b), b, atol=1e-9 * np.abs(b).max())
    assert np.allclose(f(b), f.apply(b))


@pytest.mark.parametrize("backend", [SuperLU(), DenseSolver()], ids=["superlu", "dense"])
def test_backends_report_an_indefinite_matrix(backend):
    A, _ = spd()
    A = A - 50.0 * sp.identity(30)  # shift some eigenvalues below zero
    assert np.linalg.eigvalsh(A.toarray()).min() < 0
    f = backend.setup(A)
    assert f.ok and f.positive_definite is False


def test_registry_lookup():
    assert set(LINEAR_SOLVERS) >= {"superlu", "dense"}
    assert get_linear_solver("dense") is LINEAR_SOLVERS["dense"]
    mine = DenseSolver()
    assert get_linear_solver(mine) is mine
    with pytest.raises(so.ParameterError, match="registered: superlu"):
        get_linear_solver("pardiso")


def ellipse(aspect=0.6, n=24):
    t = np.linspace(0, 2 * np.pi, n + 1)[:-1]
    mesh = so.Mesh(np.c_[np.cos(t), aspect * np.sin(t)], [[i, (i + 1) % n] for i in range(n)])
    prob = so.OptimizationProblem(mesh)
    prob.add_energy(so.Length())
    prob.add_constraint(so.AreaEnclosed())  # a global row: the low-rank term of the factorization
    opt = so.ShapeOptimizer(prob, mesh)
    opt.quiet = True
    return mesh, opt


class CountingSolver(LinearSolver):
    """A backend of our own: SuperLU, counting its factorizations."""

    name = "counting"

    def __init__(self):
        self.setups = 0

    def setup(self, A, low_rank=None):
        self.setups += 1
        inner = SuperLU().setup(A, low_rank)
        return Factorization(inner.apply, inner.positive_definite, inner.size, ok=inner.ok)


def test_newton_answers_the_same_with_every_backend_and_uses_the_one_given():
    results = {}
    counting = CountingSolver()
    for name, solver in (("superlu", "superlu"), ("dense", "dense"), ("counting", counting)):
        mesh, opt = ellipse()
        res = opt.newton(60, linear_solver=solver, etol=0.0, gtol=1e-10)
        assert res.converged and res.criterion == "gtol", name
        results[name] = (res.energy, mesh.vertices.copy())
    assert counting.setups >= 1
    # the answer is the regular 24-gon of the ellipse's area (up to a rigid motion, which the
    # backends may pick differently): same perimeter, equal edges
    for energy, V in results.values():
        assert energy == pytest.approx(results["superlu"][0], rel=1e-10)  # ctol-level area residuals
        edges = np.linalg.norm(np.roll(V, -1, axis=0) - V, axis=1)
        assert np.ptp(edges) < 1e-8 * edges.mean()
    assert np.array_equal(results["counting"][1], results["superlu"][1])  # the same backend, the same path
