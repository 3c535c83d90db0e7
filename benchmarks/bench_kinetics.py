"""Swelling kinetics (so.GradientFlow with so.Friction): the verification against the linear
theory, and what a confined flow costs on the default scene.

    python benchmarks/bench_kinetics.py [--part verify|cost|all] [--figure PATH] [--qualities draft,default]

``verify``: a free gel ball swelling by r_sw = 1.03 (1 % in radius), Hydrogel + its network's
shear, friction 1, adaptive steps (rtol 0.01): ``(V(t) - V_inf) / (V(0) - V_inf)`` against
the shear-corrected series (shapeopt_hydrogel.kinetics) and Tanaka and Fillmore's uncorrected
one, on two meshes; the largest difference from 0.3 to 3 tau.  ``--figure`` draws the curves
(docs/img/kinetics/verification.png).

``cost``: the default scene (20 fixed beads of radius 0.7, r_sw 3) at each quality, the gel
swelling from its reference state into the beads, adaptive steps (rtol 0.2 and 0.05) from dt = 1e-4
tau to 10 slowest times of the free gel: seconds per simulated decade of time (from the first
step to the end), Newton iterations per step, retries, c at the end against the static
solve's; and the half-time of the confined volume and c against the same flow with rtol
0.005, their time-step errors.
"""

import argparse
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import shapeopt as so  # noqa: E402
from _machine import machine_report  # noqa: E402
from shapeopt_hydrogel import Hydrogel  # noqa: E402
from shapeopt_hydrogel.kinetics import linear_swelling, tanaka_fillmore  # noqa: E402
from shapeopt_hydrogel.shear import NetworkShear  # noqa: E402
from shapeopt_hydrogel.thermodynamics import phi0_for_swelling_ratio  # noqa: E402

CHI, PHI_REF = 0.499, 0.0359465
#: the adaptive rule's tolerances of the cost part; the last is the reference
RTOLS = (0.2, 0.05, 0.005)


def volume_curve(problem, mesh, reference, t_end, dt, **run):
    """``(times, volumes, result)`` of the flow of ``problem`` from ``mesh``'s state."""
    times, volumes = [0.0], [so.Volume().total(mesh)]

    def record(state):
        times.append(state.step.t)
        volumes.append(so.Volume().total(state.flow.mesh))

    result = so.GradientFlow(problem, so.Friction(1.0, reference=reference), mesh).run(t_end, dt, callback=record,
                                                                                      **run)
    return np.array(times), np.array(volumes), result


def verify(h, figure_axes=None, label=""):
    mesh = so.meshgen.ball(radius=1.0, h=h, seed=0, surface_h=h)
    reference = mesh.copy()
    phi0 = phi0_for_swelling_ratio(1.03, chi=CHI, phi_ref=PHI_REF, elastic=1.0)
    gel = Hydrogel.flory_rehner(reference, chi=CHI, phi_initial=phi0, phi_ref=PHI_REF, elastic=1.0)
    network = NetworkShear.for_gel(gel)
    problem = so.OptimizationProblem(mesh)
    problem.add_energy(gel)
    problem.add_energy(network)
    theory = linear_swelling(gel, 1.0, 1.0, shear_modulus=network.modulus)
    started = time.perf_counter()
    times, volumes, result = volume_curve(problem, mesh, reference, 3 * theory.tau, 1e-3 * theory.tau, rtol=0.01)
    seconds = time.perf_counter() - started
    V0, V_inf = volumes[0], 1.03 * volumes[0]
    simulated = (volumes - V_inf) / (V0 - V_inf)
    window = (times >= 0.3 * theory.tau) & (times <= 3 * theory.tau)
    error = np.abs(simulated - theory.relaxation(times))[window].max()
    uncorrected = np.abs(simulated - tanaka_fillmore(times, theory.tau))[window].max()
    print(f"h {h:<5g} tets {mesh.count(3):6d}  steps {len(result.steps):4d}  {seconds:6.1f} s   "
          f"|sim - corrected| {error:.4f}   |sim - Tanaka-Fillmore| {uncorrected:.3f}   "
          f"x_1/pi {theory.roots[0] / np.pi:.4f}  slowest time {theory.slowest_time / theory.tau:.3f} tau")
    if figure_axes is not None:
        figure_axes.plot(times[1:] / theory.tau, simulated[1:], "o", ms=3, label=f"gradient flow, {label}")
    return theory


def cost(quality, rtol, params_overrides=None):
    """One confined flow of the default scene at ``quality``: a dict of what it cost."""
    from shapeopt_hydrogel.study.parameters import ConfinementParameters
    from shapeopt_hydrogel.study.protocol import confinement_case
    from shapeopt_hydrogel.study.record import swelling_suppression
    from shapeopt_hydrogel.study.solver import confined_problem

    params = ConfinementParameters.preset(quality, error_estimate="none", **(params_overrides or {}))
    case, _ = confinement_case(params, outputs=(), progress=False)
    modulus = sum(prefactor * f.modulus for f, prefactor in case.energies if isinstance(f, NetworkShear))
    theory = linear_swelling(case.gel, 1.0, params.gel_radius, shear_modulus=modulus)
    reference = case.reference
    V_i = so.Volume().total(reference)
    V_free = V_i * params.swelling_ratio
    mesh = reference.copy()
    problem = confined_problem(mesh, reference, case.gel, case.obstacles, extra_energies=case.energies,
                               contact=case.contact)
    t_end = 10 * theory.slowest_time
    dt = 1e-4 * theory.tau
    started = time.perf_counter()
    times, volumes, result = volume_curve(problem, mesh, reference, t_end, dt, rtol=rtol)
    seconds = time.perf_counter() - started
    relative = (volumes - volumes[0]) / (volumes[-1] - volumes[0])
    i = np.flatnonzero(relative >= 0.5)[0]
    half = float(np.exp(np.interp(0.5, relative[[i - 1, i]], np.log(times[[i - 1, i]]))))
    decades = np.log10(t_end / result.steps[0].t)
    return dict(quality=quality, rtol=rtol, tets=reference.count(3), steps=len(result.steps), seconds=seconds,
                per_decade=seconds / decades, iterations=np.mean([s.iterations for s in result.steps]),
                retried=result.retried, roundoff=result.roundoff, converged=result.converged,
                c=swelling_suppression(V_i, V_free, volumes[-1]), half_time=half / theory.tau)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--part", choices=("verify", "cost", "all"), default="all")
    parser.add_argument("--figure", help="write the verification plot here (PNG)")
    parser.add_argument("--qualities", default="draft,default", help="qualities of the cost part (default draft,default)")
    parser.add_argument("--rtols", default=",".join(map(str, RTOLS)),
                        help=f"the cost part's rtols, the last the reference (default {','.join(map(str, RTOLS))})")
    args = parser.parse_args(argv)
    print(machine_report())
    if args.part in ("verify", "all"):
        axes = None
        if args.figure:
            import matplotlib

            matplotlib.use("Agg")
            import matplotlib.pyplot as plt

            fig, axes = plt.subplots(figsize=(6.4, 4.2))
        print("\nverify: free swelling by r_sw 1.03, friction 1, rtol 0.01")
        theory = None
        for h, label in ((0.3, "h 0.3"), (0.2, "h 0.2")):
            theory = verify(h, axes, label)
        if axes is not None:
            t = np.geomspace(1e-3, 3.0, 300)
            axes.plot(t, theory.relaxation(t * theory.tau), "k-", label="linear theory with the network's shear")
            axes.plot(t, tanaka_fillmore(t * theory.tau, theory.tau), "k--",
                      label=r"Tanaka–Fillmore ($x_n = n\pi$)")
            axes.set_xscale("log")
            axes.set_xlabel(r"$t / \tau$,  $\tau = a^2 / (\pi^2 D)$")
            axes.set_ylabel(r"$(V(t) - V_\infty) / (V(0) - V_\infty)$")
            axes.set_title("Free swelling by 1 % in radius: gradient flow against the linear theory")
            axes.legend(fontsize=8)
            fig.tight_layout()
            Path(args.figure).parent.mkdir(parents=True, exist_ok=True)
            fig.savefig(args.figure, dpi=120)
            print(f"wrote {args.figure}")
    if args.part in ("cost", "all"):
        print("\ncost: the default scene (20 fixed beads, R_b 0.7, r_sw 3), from the reference to 10 slowest times")
        print(f"{'quality':>9} {'rtol':>6} {'tets':>6} {'steps':>5} {'s':>7} {'s/decade':>8} {'it/step':>7} "
              f"{'retried':>7} {'roundoff':>8} {'c %':>7} {'t_half/tau':>10}")
        for quality in args.qualities.split(","):
            rtols = [float(r) for r in args.rtols.split(",")]
            rows = [cost(quality, rtol) for rtol in rtols]
            for row in rows:
                print(f"{row['quality']:>9} {row['rtol']:>6g} {row['tets']:>6d} {row['steps']:>5d} {row['seconds']:>7.1f} "
                      f"{row['per_decade']:>8.1f} {row['iterations']:>7.2f} {row['retried']:>7d} {row['roundoff']:>8d} "
                      f"{row['c']:>7.3f} {row['half_time']:>10.4f}")
            for row in rows[:-1]:
                print(f"{'':>9} at rtol {row['rtol']:g}: the half-time's time-step error "
                      f"{abs(row['half_time'] / rows[-1]['half_time'] - 1):.2%}, c's "
                      f"{abs(row['c'] - rows[-1]['c']):.4f} points (against rtol {rtols[-1]:g})")


if __name__ == "__main__":
    main()
