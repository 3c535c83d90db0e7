"""Free swelling on the paper's own mesh (sphereweighted.mesh, 10298 tetrahedra, phi0 = 0.6):
the paper's fixed-step relax (stepsize 0.1) to 1e-4 relative volume error versus Newton to
1e-4 and to 1e-10, in one run, with the ratios.

Morpho needed 282 s with relax and 25 s with conjugate gradients to reach 1e-4, and never got
below 1.4e-6.  Targets (issue 4): Newton under 1 s to 1e-4 and under 2 s to 1e-10.

    python benchmarks/bench_free_swelling.py [--budget SECONDS] [--mesh PATH]

relax stops at the error target or when the time budget (default 300 s) runs out; the table
then reports the error it reached.
"""

import argparse
import time
import warnings
from pathlib import Path

import numpy as np

import shapeopt as so
from shapeopt_hydrogel import Hydrogel, swelling_ratio

PAPER = dict(a=0.0, b=1.0, c=0.499, d=-1.0, phiref=0.0359465, phi0=0.6)
TARGET_RATIO = swelling_ratio(0.6)  # V_f / V_i = 5.961254451...: the true root for phi0 = 0.6, to full precision
MESH = Path(__file__).resolve().parents[1] / "examples" / "data" / "sphereweighted.mesh"


def run(ref, method, tolerance, budget, stepsize=0.1, max_iterations=10**7):
    """Swell a copy of ``ref`` with ``method`` until the relative volume error is below
    ``tolerance`` or ``budget`` seconds pass; returns (iterations, seconds, error, errors, times)."""
    gel = Hydrogel(ref, **PAPER)
    mesh = ref.copy()
    prob = so.OptimizationProblem(mesh)
    prob.add_energy(gel)
    opt = so.ShapeOptimizer(prob, mesh)
    opt.quiet = True
    opt.etol = opt.gtol = 0.0  # stop on the volume error only
    opt.stepsize = stepsize
    target = TARGET_RATIO * ref.measures(3).sum()
    cells = ref.cells(3)
    errors, times = [], []

    def error_of(x):
        X = x.reshape(-1, 3)[cells]
        volume = np.abs(np.einsum("ni,ni->n", np.cross(X[:, 1] - X[:, 0], X[:, 2] - X[:, 0]), X[:, 3] - X[:, 0])).sum() / 6
        return abs(volume / target - 1)

    def callback(state):
        errors.append(error_of(state.x))
        times.append(state.time)
        return errors[-1] < tolerance or state.time > budget

    errors.append(error_of(mesh.vertices.ravel()))
    times.append(0.0)
    started = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", so.ShapeOptWarning)  # rejected trial steps warn
        result = opt.minimize(method, max_iterations, callback=callback)
    seconds = time.perf_counter() - started
    return result.iterations, seconds, errors[-1], np.array(errors), np.array(times)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--budget", type=float, default=300.0, help="time budget of relax in seconds (default 300)")
    parser.add_argument("--mesh", default=str(MESH), help="mesh file (default: the paper's sphereweighted.mesh)")
    args = parser.parse_args(argv)
    ref = so.read(args.mesh)
    print(f"mesh {Path(args.mesh).name}: {ref.count(0)} vertices, {ref.count(3)} tetrahedra; phi0 = 0.6, "
          f"target V/V_i = {TARGET_RATIO}")
    rows = [
        ("relax (stepsize 0.1)", "relax", 1e-4, args.budget),
        ("newton", "newton", 1e-4, args.budget),
        ("newton", "newton", 1e-10, args.budget),
    ]
    measured = []
    for label, method, tolerance, budget in rows:
        iterations, seconds, error, _, _ = run(ref, method, tolerance, budget)
        measured.append((label, tolerance, iterations, seconds, error))
    relax_seconds = measured[0][3]
    print(f"{'method':22s} {'target':>8s} {'iterations':>10s} {'seconds':>9s} {'error reached':>14s} {'relax/this':>10s}")
    for label, tolerance, iterations, seconds, error in measured:
        note = "" if error < tolerance else "  (budget ran out)"
        print(f"{label:22s} {tolerance:8.0e} {iterations:10d} {seconds:9.3f} {error:14.2e} {relax_seconds / seconds:10.1f}{note}")
    print("Morpho (paper's machine): relax 282 s, conjugate gradient 25 s to 1e-4; never below 1.4e-6.")


if __name__ == "__main__":
    main()
