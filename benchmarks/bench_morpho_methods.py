"""Morpho's methods, measured: relax, conjugate gradients and newton(1) loops on the paper's
free-swelling problem, and the Volume kernels, each against what plain numpy does for the
same computation in the same process.

    python benchmarks/bench_morpho_methods.py [--budget SECONDS] [--sizes 1e4 1e5 6.6e5]
                                              [--csv benchmarks/results/morpho_methods.csv]

The problem: the paper's mesh (sphereweighted.mesh, 10,298 tetrahedra), Hydrogel a=0, b=1,
c=0.499, d=-1, phiref=0.0359465, phi0=0.6, no constraints; the error is the relative volume
error against the exact free-swelling volume V_i * 5.961254...

* relax: ms per step against a plain numpy step of the same update (the Hydrogel gradient
  in numpy, ``x -= stepsize * gradient``), interleaved, best of several rounds; the two
  trajectories are compared too.  Target: relax <= 2x the numpy step.
* conjugate_gradient at Morpho's settings (stepsize 0.1, steplimit 0.1): seconds and
  iterations to 1e-4 and 1e-6.  Seconds depend on the machine, so they are also given in
  units of the numpy step measured here; Morpho needed 17.8 s to 1e-4 and 95 s to 1.4e-6 on
  a machine where that step took 1.5 ms (11,900 and 63,000 steps).
* newton: a Morpho-style loop of ``newton(1)`` calls against one ``newton`` call, seconds
  to 1e-4 and 1e-10.  Target: the loop within 1.5x of the one call.
* Volume: total and value-and-gradient throughput (tetrahedra per second, one thread) at
  each size, against plain numpy (gather, determinant, bincount scatter).

The ratios are measured in one run; the machine may be shared, so times are CPU seconds of
this process (``time.process_time``), each the best of several.
"""

import argparse
import csv
import os
import sys
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import shapeopt as so  # noqa: E402
from _machine import machine_report  # noqa: E402
from _meshes import cube_grid  # noqa: E402
from shapeopt_hydrogel import Hydrogel, swelling_ratio  # noqa: E402

PAPER = dict(a=0.0, b=1.0, c=0.499, d=-1.0, phiref=0.0359465, phi0=0.6)
MESH = Path(__file__).resolve().parents[1] / "examples" / "data" / "sphereweighted.mesh"
MORPHO_NUMPY_STEP_MS = 1.5  # the plain numpy step where Morpho's numbers below were measured
MORPHO_CG_SECONDS = {1e-4: 17.8, 1e-6: 95.0}  # Morpho reached 1.4e-6 at 95 s, never 1e-6
MORPHO_RELAX_MS = 3.34


def interleaved_best(functions, rounds):
    """Best wall time (seconds) of each function, the calls interleaved round by round so
    that a busy machine slows them alike."""
    best = [np.inf] * len(functions)
    for _ in range(rounds):
        for i, fn in enumerate(functions):
            t = time.process_time()
            fn()
            best[i] = min(best[i], time.process_time() - t)
    return best


# -- plain numpy references ---------------------------------------------------------------------
_CYCLIC = ((1, 2), (2, 0), (0, 1))


def numpy_edges(V, cells_T):
    """Edge vectors e_a = x_{a+1} - x_0 of every tetrahedron, as [a][j] arrays of length n."""
    VT = np.ascontiguousarray(V.T)
    x0 = [VT[j][cells_T[0]] for j in range(3)]
    return [[VT[j][cells_T[a + 1]] - x0[j] for j in range(3)] for a in range(3)]


def numpy_det_and_cofactors(e):
    """det[e0, e1, e2] and the cofactors (the gradient of det with respect to each edge)."""
    cof = [[e[b][p] * e[c][q] - e[b][q] * e[c][p] for p, q in _CYCLIC] for b, c in _CYCLIC]
    det = e[0][0] * cof[0][0] + e[0][1] * cof[0][1] + e[0][2] * cof[0][2]
    return det, cof


def numpy_scatter(cells_T, cof, weight, nv):
    """Sum weight * cofactor onto vertices 1..3 and minus their sum onto vertex 0."""
    g = np.empty((nv, 3))
    for j in range(3):
        parts = [cof[a][j] * weight for a in range(3)]
        g[:, j] = sum(np.bincount(cells_T[a + 1], parts[a], nv) for a in range(3))
        g[:, j] -= np.bincount(cells_T[0], parts[0] + parts[1] + parts[2], nv)
    return g


def numpy_volume_total(V, cells_T):
    det, _ = numpy_det_and_cofactors(numpy_edges(V, cells_T))
    return np.abs(det).sum() / 6.0


def numpy_volume_value_and_gradient(V, cells_T):
    det, cof = numpy_det_and_cofactors(numpy_edges(V, cells_T))
    return np.abs(det).sum() / 6.0, numpy_scatter(cells_T, cof, np.sign(det) / 6.0, V.shape[0])


class NumpyHydrogel:
    """The paper's Hydrogel energy and gradient in plain numpy (a = 0), for the reference step."""

    def __init__(self, ref, a, b, c, d, phiref, phi0):
        assert a == 0.0
        self.cells_T = np.ascontiguousarray(ref.cells(3).T)
        det, _ = numpy_det_and_cofactors(numpy_edges(ref.vertices, self.cells_T))
        self.sign = np.sign(det)
        self.V0 = np.abs(det) / 6.0
        self.b, self.c, self.d, self.phiref, self.phi0 = b, c, d, phiref, phi0
        self.nv = ref.nv

    def value_and_gradient(self, V):
        det, cof = numpy_det_and_cofactors(numpy_edges(V, self.cells_T))
        vol = det * self.sign / 6.0
        phi = self.phi0 * self.V0 / vol
        log_solvent = np.log1p(-phi)
        cbrt_phi = np.cbrt(phi)
        n = self.phi0 * self.V0
        energy = (self.b * (vol - n) * log_solvent + self.c * n * (1.0 - phi)
                  + self.d * self.V0 * ((np.log(self.phiref) - np.log(phi)) / 3.0
                                        - np.cbrt(self.phiref ** 2) / cbrt_phi ** 2 + 1.0))
        pressure = (self.b * (phi + log_solvent) + self.c * phi * phi
                    + self.d * (self.phiref / self.phi0) * (phi / self.phiref / 3.0
                                                            - (2.0 / 3.0) * cbrt_phi / np.cbrt(self.phiref)))
        return energy.sum(), numpy_scatter(self.cells_T, cof, pressure * self.sign / 6.0, self.nv)


# -- the free-swelling problem --------------------------------------------------------------------
def free_swelling(ref):
    mesh = ref.copy()
    prob = so.OptimizationProblem(mesh)
    prob.add_energy(Hydrogel(ref, **PAPER))
    opt = so.ShapeOptimizer(prob, mesh)
    opt.quiet = True
    opt.etol = opt.gtol = 0.0  # stop on the volume error only
    return mesh, opt


def volume_error(ref):
    target = swelling_ratio(PAPER["phi0"]) * ref.measures(3).sum()
    cells_T = np.ascontiguousarray(ref.cells(3).T)
    return lambda x: abs(numpy_volume_total(x.reshape(-1, 3), cells_T) / target - 1.0)


def bench_relax(ref, rows, rounds=20, steps=25):
    mesh, opt = free_swelling(ref)
    numpy_gel = NumpyHydrogel(ref, **PAPER)
    x = ref.vertices.copy()

    def numpy_steps():
        nonlocal x
        for _ in range(steps):
            x = x - 0.1 * numpy_gel.value_and_gradient(x)[1]

    relax_s, numpy_s = interleaved_best([lambda: opt.relax(steps), numpy_steps], rounds)
    relax_ms, numpy_ms = 1e3 * relax_s / steps, 1e3 * numpy_s / steps
    drift = float(np.max(np.abs(mesh.vertices - x)))
    print(f"\nrelax on {ref.count(3)} tetrahedra ({rounds * steps} steps of each, interleaved)")
    print(f"  relax {relax_ms:.3f} ms/step, plain numpy step {numpy_ms:.3f} ms: ratio {relax_ms / numpy_ms:.2f} "
          f"(target <= 2; Morpho {MORPHO_RELAX_MS} ms where the numpy step took {MORPHO_NUMPY_STEP_MS} ms, "
          f"{MORPHO_RELAX_MS / MORPHO_NUMPY_STEP_MS:.1f}x)")
    print(f"  largest difference between the two trajectories: {drift:.1e}")
    rows += [dict(section="relax", quantity="ms_per_step", value=relax_ms),
             dict(section="relax", quantity="numpy_ms_per_step", value=numpy_ms),
             dict(section="relax", quantity="ratio_to_numpy", value=relax_ms / numpy_ms),
             dict(section="relax", quantity="trajectory_difference", value=drift)]
    return numpy_ms


def settled(history, tol):
    """``(seconds, iteration)`` from which the error stayed below ``tol`` to the end of the
    run (the volume error can dip through zero on its way: a first crossing is no answer)."""
    above = [i for i, (_, _, error) in enumerate(history) if error >= tol]
    first = above[-1] + 1 if above else 0
    return history[first][:2] if first < len(history) else None


def run_to_tolerances(opt, method, error_of, tolerances, budget, hold=20, **options):
    """Seconds and iterations from which the error stayed below each tolerance; the run ends
    once it has stayed below the smallest for ``hold`` iterations (or at the budget)."""
    history = []
    started = time.process_time()

    def callback(state):
        history.append((time.process_time() - started, state.iteration, error_of(state.x)))
        below = len(history) >= hold and all(e < min(tolerances) for _, _, e in history[-hold:])
        return below or time.process_time() - started > budget

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", so.ShapeOptWarning)
        result = opt.minimize(method, 10**7, callback=callback, **options)
    reached = {tol: settled(history, tol) for tol in tolerances}
    return {tol: r for tol, r in reached.items() if r is not None}, result, error_of(result.x)


def bench_cg(ref, rows, budget, numpy_ms):
    _, opt = free_swelling(ref)
    opt.stepsize, opt.steplimit = 0.1, 0.1
    tolerances = (1e-4, 1e-6)
    reached, result, error = run_to_tolerances(opt, "conjugate_gradient", volume_error(ref), tolerances, budget)
    print(f"\nconjugate_gradient at stepsize 0.1, steplimit 0.1 ({result.iterations} iterations, "
          f"{result.n_energy} energies, {result.n_gradient} gradients, {result.rejected_trials} rejected trials; "
          f"error reached {error:.1e})")
    for tol in tolerances:
        morpho_steps = MORPHO_CG_SECONDS[tol] * 1e3 / MORPHO_NUMPY_STEP_MS
        if tol in reached:
            seconds, iterations = reached[tol]
            steps = seconds * 1e3 / numpy_ms
            print(f"  to {tol:.0e}: {seconds:7.2f} s, {iterations:5d} iterations = {steps:8.0f} numpy steps "
                  f"(Morpho: {MORPHO_CG_SECONDS[tol]} s = {morpho_steps:.0f} steps; Morpho / ours {morpho_steps / steps:.2f})")
            rows += [dict(section="conjugate_gradient", quantity=f"seconds_to_{tol:.0e}", value=seconds),
                     dict(section="conjugate_gradient", quantity=f"iterations_to_{tol:.0e}", value=iterations),
                     dict(section="conjugate_gradient", quantity=f"numpy_steps_to_{tol:.0e}", value=steps)]
        else:
            print(f"  to {tol:.0e}: not reached within {budget:.0f} s")


def bench_newton_loop(ref, rows, budget):
    tolerances = (1e-4, 1e-10)
    error_of = volume_error(ref)
    _, opt = free_swelling(ref)
    one, result, _ = run_to_tolerances(opt, "newton", error_of, tolerances, budget, hold=1)
    one_iterations = result.iterations
    _, opt = free_swelling(ref)
    loop, calls, started = {}, 0, time.process_time()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", so.ShapeOptWarning)
        while len(loop) < len(tolerances) and time.process_time() - started < budget and calls < 1000:
            opt.newton(1)
            calls += 1
            error = error_of(opt.target.get())
            for tol in tolerances:
                if error < tol and tol not in loop:
                    loop[tol] = (time.process_time() - started, calls)
    print(f"\nnewton: one call ({one_iterations} iterations) against a loop of newton(1) calls ({calls} calls)")
    for tol in tolerances:
        if tol in one and tol in loop:
            ratio = loop[tol][0] / one[tol][0]
            print(f"  to {tol:.0e}: one call {one[tol][0]:.3f} s ({one[tol][1]} iterations), loop {loop[tol][0]:.3f} s "
                  f"({loop[tol][1]} calls): loop / one = {ratio:.2f} (target <= 1.5)")
            rows += [dict(section="newton", quantity=f"one_call_seconds_to_{tol:.0e}", value=one[tol][0]),
                     dict(section="newton", quantity=f"loop_seconds_to_{tol:.0e}", value=loop[tol][0]),
                     dict(section="newton", quantity=f"loop_over_one_to_{tol:.0e}", value=ratio)]
        else:
            print(f"  to {tol:.0e}: not reached (one call: {tol in one}, loop: {tol in loop})")


def bench_volume(sizes, rows):
    volume = so.Volume()
    print("\nVolume, one thread: million tetrahedra per second (ours / plain numpy)")
    print(f"  {'tetrahedra':>10s} {'total':>16s} {'ratio':>6s} {'value+gradient':>16s} {'ratio':>6s}")
    for size in sizes:
        mesh = cube_grid(int(size))
        V, cells_T, n = mesh.vertices, mesh.cells_T(3), mesh.count(3)
        value, gradient = volume.value_and_gradient(mesh)
        ref_value, ref_gradient = numpy_volume_value_and_gradient(V, cells_T)
        assert abs(value - ref_value) <= 1e-12 * abs(ref_value) and np.allclose(gradient, ref_gradient, atol=1e-15)
        rounds = max(5, int(2e6 / n))
        t = interleaved_best([lambda: volume.total(mesh), lambda: numpy_volume_total(V, cells_T),
                              lambda: volume.value_and_gradient(mesh),
                              lambda: numpy_volume_value_and_gradient(V, cells_T)], rounds)
        rate = [n / s / 1e6 for s in t]
        print(f"  {n:10d} {rate[0]:7.1f} / {rate[1]:6.1f} {rate[0] / rate[1]:6.2f} {rate[2]:7.1f} / {rate[3]:6.1f} "
              f"{rate[2] / rate[3]:6.2f}")
        rows += [dict(section="volume", quantity=f"total_Mtets_per_s_{n}", value=rate[0]),
                 dict(section="volume", quantity=f"total_numpy_Mtets_per_s_{n}", value=rate[1]),
                 dict(section="volume", quantity=f"gradient_Mtets_per_s_{n}", value=rate[2]),
                 dict(section="volume", quantity=f"gradient_numpy_Mtets_per_s_{n}", value=rate[3])]


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--budget", type=float, default=120.0, help="seconds per optimizer run (default 120)")
    parser.add_argument("--sizes", nargs="+", type=float, default=[1e4, 1e5, 6.6e5],
                        help="tetrahedra of the Volume meshes (default 1e4 1e5 6.6e5)")
    parser.add_argument("--mesh", default=str(MESH), help="the free-swelling mesh (default: sphereweighted.mesh)")
    parser.add_argument("--csv", default=os.path.join(os.path.dirname(os.path.abspath(__file__)), "results",
                                                      "morpho_methods.csv"))
    parser.add_argument("--retain-memory", action="store_true",
                        help="keep freed memory in the process (so.optimize.retain_freed_memory), as the "
                             "hydrogel command does and a script may")
    args = parser.parse_args(argv)
    if args.retain_memory:
        so.optimize.retain_freed_memory()
    print(machine_report() + (" (freed memory retained)" if args.retain_memory else ""))
    ref = so.read(args.mesh)
    rows = []
    numpy_ms = bench_relax(ref, rows)
    bench_cg(ref, rows, args.budget, numpy_ms)
    bench_newton_loop(ref, rows, args.budget)
    bench_volume(args.sizes, rows)
    if args.csv:
        os.makedirs(os.path.dirname(os.path.abspath(args.csv)), exist_ok=True)
        with open(args.csv, "w", newline="") as fh:
            writer = csv.DictWriter(fh, fieldnames=["section", "quantity", "value"])
            writer.writeheader()
            writer.writerows(rows)
        print(f"\nwrote {args.csv}")


if __name__ == "__main__":
    main()
