"""The LinearSolver seam: the backends agree, say when a matrix is indefinite, and Newton
uses whichever it is given (a registered name or an instance)."""

import warnings

import numpy as np
import pytest
import scipy.sparse as sp

import shapeopt as so
from shapeopt.optimize import LINEAR_SOLVERS, LinearSolver
from shapeopt.optimize.linalg import Auto, DenseSolver, Factorization, SuperLU, get_linear_solver

HAVE_PARDISO = "pardiso" in LINEAR_SOLVERS
needs_pardiso = pytest.mark.skipif(not HAVE_PARDISO, reason="the mkl wheel is not installed here")
BACKENDS = [pytest.param(SuperLU(), id="superlu"), pytest.param(DenseSolver(), id="dense"),
            pytest.param(LINEAR_SOLVERS.get("pardiso"), id="pardiso", marks=needs_pardiso)]


def spd(n=30, seed=0):
    rng = np.random.default_rng(seed)
    B = sp.random(n, n, density=0.2, random_state=rng) + sp.identity(n)
    return (B @ B.T + sp.identity(n)).tocsr(), rng


@pytest.mark.parametrize("backend", BACKENDS)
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


@pytest.mark.parametrize("backend", BACKENDS)
def test_backends_report_an_indefinite_matrix(backend):
    A, _ = spd()
    A = A - 50.0 * sp.identity(30)  # shift some eigenvalues below zero
    assert np.linalg.eigvalsh(A.toarray()).min() < 0
    f = backend.setup(A)
    assert f.ok and f.positive_definite is False


@pytest.mark.parametrize("backend", BACKENDS)
def test_backends_report_a_singular_matrix_as_not_definite(backend):
    A, _ = spd()
    A = A.tolil()
    A[:, 3] = 0.0
    A[3, :] = 0.0  # a zero row and column: positive semidefinite, not definite
    f = backend.setup(A.tocsr())
    assert f.positive_definite is not True


@needs_pardiso
def test_pardiso_solves_blocks_of_right_hand_sides_and_a_missing_diagonal():
    f = LINEAR_SOLVERS["pardiso"].setup(sp.csr_matrix(np.array([[0.0, 1.0], [1.0, 0.0]])))
    assert f.ok and f.positive_definite is False  # eigenvalues +1 and -1
    assert np.allclose(f(np.array([1.0, 2.0])), [2.0, 1.0])
    assert np.allclose(f(np.array([[1.0, 3.0], [2.0, 4.0]])), [[2.0, 4.0], [1.0, 3.0]])


@needs_pardiso
@pytest.mark.parametrize("two_level", [False, True], ids=["classic", "two-level"])
def test_pardiso_factors_the_same_matrix_to_the_same_bits_every_time(two_level, monkeypatch):
    """Its conditional-numerical-reproducibility mode, on MKL's thread count, with either
    factorization algorithm: without it the threads of the parallel factorization add in the
    order they finish, and a Newton solve's iterates (and its iteration count, and c)
    differed from run to run."""
    from shapeopt.optimize import pardiso
    from shapeopt.optimize.pardiso import PardisoFactor, _max_threads, load_mkl

    monkeypatch.setattr(pardiso, "TWO_LEVEL_FROM", 0 if two_level else 10**9)
    # large enough for the threads to share the work (without the mode, 6 of 7 repeated
    # factorizations of this matrix solved to other bits)
    mesh = so.meshgen.ball(1.0, h=0.12)
    K = so.LinearElasticity(mesh.copy()).hessian(mesh)
    H = (K - 1e-2 * sp.identity(3 * mesh.nv)).tocsr()  # indefinite
    b = np.random.default_rng(5).normal(size=H.shape[0])
    factors = [PardisoFactor(H) for _ in range(6)]
    assert all(f.ok and f._iparm[33] == _max_threads(load_mkl()) >= 1 and f._iparm[23] == two_level for f in factors)
    assert all(f.negative > 0 and not f.positive_definite for f in factors)
    solutions = [f.solve(b) for f in factors]
    assert all(np.array_equal(x, solutions[0]) for x in solutions[1:])
    assert np.linalg.norm(H @ solutions[0] - b) <= 1e-8 * np.linalg.norm(b)
    assert PardisoFactor((K + 1e-3 * sp.identity(3 * mesh.nv)).tocsr()).positive_definite


@needs_pardiso
def test_pardiso_factors_of_one_pattern_share_its_analysis():
    """Matrices with one sparsity pattern are ordered and analysed once: a factor made on a
    kept analysis solves to the bits of one made afresh, with its own inertia, and several
    live at once (up to MAX_FACTORS on one analysis; more get a new one)."""
    from shapeopt.optimize.pardiso import PardisoAnalysis, PardisoFactor

    mesh = so.meshgen.ball(1.0, h=0.35)
    K = so.LinearElasticity(mesh.copy()).hessian(mesh).tocsr()
    identity = sp.identity(K.shape[0], format="csr")
    shifts = [1e-3, -1e-2, 2e-3, 5e-3, 1e-2, 3e-2]  # one indefinite
    matrices = [(K + s * identity).tocsr() for s in shifts]
    b = np.random.default_rng(7).normal(size=K.shape[0])
    first = PardisoFactor(matrices[0])
    factors = [first] + [PardisoFactor(A, analysis=first.analysis) for A in matrices[1:]]
    per_analysis = PardisoAnalysis.MAX_FACTORS
    assert all(f.analysis is first.analysis for f in factors[:per_analysis])
    assert all(f.analysis is not first.analysis for f in factors[per_analysis:])  # its slots were taken
    for A, f, shift in zip(matrices, factors, shifts):
        alone = PardisoFactor(A)
        assert f.ok and f.positive_definite == (shift > 0) == alone.positive_definite
        assert f.negative == alone.negative
        np.testing.assert_array_equal(f.solve(b), alone.solve(b))
        assert np.linalg.norm(A @ f.solve(b) - b) <= 1e-8 * np.linalg.norm(b)
    # a released factor's slot is used again; another pattern gets its own analysis
    analysis = first.analysis
    del factors, first
    again = PardisoFactor(matrices[1], analysis=analysis)
    assert again.analysis is analysis and np.linalg.norm(matrices[1] @ again.solve(b) - b) <= 1e-8 * np.linalg.norm(b)
    other = PardisoFactor((2.0 * identity).tocsr(), analysis=analysis)  # the diagonal alone
    assert other.ok and other.analysis is not analysis and other.positive_definite
    np.testing.assert_allclose(other.solve(b), 0.5 * b, rtol=1e-15)


@needs_pardiso
def test_pardiso_agrees_with_superlu_on_a_stiffness_matrix():
    mesh = so.meshgen.ball(1.0, h=0.35)
    H = so.LinearElasticity(mesh.copy()).hessian(mesh) + 1e-3 * sp.identity(3 * mesh.nv)
    b = np.random.default_rng(3).normal(size=H.shape[0])
    x = {name: LINEAR_SOLVERS[name].setup(H.tocsr())(b) for name in ("pardiso", "superlu")}
    assert np.allclose(x["pardiso"], x["superlu"], rtol=1e-9, atol=1e-12 * np.abs(x["superlu"]).max())


@needs_pardiso
def test_single_precision_pardiso_is_a_preconditioner_with_the_same_inertia():
    mesh = so.meshgen.ball(1.0, h=0.35)
    H = (so.LinearElasticity(mesh.copy()).hessian(mesh) + 1e-3 * sp.identity(3 * mesh.nv)).tocsr()
    b = np.random.default_rng(3).normal(size=H.shape[0])
    double, single = LINEAR_SOLVERS["pardiso"].setup(H), LINEAR_SOLVERS["pardiso-single"].setup(H)
    x, y = double(b), single(b)
    assert y.dtype == np.float64 and single.positive_definite is True
    relative = np.linalg.norm(y - x) / np.linalg.norm(x)
    assert 1e-12 < relative < 1e-4  # single precision, not double: a preconditioner's accuracy
    shifted = (H - 0.5 * float(np.abs(H.diagonal()).max()) * sp.identity(H.shape[0])).tocsr()
    assert LINEAR_SOLVERS["pardiso-single"].setup(shifted).positive_definite is False
    # conjugate gradients preconditioned by it converge in a few iterations
    from shapeopt.optimize.newton import pcg

    sol, iterations, status = pcg(lambda v: H @ v, b, single, 1e-12, 20)
    assert status == "converged" and iterations <= 4
    assert np.linalg.norm(H @ sol - b) <= 1e-11 * np.linalg.norm(b)


def swollen_gel_matrix(h, seed=0):
    """The matrix Newton preconditions with (the convex model of the default gel's Hessian,
    swollen by 1.3 and perturbed, plus a small shift) on a ball of edge ``h``: the one
    ``benchmarks/bench_linear_solvers.py`` measures the backends on."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "benchmarks" / "bench_linear_solvers.py"
    spec = importlib.util.spec_from_file_location("bench_linear_solvers", path)
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    return bench.newton_matrix(seed=seed, h=h)[0], np.random.default_rng(seed)


def test_amg_preconditions_a_gel_matrix_in_as_many_iterations_on_every_mesh():
    """Multigrid's point: CG's iteration count does not grow with the mesh.  With the
    vertices' coordinates aggregated together (found from the pattern) it is 18 and 20 here
    on 2,046 and 3,096 unknowns; scalar aggregation takes 43-47."""
    from shapeopt.optimize.linalg import AMG
    from shapeopt.optimize.newton import pcg

    amg = LINEAR_SOLVERS["amg"]
    iterations = {}
    for h in (0.4, 0.2):
        A, rng = swollen_gel_matrix(h)
        n = A.shape[0]
        assert AMG.blocked(A).blocksize == (3, 3)
        U, rho = rng.normal(size=(3, n)) / np.sqrt(n), 1e2 * float(A.diagonal().mean())  # three dense rows
        f = amg.setup(A, low_rank=(U, rho))
        assert f.ok and f.positive_definite is None  # a V-cycle says nothing of the inertia
        b = rng.normal(size=n)
        x, its, status = pcg(lambda v: A @ v + rho * (U.T @ (U @ v)), b, f, 1e-8, 300)
        assert status == "converged"
        assert np.linalg.norm(A @ x + rho * U.T @ (U @ x) - b) <= 1e-7 * np.linalg.norm(b)
        iterations[h] = its
    assert max(iterations.values()) <= 30 and max(iterations.values()) <= 1.5 * min(iterations.values()), iterations
    scalar = AMG(block_size=1).setup(A)
    _, scalar_its, _ = pcg(lambda v: A @ v, b, scalar, 1e-8, 300)
    _, block_its, _ = pcg(lambda v: A @ v, b, amg.setup(A), 1e-8, 300)
    assert scalar_its > 2 * block_its


def test_amg_refuses_a_matrix_with_non_finite_entries():
    A, _ = spd()
    A.data[0] = np.nan
    assert not LINEAR_SOLVERS["amg"].setup(A).ok


def test_auto_uses_superlu_below_its_threshold_pardiso_above_and_multigrid_on_the_largest():
    auto = LINEAR_SOLVERS["auto"]
    assert isinstance(auto, Auto)
    assert auto.choose(10) is LINEAR_SOLVERS["superlu"]
    big = LINEAR_SOLVERS["pardiso"] if HAVE_PARDISO else LINEAR_SOLVERS["superlu"]
    assert auto.choose(auto.threshold) is big
    assert auto.choose(auto.multigrid_threshold - 1) is big
    # pyamg is a dependency: multigrid is always registered
    assert auto.choose(auto.multigrid_threshold) is LINEAR_SOLVERS["amg"]
    assert so.optimize.methods.NewtonOptions().linear_solver == "auto"


def test_auto_factors_a_matrix_with_penalized_rows_where_multigrid_would_take_it(monkeypatch):
    """A V-cycle of a matrix with rows held by a large penalty is no approximate inverse:
    such a matrix is factored up to penalized_multigrid_threshold, then multigrid is used
    with a warning that says what it costs."""
    auto = Auto()
    size = auto.multigrid_threshold
    assert auto.for_system(size) is LINEAR_SOLVERS["amg"]
    assert auto.for_system(10, penalized_rows=5) is LINEAR_SOLVERS["superlu"]
    if HAVE_PARDISO:
        assert auto.for_system(size, penalized_rows=5) is LINEAR_SOLVERS["pardiso"]
        assert auto.for_system(auto.penalized_multigrid_threshold - 1, penalized_rows=5) is LINEAR_SOLVERS["pardiso"]
    with pytest.warns(so.ShapeOptWarning, match=r"by multigrid, whose V-cycles approximate such a matrix poorly.*"
                                                r"contact='vertices'"):
        assert auto.for_system(auto.penalized_multigrid_threshold, penalized_rows=5) is LINEAR_SOLVERS["amg"]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        auto.for_system(auto.penalized_multigrid_threshold, penalized_rows=5)  # said once
    # a named backend is what it is
    assert LINEAR_SOLVERS["amg"].for_system(size, penalized_rows=5) is LINEAR_SOLVERS["amg"]


def test_newton_asks_its_backend_for_the_matrix_with_its_penalized_rows():
    """The Newton matrix's factorization goes through for_system with the count of rows held
    by the large penalty in its sparse part (not the dense rows, not the projected ones)."""
    from shapeopt.optimize.newton import _System

    seen = []

    class Recording(SuperLU):
        name = "recording"

        def for_system(self, size, penalized_rows=0):
            seen.append((size, penalized_rows))
            return self

    A, _ = spd()
    n = A.shape[0]
    rows = sp.csr_matrix(np.eye(n)[:2])
    dense = np.ones((1, n))
    system = _System(A, rows, dense, 0.0, 10.0, projected=(sp.csr_matrix(np.eye(n)[2:3]), 1.0))
    assert system.factor(Recording()).ok
    assert seen == [(n, 2)]


def test_registry_lookup():
    assert set(LINEAR_SOLVERS) >= {"superlu", "dense", "auto"}
    assert get_linear_solver("dense") is LINEAR_SOLVERS["dense"]
    mine = DenseSolver()
    assert get_linear_solver(mine) is mine
    with pytest.raises(so.ParameterError, match="registered: superlu"):
        get_linear_solver("umfpack")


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
    backends = [("superlu", "superlu"), ("dense", "dense"), ("counting", counting)]
    if HAVE_PARDISO:
        backends.append(("pardiso", "pardiso"))
    backends.append(("amg", "amg"))
    for name, solver in backends:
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


def openblas_threads():
    import threadpoolctl  # a dependency of shapeopt

    return [i["num_threads"] for i in threadpoolctl.threadpool_info() if i["internal_api"] == "openblas"]


@pytest.mark.parametrize("name", ["auto", "superlu", pytest.param("pardiso", marks=needs_pardiso)])
def test_the_factoring_backends_hold_openblas_to_one_thread_while_newton_steps(name):
    before = openblas_threads()
    with LINEAR_SOLVERS[name].threads():
        assert openblas_threads() and all(n == 1 for n in openblas_threads())
    assert openblas_threads() == before
    with LINEAR_SOLVERS["dense"].threads():  # dense LAPACK keeps its threads
        assert openblas_threads() == before


def test_auto_holds_openblas_to_one_thread_without_mkl_too(monkeypatch):
    without_mkl(monkeypatch)
    before = openblas_threads()
    with Auto().threads():
        assert openblas_threads() and all(n == 1 for n in openblas_threads())
    assert openblas_threads() == before


def test_retain_freed_memory_takes_effect_on_glibc_in_its_own_process():
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-c", "import shapeopt.optimize as o; print(o.retain_freed_memory())"],
                         capture_output=True, text=True, check=True).stdout.strip()
    import platform

    expected = sys.platform.startswith("linux") and platform.libc_ver()[0] == "glibc"
    assert out == str(expected)


@needs_pardiso
def test_pardiso_solves_in_threads_at_once_do_not_share_an_analysis():
    """The backend keeps the last pattern's analysis per thread: factorizations in two
    threads at once (a dask worker's) each get their own PARDISO handle, and solve right."""
    import threading

    backend = LINEAR_SOLVERS["pardiso"]
    mesh = so.meshgen.ball(1.0, h=0.35)
    K = so.LinearElasticity(mesh.copy()).hessian(mesh).tocsr()
    identity = sp.identity(K.shape[0], format="csr")
    b = np.random.default_rng(1).normal(size=K.shape[0])
    residuals, analyses = {}, {}
    start = threading.Barrier(2)

    def work(name, shift):
        A = (K + shift * identity).tocsr()
        start.wait()
        for _ in range(5):
            factor = backend.setup(A)
            x = factor(b)
        residuals[name] = np.linalg.norm(A @ x - b) / np.linalg.norm(b)
        analyses[name] = backend._local.analysis

    threads = [threading.Thread(target=work, args=(name, shift)) for name, shift in (("a", 1e-3), ("b", 5e-3))]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert max(residuals.values()) <= 1e-8
    assert analyses["a"] is not analyses["b"]


def without_mkl(monkeypatch):
    """This process as it is where MKL is not installed: the runtime does not load, and the
    registry holds what ``_register_pardiso`` registers then."""
    from shapeopt.optimize import linalg, pardiso

    monkeypatch.setattr(pardiso, "load_mkl", lambda: None)
    for name in ("pardiso", "pardiso-single"):
        monkeypatch.delitem(linalg.LINEAR_SOLVERS, name, raising=False)
    linalg._register_pardiso()
    return linalg


def test_pardiso_is_registered_only_where_mkl_loads(monkeypatch):
    linalg = without_mkl(monkeypatch)
    assert "pardiso" not in linalg.LINEAR_SOLVERS and "pardiso-single" not in linalg.LINEAR_SOLVERS
    assert {"superlu", "auto", "dense"} <= set(linalg.LINEAR_SOLVERS)


@pytest.mark.parametrize("name", ["pardiso", "pardiso-single"])
def test_pardiso_asked_for_without_mkl_is_an_error_that_says_how_to_install_it(monkeypatch, name):
    """Naming PARDISO where MKL is absent never falls back to another backend: the error
    names the package and the backends there are."""
    without_mkl(monkeypatch)
    message = rf"linear solver '{name}' is not available here: it needs the MKL runtime: pip install mkl.*superlu"
    with pytest.raises(so.ParameterError, match=message):
        get_linear_solver(name)
    with pytest.raises(so.ParameterError, match=message):  # Newton's options fail when made
        so.optimize.methods.NewtonOptions(linear_solver=name)
    # an unknown name is still just unknown
    with pytest.raises(so.ParameterError, match="unknown linear solver 'umfpack'"):
        get_linear_solver("umfpack")
