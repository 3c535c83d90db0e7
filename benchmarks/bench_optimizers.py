"""Optimizer comparison on the cube-to-sphere and Thomson problems (one run, one table).

For each method: iterations, evaluations, wall time, final relative energy error, and the
seconds needed to reach a relative energy error of 1e-4 and 1e-8 (against a converged
Newton reference, or the tabulated Thomson minimum), with ratios to ``relax``.  The
target: newton or lbfgs reaches 1e-8 at least 20x faster than relax reaches 1e-4.

Run: ``python benchmarks/bench_optimizers.py [--budget SECONDS]``
"""

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "examples"))

import shapeopt as so  # noqa: E402
import cube_to_sphere  # noqa: E402
import thomson  # noqa: E402

METHODS = list(so.optimize.METHODS)


def cube_setup(n=8):
    mesh = cube_to_sphere.cube_surface(n)
    prob = so.OptimizationProblem(mesh)
    prob.add_energy(so.Area())
    prob.add_constraint(so.VolumeEnclosed())
    return mesh, prob, {}


def thomson_setup(n=32, seed=0):
    pair, shell = thomson.plugin_potentials()
    mesh = thomson.random_start(n, seed)
    prob = so.OptimizationProblem(mesh)
    prob.add_energy(pair)
    prob.add_local_constraint(shell)
    # a fixed step that is stable from a random start (the paper's 0.01/sqrt(N)) for relax;
    # 0.1 for the line-search methods' first trial
    return mesh, prob, {"relax_stepsize": 0.01 / np.sqrt(n)}


def run(setup, method, reference, budget):
    mesh, prob, options = setup()
    opt = so.ShapeOptimizer(prob, mesh)
    opt.quiet = True
    opt.etol = opt.gtol = 0.0  # run until the error target, the budget, or no further progress
    if method == "relax" and "relax_stepsize" in options:
        opt.stepsize = options["relax_stepsize"]
    reached = {}
    start = time.perf_counter()

    def watch(state):
        err = abs(state.energy - reference) / abs(reference)
        now = time.perf_counter() - start
        for tol in (1e-4, 1e-8):
            if err < tol and tol not in reached:
                reached[tol] = now
        return err < 1e-10 or now > budget

    res = opt.minimize(method, 10**7, callback=watch)
    wall = time.perf_counter() - start
    err = abs(res.energy - reference) / abs(reference)
    return dict(method=method, iterations=res.iterations, n_energy=res.n_energy, n_gradient=res.n_gradient,
                n_hessian=res.n_hessian, wall=wall, error=err, t4=reached.get(1e-4), t8=reached.get(1e-8),
                nv=mesh.nv)


def fmt_time(t):
    return "   never" if t is None else f"{t:8.3f}"


def table(name, rows):
    relax = next(r for r in rows if r["method"] == "relax")
    print(f"\n{name} ({rows[0]['nv']} vertices)")
    print(f"{'method':>20s} {'iters':>7s} {'E evals':>8s} {'grad':>7s} {'Hess':>5s} {'wall s':>8s} {'final err':>10s}"
          f" {'t(1e-4) s':>10s} {'t(1e-8) s':>10s} {'relax t4 / t4':>14s} {'relax t4 / t8':>14s}")
    for r in rows:
        ratio4 = relax["t4"] / r["t4"] if relax["t4"] and r["t4"] else float("nan")
        ratio8 = relax["t4"] / r["t8"] if relax["t4"] and r["t8"] else float("nan")
        print(f"{r['method']:>20s} {r['iterations']:7d} {r['n_energy']:8d} {r['n_gradient']:7d} {r['n_hessian']:5d} "
              f"{r['wall']:8.2f} {r['error']:10.2e} {fmt_time(r['t4']):>10s} {fmt_time(r['t8']):>10s} "
              f"{ratio4:14.1f} {ratio8:14.1f}")
    best = min((r["t8"] for r in rows if r["method"] in ("newton", "lbfgs") and r["t8"]), default=None)
    if relax["t4"] and best:
        verdict = "met" if relax["t4"] / best >= 20 else "NOT met"
        print(f"target (newton/lbfgs to 1e-8 >= 20x faster than relax to 1e-4): {relax['t4'] / best:.0f}x, {verdict}")
    else:
        print("target: relax never reached 1e-4 within the budget (ratio is a lower bound: "
              f"budget / best = {rows[0]['wall'] / best:.0f}x)" if best else "target: not measurable")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--budget", type=float, default=60.0, help="seconds per method and problem")
    args = parser.parse_args(argv)

    _, ref_area_volume, ref = cube_to_sphere.relax_cube(8, "newton", 200, gtol=1e-12)
    cube_ref = ref.energy
    print(f"cube reference (newton, n=8): area {cube_ref:.12f}")
    rows = [run(cube_setup, m, cube_ref, args.budget) for m in METHODS]
    table("cube -> sphere, fixed volume", rows)
    rows = [run(thomson_setup, m, thomson.KNOWN_MINIMA[32], args.budget) for m in METHODS]
    table("Thomson N=32", rows)


if __name__ == "__main__":
    main()
