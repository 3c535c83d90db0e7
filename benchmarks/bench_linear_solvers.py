"""Cost of the Newton preconditioner's factorization, per backend and mesh size.

    python benchmarks/bench_linear_solvers.py [--sizes 1e4 3e4 1e5] [--backends superlu pardiso]
                                               [--csv results/linear_solvers.csv]

For each size, a generated ball (``so.meshgen.ball``) is swollen with a small random
perturbation, and the matrix Newton factors there is assembled: the convex model (element blocks projected onto
the PSD cone) of the gel and its network plus the Levenberg-Marquardt shift.  Each backend
factors it (in a fresh process, so the peak memory is its own) and solves one right-hand side
(multigrid, which only preconditions: by CG to 1e-8, its iterations reported);
the table gives seconds, the residual and the peak resident memory.  Ratios are measured in one
run on one machine (CPU and package versions are printed).
"""

import argparse
import csv
import json
import os
import subprocess
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))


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
    """One backend on one size, in this process: a JSON line."""
    import resource

    from shapeopt.optimize.linalg import LINEAR_SOLVERS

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
        from shapeopt.optimize.newton import pcg

        x, iterations, _ = pcg(lambda v: A @ v, b, f, 1e-8, 500)
    else:
        x, iterations = f(b), 0
    solve = time.perf_counter() - t
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return dict(backend=backend, tetrahedra=int(tets), unknowns=int(A.shape[0]), nonzeros=int(A.nnz),
                factor_s=factor, solve_s=solve, cg_iterations=int(iterations),
                residual=float(np.linalg.norm(A @ x - b) / np.linalg.norm(b)),
                positive_definite=f.positive_definite, peak_rss_gb=peak / 2**20, matrix_rss_gb=before / 2**20)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=float, nargs="+", default=[1e4, 3e4, 1e5])
    parser.add_argument("--backends", nargs="+", default=None)
    parser.add_argument("--csv", default=None)
    parser.add_argument("--one", nargs=2, metavar=("TETS", "BACKEND"), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.one:
        print(json.dumps(measure(float(args.one[0]), args.one[1])))
        return 0
    from shapeopt.optimize.linalg import LINEAR_SOLVERS

    from _machine import machine_report

    backends = args.backends or [b for b in ("superlu", "pardiso", "amg") if b in LINEAR_SOLVERS]
    print(machine_report())
    rows = []
    print(f"{'tetrahedra':>10} {'unknowns':>9} {'backend':>8} {'factor s':>9} {'solve s':>8} {'peak GB':>8} {'residual':>9}")
    for n in args.sizes:
        for backend in backends:
            out = subprocess.run([sys.executable, __file__, "--one", str(n), backend], capture_output=True, text=True)
            if out.returncode:
                print(f"{int(n):>10} {backend:>8} failed: {out.stderr.strip().splitlines()[-1:]}")
                continue
            row = json.loads(out.stdout.strip().splitlines()[-1])
            rows.append(row)
            print(f"{row['tetrahedra']:>10} {row['unknowns']:>9} {backend:>8} {row['factor_s']:9.3f} {row['solve_s']:8.4f} "
                  f"{row['peak_rss_gb']:8.2f} {row['residual']:9.1e}"
                  + (f"  ({row['cg_iterations']} CG iterations)" if row["cg_iterations"] else ""), flush=True)
    for backend in backends:
        mine = [r for r in rows if r["backend"] == backend]
        if len(mine) >= 2:
            slope = np.polyfit(np.log([r["unknowns"] for r in mine]), np.log([r["factor_s"] for r in mine]), 1)[0]
            print(f"{backend}: factorization time ~ unknowns^{slope:.2f}")
    if args.csv and rows:
        os.makedirs(os.path.dirname(os.path.abspath(args.csv)), exist_ok=True)
        with open(args.csv, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
    return 0


if __name__ == "__main__":
    sys.path.insert(0, HERE)
    sys.exit(main())
