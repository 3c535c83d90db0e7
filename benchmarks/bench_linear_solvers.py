"""What each linear-solver backend costs Newton: on generated balls, on the Newton matrices of
the confined study's presets, and in the whole confined solve.

    python benchmarks/bench_linear_solvers.py [--presets draft default publication] [--repeats 2]
                                               [--sizes 1e4 3e4 1e5] [--backends superlu pardiso amg]
                                               [--solve-backends superlu pardiso] [--timeout 1800]
                                               [--csv results/linear_solvers.csv]

``--presets`` (the default: draft, default, publication): for each ``--quality`` preset of the
default ``hydrogel confine`` case,

1. the solve with ``linear_solver="auto"`` records the matrices Newton factors in the
   confined stage (the first and the last of the largest order, with their penalized contact
   rows and low-rank rows);
2. each backend factors each recorded matrix in a fresh process: the first factorization
   (PARDISO's includes its analysis), a second one of the same matrix (PARDISO reuses the
   analysis, as Newton does on one pattern), one solve (multigrid, which only preconditions:
   conjugate gradients to 1e-8), the factor's entries (fill) and the process's peak memory;
3. the whole confined solve with each backend forced in place of ``"auto"`` (every
   factorization Newton makes goes to it), in a fresh process each, the backends interleaved
   ``--repeats`` times so that a busy spell of the machine falls on all of them: seconds,
   Newton iterations, c, the seconds inside the backend's factorizations and solves, peak
   memory.  A solve that takes longer than ``--timeout`` seconds is stopped and reported so.

``--sizes``: the convex-model matrix of a swollen generated ball of about that many
tetrahedra, factored by each backend (the earlier table of docs/speed-accuracy.md).

Besides shapeopt's backends (``superlu``, ``pardiso``, ``amg``, ``auto``), ``superlu-blas1``
is SuperLU with numpy's OpenBLAS held to one thread during Newton's steps, as PARDISO's
backend holds it (what that limit is worth without MKL), and two sparse solvers that install
from wheels are measured where they import: ``qdldl`` (LDL^T without pivoting,
AMD ordering; its D gives the inertia where it factors) and ``cholmod`` (CHOLMOD's Cholesky
from the ``cholespy`` wheel: positive definite matrices only; a failed Cholesky of the exact
Hessian says it is not, and Newton factors the convex model instead; the low-rank rows are
added by Woodbury, so the sparse part alone must be positive definite).  Neither is a
dependency of shapeopt; they are adapters of this benchmark only.

Ratios are measured in one run on one machine (CPU, package versions and the MKL/OpenMP
thread settings are printed); the figures are in docs/speed-accuracy.md.
"""

import argparse
import csv
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
PRESETS = ("draft", "default", "publication")


# -- backends of this benchmark only ------------------------------------------------------------

def extra_backends():
    """``qdldl`` and ``cholmod`` as :class:`~shapeopt.optimize.linalg.LinearSolver` backends,
    registered where their wheels import: the names registered."""
    from shapeopt.optimize import linalg

    names = []

    class QDLDL(linalg.LinearSolver):
        name = "qdldl"

        def setup(self, A, low_rank=None):
            import qdldl

            size = A.shape[0]
            if not np.all(np.isfinite(A.data)):
                return linalg.Factorization.failed(size)
            try:
                factor = qdldl.Solver(A.tocsc())
            except Exception:  # a zero pivot: qdldl does not pivot
                return linalg.Factorization.failed(size)
            D = factor.factors()[1]
            negative = int(np.sum(np.asarray(D) <= 0)) if np.all(np.isfinite(D)) else size

            def solve(r):
                r = np.asarray(r, dtype=np.float64)
                if r.ndim == 1:
                    return factor.solve(r)
                return np.column_stack([factor.solve(np.ascontiguousarray(c)) for c in r.T])

            return linalg.with_low_rank(solve, negative, size, low_rank)

    class CHOLMOD(linalg.LinearSolver):
        name = "cholmod"

        def setup(self, A, low_rank=None):
            import cholespy

            size = A.shape[0]
            A = A.tocsr()
            A.sort_indices()
            if not np.all(np.isfinite(A.data)):
                return linalg.Factorization.failed(size)
            try:
                factor = cholespy.CholeskySolverD(size, A.indptr.astype(np.int32), A.indices.astype(np.int32),
                                                  np.ascontiguousarray(A.data, dtype=np.float64),
                                                  cholespy.MatrixType.CSR)
            except ValueError:  # not positive definite: Newton factors the convex model
                return linalg.Factorization.failed(size)

            def solve(r):
                b = np.ascontiguousarray(r, dtype=np.float64)
                x = np.zeros_like(b)
                factor.solve(b, x)
                return x

            return linalg.with_low_rank(solve, 0, size, low_rank)

    class SuperLUOneBLAS(linalg.SuperLU):
        """SuperLU with numpy's OpenBLAS held to one thread during Newton's steps, as
        :meth:`~shapeopt.optimize.linalg.Pardiso.threads` holds it: what that limit alone is
        worth, without MKL."""

        name = "superlu-blas1"
        _blas = None

        def threads(self):
            if self._blas is None:
                from threadpoolctl import ThreadpoolController

                self._blas = ThreadpoolController().select(internal_api="openblas")
            return self._blas.limit(limits=1)

    if "superlu-blas1" not in linalg.LINEAR_SOLVERS:
        linalg.register_linear_solver(SuperLUOneBLAS())
    names.append("superlu-blas1")
    for module, cls in (("qdldl", QDLDL), ("cholespy", CHOLMOD)):
        try:
            __import__(module)
        except ImportError:
            continue
        linalg.register_linear_solver(cls())
        names.append(cls.name)
    return names


def available_backends():
    from shapeopt.optimize.linalg import LINEAR_SOLVERS

    extra_backends()
    return [b for b in ("superlu", "superlu-blas1", "pardiso", "amg", "qdldl", "cholmod") if b in LINEAR_SOLVERS]


class Timed:
    """Stands in for the backend Newton looks up as ``"auto"``: forwards to ``inner`` (or, for
    ``"auto"``, to the backend it chooses), counting the factorizations and timing them and
    the solves; ``keep`` keeps the first and the last matrix factored."""

    def __init__(self, inner, keep=False):
        from shapeopt.optimize.linalg import Factorization, LinearSolver

        stats = self.stats = dict(factorizations=0, factor_s=0.0, solves=0, solve_s=0.0, failed=0, chosen={})
        kept = self.kept = []

        class _Timed(LinearSolver):
            name = inner.name

            def __init__(self, backend, penalized_rows=0):
                self.backend = backend
                self.penalized_rows = penalized_rows

            def for_system(self, size, penalized_rows=0):
                return _Timed(self.backend.for_system(size, penalized_rows), penalized_rows)

            def threads(self):
                return self.backend.threads()

            def setup(self, A, low_rank=None):
                stats["chosen"][self.backend.name] = stats["chosen"].get(self.backend.name, 0) + 1
                t = time.perf_counter()
                f = self.backend.setup(A, low_rank)
                stats["factor_s"] += time.perf_counter() - t
                stats["factorizations"] += 1
                stats["failed"] += not f.ok
                if keep:
                    entry = dict(A=A.tocsr().copy(), low_rank=low_rank, penalized_rows=int(self.penalized_rows),
                                 positive_definite=f.positive_definite, backend=self.backend.name)
                    # the first and the last matrix of the largest order (the confined stage's)
                    if not kept or A.shape[0] > kept[0]["A"].shape[0]:
                        kept[:] = [entry]
                    elif A.shape[0] == kept[0]["A"].shape[0]:
                        kept[1:] = [entry]
                if not f.ok:
                    return f

                def apply(r):
                    t = time.perf_counter()
                    out = f.apply(r)
                    stats["solve_s"] += time.perf_counter() - t
                    stats["solves"] += 1
                    return out

                return Factorization(apply, f.positive_definite, f.size)

        self.solver = _Timed(inner)


# -- one case, in this process ------------------------------------------------------------------

def solve_one(quality, backend, capture=None):
    """The confined solve of preset ``quality`` with ``backend`` forced in place of "auto": a
    dict.  ``capture``: a path to save the first and the last matrix factored (npz)."""
    import resource

    from shapeopt.optimize import linalg, retain_freed_memory
    from shapeopt_hydrogel.study import ConfinementParameters, run_confinement

    retain_freed_memory()  # as the hydrogel command does
    extra_backends()
    timed = Timed(linalg.LINEAR_SOLVERS[backend], keep=capture is not None)
    linalg.LINEAR_SOLVERS["auto"] = timed.solver
    params = ConfinementParameters.preset(quality)
    t = time.perf_counter()
    result = run_confinement(params, progress=False, outputs=("summary",))
    total = time.perf_counter() - t
    stage = result.stages["confined"]
    if capture is not None:
        arrays = {}
        for i, entry in enumerate(timed.kept):
            A = entry["A"]
            arrays.update({f"{i}_data": A.data, f"{i}_indices": A.indices, f"{i}_indptr": A.indptr,
                           f"{i}_shape": np.array(A.shape), f"{i}_penalized": np.array(entry["penalized_rows"]),
                           f"{i}_pd": np.array(-1 if entry["positive_definite"] is None else int(entry["positive_definite"]))})
            if entry["low_rank"] is not None:
                arrays[f"{i}_U"], arrays[f"{i}_rho"] = entry["low_rank"][0], np.array(entry["low_rank"][1])
        np.savez(capture, count=np.array(len(timed.kept)), **arrays)
    s = timed.stats
    return dict(kind="solve", quality=quality, backend=backend, tetrahedra=int(result.mesh_stats["tetrahedra"]),
                c=float(result.c), converged=bool(result.converged), iterations=int(stage.iterations),
                confined_s=float(stage.seconds), total_s=total, factorizations=s["factorizations"],
                factor_s=s["factor_s"], solves=s["solves"], solve_s=s["solve_s"], failed_factorizations=s["failed"],
                chosen=s["chosen"], peak_gb=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20)


def load_captured(path, i):
    import scipy.sparse as sp

    z = np.load(path)
    A = sp.csr_matrix((z[f"{i}_data"], z[f"{i}_indices"], z[f"{i}_indptr"]), shape=tuple(z[f"{i}_shape"]))
    low_rank = (z[f"{i}_U"], float(z[f"{i}_rho"])) if f"{i}_U" in z else None
    return A, low_rank, int(z[f"{i}_penalized"]), int(z[f"{i}_pd"])


def fill(backend, A):
    """The factor's stored entries and, for PARDISO, its own memory report (GB): a dict."""
    from shapeopt.optimize.linalg import AMG, SuperLU

    if backend == "superlu":
        lu = SuperLU._factorize(A)
        return dict(factor_nonzeros=None if lu is None else int(lu.L.nnz + lu.U.nnz))
    if backend == "pardiso":
        from shapeopt.optimize.pardiso import PardisoFactor

        f = PardisoFactor(A)
        # iparm[14..16] (1-based 15-17): peak memory of the analysis, permanent memory, and
        # the factorization's and solve's memory, in KB
        return dict(factor_nonzeros=f.factor_nonzeros,
                    pardiso_memory_gb=float(max(f._iparm[14], f._iparm[15] + f._iparm[16])) / 2**20)
    if backend == "qdldl":
        import qdldl

        try:
            return dict(factor_nonzeros=int(qdldl.Solver(A.tocsc()).factors()[0].nnz + A.shape[0]))
        except Exception:
            return dict(factor_nonzeros=None)
    if backend == "amg":
        import pyamg

        h = pyamg.smoothed_aggregation_solver(AMG.blocked(A), symmetry="symmetric", max_coarse=500)
        return dict(factor_nonzeros=int(sum(level.A.nnz for level in h.levels)), levels=len(h.levels))
    return dict(factor_nonzeros=None)  # cholespy does not expose its factor


def factor_one(path, i, backend):
    """Factor recorded matrix ``i`` of ``path`` with ``backend``: a dict."""
    import resource

    from shapeopt.optimize.linalg import LINEAR_SOLVERS
    from shapeopt.optimize.newton import pcg

    extra_backends()
    A, low_rank, penalized, pd = load_captured(path, i)
    solver = LINEAR_SOLVERS[backend]
    b = np.random.default_rng(1).normal(size=A.shape[0])
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    t = time.perf_counter()
    f = solver.setup(A, low_rank)
    first = time.perf_counter() - t
    row = dict(kind="factor", backend=backend, unknowns=int(A.shape[0]), nonzeros=int(A.nnz),
               penalized_rows=penalized, low_rank_rows=0 if low_rank is None else int(low_rank[0].shape[0]),
               auto_positive_definite=pd, ok=bool(f.ok), positive_definite=f.positive_definite, factor_s=first)
    if f.ok:
        with solver.threads():
            t = time.perf_counter()
            again = solver.setup(A, low_rank)
            row["refactor_s"] = time.perf_counter() - t
            del again

            def matvec(v):
                out = A @ v
                if low_rank is not None:
                    out = out + low_rank[1] * (low_rank[0].T @ (low_rank[0] @ v))
                return out

            t = time.perf_counter()
            if f.positive_definite is None:
                x, iterations, _ = pcg(matvec, b, f, 1e-8, 500)
            else:
                x, iterations = f(b), 0
            row["solve_s"] = time.perf_counter() - t
        row["cg_iterations"] = int(iterations)
        row["residual"] = None if x is None else float(np.linalg.norm(matvec(x) - b) / np.linalg.norm(b))
    row["peak_gb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20
    row["matrix_gb"] = before / 2**20
    del f
    row.update(fill(backend, A))
    return row


# -- generated balls (the earlier table) ----------------------------------------------------------

def newton_matrix(n_tets=None, seed=0, h=None):
    """The convex-model Newton matrix of the default gel on a generated ball of about
    ``n_tets`` tetrahedra (h = 0.1 gives 36,447) or of edge ``h``, swollen and perturbed:
    ``(matrix, tetrahedra)``."""
    import scipy.sparse as sp

    import shapeopt as so
    from shapeopt_hydrogel.study import ConfinementParameters, gel_functional, network_energies

    params = ConfinementParameters()
    if h is None:
        h = 0.1 * (36447.0 / n_tets) ** (1.0 / 3.0)
    reference = so.meshgen.ball(1.0, h=h)
    gel = gel_functional(reference, params)
    rng = np.random.default_rng(seed)
    state = reference.with_vertices(reference.vertices * 1.3 + 1e-3 * h * rng.normal(size=reference.vertices.shape))
    H = gel.hessian(state, psd=True)
    for functional, prefactor in network_energies(gel, params):
        H = H + prefactor * functional.hessian(state, psd=True)
    mu = 1e-3 * float(np.abs(H.diagonal()).mean())
    return (H + mu * sp.identity(H.shape[0])).tocsr(), reference.count(3)


def measure(n_tets, backend):
    """One backend on one generated ball, in this process: a dict."""
    import resource

    from shapeopt.optimize.linalg import LINEAR_SOLVERS
    from shapeopt.optimize.newton import pcg

    extra_backends()
    A, tets = newton_matrix(n_tets)
    solver = LINEAR_SOLVERS[backend]
    b = np.random.default_rng(1).normal(size=A.shape[0])
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    t = time.perf_counter()
    f = solver.setup(A)
    factor = time.perf_counter() - t
    t = time.perf_counter()
    if f.positive_definite is None:
        # a preconditioner that does not solve (multigrid's V-cycle): CG with it to 1e-8
        x, iterations, _ = pcg(lambda v: A @ v, b, f, 1e-8, 500)
    else:
        x, iterations = f(b), 0
    solve = time.perf_counter() - t
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return dict(kind="ball", backend=backend, tetrahedra=int(tets), unknowns=int(A.shape[0]), nonzeros=int(A.nnz),
                factor_s=factor, solve_s=solve, cg_iterations=int(iterations),
                residual=float(np.linalg.norm(A @ x - b) / np.linalg.norm(b)),
                positive_definite=f.positive_definite, peak_gb=peak / 2**20, matrix_gb=before / 2**20)


# -- the driver ------------------------------------------------------------------------------------

def _child(args, timeout):
    """Run this script with ``args`` in a fresh process: its JSON row, or a dict with
    ``error``."""
    try:
        out = subprocess.run([sys.executable, __file__, *args], capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return dict(error=f"stopped after {timeout:.0f} s")
    if out.returncode:
        return dict(error=(out.stderr.strip().splitlines() or ["?"])[-1])
    return json.loads(out.stdout.strip().splitlines()[-1])


def _gb(x):
    return "-" if x is None else f"{x:.2f}"


def run_presets(presets, backends, repeats, timeout, workdir, rows, solve_backends=None):
    captured = {}
    print("\n# Newton's matrices, recorded from the solve with linear_solver='auto'", flush=True)
    for quality in presets:
        path = os.path.join(workdir, f"newton_{quality}.npz")
        row = _child(["--solve", quality, "auto", "--capture", path], timeout)
        if "error" in row:
            print(f"{quality}: auto solve failed: {row['error']}", flush=True)
            continue
        row["repeat"] = 0
        rows.append(row)
        captured[quality] = path
        print(f"{quality}: {row['tetrahedra']} tetrahedra, auto used {row['chosen']}, "
              f"{row['iterations']} iterations, {row['confined_s']:.1f} s", flush=True)

    print("\n# Each backend on the recorded matrices (fresh process each)", flush=True)
    print(f"{'preset':>11} {'matrix':>6} {'unknowns':>8} {'pen.rows':>8} {'backend':>8} {'factor s':>9} {'again s':>8} "
          f"{'solve s':>8} {'CG':>3} {'residual':>9} {'fill':>10} {'peak GB':>7}", flush=True)
    for quality, path in captured.items():
        count = int(np.load(path)["count"])
        for i in range(count):
            for backend in backends:
                row = _child(["--factor", path, str(i), backend], timeout)
                row.update(quality=quality, matrix=("first", "last")[i], backend=backend)
                rows.append(row)
                if "error" in row or not row.get("ok"):
                    print(f"{quality:>11} {row['matrix']:>6} {'':>8} {'':>8} {backend:>8} failed: {row.get('error', 'not factored')}",
                          flush=True)
                    continue
                fill_text = "-" if row.get("factor_nonzeros") is None else f"{row['factor_nonzeros']:,}"
                print(f"{quality:>11} {row['matrix']:>6} {row['unknowns']:>8} {row['penalized_rows']:>8} {backend:>8} "
                      f"{row['factor_s']:9.3f} {row['refactor_s']:8.3f} {row['solve_s']:8.4f} {row['cg_iterations']:>3} "
                      f"{row['residual']:9.1e} {fill_text:>10} {row['peak_gb']:7.2f}", flush=True)

    print(f"\n# The whole confined solve per backend (fresh process each, backends interleaved, {repeats} round(s))",
          flush=True)
    print(f"{'preset':>11} {'round':>5} {'backend':>8} {'total s':>8} {'Newton s':>8} {'it':>4} {'c %':>8} "
          f"{'factor s (n)':>14} {'solve s (n)':>15} {'peak GB':>7}", flush=True)
    order = ["auto", *backends] if solve_backends is None else list(solve_backends)
    for quality in presets:
        for r in range(repeats):
            # rotate the order so no backend always runs first in a round
            for backend in order[r % len(order):] + order[:r % len(order)]:
                row = _child(["--solve", quality, backend], timeout)
                row.update(quality=quality, backend=backend, repeat=r + 1, kind="solve")
                rows.append(row)
                if "error" in row:
                    print(f"{quality:>11} {r + 1:>5} {backend:>8} {row['error']}", flush=True)
                    continue
                print(f"{quality:>11} {r + 1:>5} {backend:>8} {row['total_s']:8.1f} {row['confined_s']:8.1f} "
                      f"{row['iterations']:>4} {row['c']:8.4f} {row['factor_s']:8.1f} ({row['factorizations']:>3}) "
                      f"{row['solve_s']:8.1f} ({row['solves']:>4}) {row['peak_gb']:7.2f}"
                      + ("" if row["converged"] else "  not converged"), flush=True)
    summary(rows, presets, order)


def summary(rows, presets, order):
    """Per preset: each backend's median Newton seconds over the rounds, as a ratio to
    PARDISO's (or auto's where PARDISO is absent)."""
    print("\n# Median Newton seconds per backend, and the ratio to the reference", flush=True)
    for quality in presets:
        med = {}
        for backend in order:
            times = [r["confined_s"] for r in rows if r.get("kind") == "solve" and r.get("quality") == quality
                     and r.get("backend") == backend and r.get("repeat", 0) > 0 and "error" not in r]
            if times:
                med[backend] = float(np.median(times))
        ref = "pardiso" if "pardiso" in med else "auto"
        if ref not in med:
            continue
        print(f"{quality}: " + ", ".join(f"{b} {t:.1f} s ({t / med[ref]:.2f}x)" for b, t in med.items())
              + f"  [reference {ref}]", flush=True)


def run_balls(sizes, backends, timeout, rows):
    print(f"\n{'tetrahedra':>10} {'unknowns':>9} {'backend':>8} {'factor s':>9} {'solve s':>8} {'peak GB':>8} {'residual':>9}")
    for n in sizes:
        for backend in backends:
            row = _child(["--ball", str(n), backend], timeout)
            if "error" in row:
                print(f"{int(n):>10} {backend:>8} failed: {row['error']}", flush=True)
                continue
            rows.append(row)
            print(f"{row['tetrahedra']:>10} {row['unknowns']:>9} {backend:>8} {row['factor_s']:9.3f} {row['solve_s']:8.4f} "
                  f"{row['peak_gb']:8.2f} {row['residual']:9.1e}"
                  + (f"  ({row['cg_iterations']} CG iterations)" if row["cg_iterations"] else ""), flush=True)
    for backend in backends:
        mine = [r for r in rows if r.get("kind") == "ball" and r["backend"] == backend]
        if len(mine) >= 2:
            slope = np.polyfit(np.log([r["unknowns"] for r in mine]), np.log([r["factor_s"] for r in mine]), 1)[0]
            print(f"{backend}: factorization time ~ unknowns^{slope:.2f}")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--presets", nargs="*", choices=PRESETS, default=None,
                        help="the confined study's presets (default: all three, unless --sizes is given)")
    parser.add_argument("--sizes", type=float, nargs="+", default=None, help="generated balls of about this many tetrahedra")
    parser.add_argument("--backends", nargs="+", default=None)
    parser.add_argument("--solve-backends", nargs="+", default=None,
                        help="the backends of the whole solves (default: auto and --backends)")
    parser.add_argument("--repeats", type=int, default=1, help="rounds of whole solves, backends interleaved")
    parser.add_argument("--timeout", type=float, default=1800.0, help="seconds before a case is stopped")
    parser.add_argument("--keep", default=None, metavar="DIR", help="keep the recorded matrices here")
    parser.add_argument("--csv", default=None)
    parser.add_argument("--ball", nargs=2, metavar=("TETS", "BACKEND"), help=argparse.SUPPRESS)
    parser.add_argument("--solve", nargs=2, metavar=("QUALITY", "BACKEND"), help=argparse.SUPPRESS)
    parser.add_argument("--capture", default=None, help=argparse.SUPPRESS)
    parser.add_argument("--factor", nargs=3, metavar=("NPZ", "I", "BACKEND"), help=argparse.SUPPRESS)
    # the earlier interface: --one TETS BACKEND
    parser.add_argument("--one", nargs=2, metavar=("TETS", "BACKEND"), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.ball or args.one:
        tets, backend = args.ball or args.one
        print(json.dumps(measure(float(tets), backend)))
        return 0
    if args.solve:
        print(json.dumps(solve_one(*args.solve, capture=args.capture)))
        return 0
    if args.factor:
        print(json.dumps(factor_one(args.factor[0], int(args.factor[1]), args.factor[2])))
        return 0

    from _machine import machine_report

    backends = args.backends or available_backends()
    print(machine_report())
    print("threads: " + ", ".join(f"{k}={os.environ.get(k, 'unset')}" for k in ("MKL_NUM_THREADS", "OMP_NUM_THREADS",
                                                                              "OPENBLAS_NUM_THREADS")))
    print(f"backends: {', '.join(backends)}", flush=True)
    rows = []
    presets = args.presets if args.presets is not None else ([] if args.sizes else list(PRESETS))
    if presets:
        workdir = args.keep or tempfile.mkdtemp(prefix="linear_solvers_")
        os.makedirs(workdir, exist_ok=True)
        run_presets(presets, backends, args.repeats, args.timeout, workdir, rows, args.solve_backends)
    if args.sizes:
        run_balls(args.sizes, backends, args.timeout, rows)
    if args.csv and rows:
        os.makedirs(os.path.dirname(os.path.abspath(args.csv)), exist_ok=True)
        fields = list(dict.fromkeys(k for row in rows for k in row))
        with open(args.csv, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=fields)
            w.writeheader()
            w.writerows(rows)
    return 0


if __name__ == "__main__":
    sys.path.insert(0, HERE)
    sys.exit(main())
