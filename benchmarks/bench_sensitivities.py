"""The sensitivities of c (``shapeopt_hydrogel.study.sensitivities``): what they cost per
preset, and whether they describe c over finite changes as well as infinitesimal ones.

    python benchmarks/bench_sensitivities.py [--presets draft,default,publication] [--finite]

For each preset, one run without the error estimate: its tetrahedra, the confined solve's and
the sensitivities' wall seconds, the total, every ``p dc/dp``, the adjoint's residual and the
weakest contact multiplier.  ``--finite``: on the default case, ``dc/dR_b`` and ``dc/dr_sw``
against differences of re-solved runs over finite steps (the bead radius one-sided, smaller:
larger beads placed for the default radius would start inside the reference ball), along
which contacts come and go.  Prints the table and the machine.
"""

import argparse
import os
import sys
import time
import warnings
from dataclasses import replace

sys.path.insert(0, os.path.dirname(__file__))


def cost(preset):
    from shapeopt_hydrogel.study import ConfinementParameters, run_confinement

    params = (ConfinementParameters(error_estimate="none") if preset == "default" else
              ConfinementParameters.preset(preset, error_estimate="none"))
    result = run_confinement(params, progress=False, outputs=())
    s = result.record.sensitivities
    rates = ", ".join(f"{name} {value:+.4g}" for name, value in s["p_dc_dp"].items())
    print(f"{preset:>12}: {result.mesh_stats['tetrahedra']:>7} tets, confined {result.timings['confined']:.2f} s, "
          f"sensitivities {result.timings['sensitivities']:.2f} s, total {result.timings['total']:.2f} s; "
          f"p dc/dp {rates}; residual {s['adjoint_residual']:.1e}, weakest multiplier "
          f"{s['weakest_multiplier']:.1e}", flush=True)


def finite():
    from shapeopt_hydrogel.obstacles import Beads
    from shapeopt_hydrogel.study import ConfinementParameters
    from shapeopt_hydrogel.study.pipeline import run_case
    from shapeopt_hydrogel.study.protocol import confinement_case

    params = ConfinementParameters(error_estimate="none", image_resolution=16)
    case, centers = confinement_case(params, outputs=(), progress=False)
    run = run_case(case, progress=False)
    S, c0 = run.sensitivities, run.record().c

    def c_of(beads_radius=params.bead_radius, swelling_ratio=params.swelling_ratio):
        if swelling_ratio != params.swelling_ratio:
            changed = confinement_case(replace(params, swelling_ratio=swelling_ratio), outputs=(), progress=False,
                                       bead_centers=centers)[0]
        else:
            changed = replace(case, obstacles=[Beads(centers, beads_radius)], bead_radius=beads_radius)
        return run_case(replace(changed, sensitivities=False), progress=False).record().c

    print(f"dc/dR_b: adjoint {S.values['bead_radius']:.4f}", flush=True)
    for h in (1e-3, 1e-2, 2e-2):
        print(f"  re-solved, R_b - {h:g}: {(c0 - c_of(beads_radius=params.bead_radius - h)) / h:.4f}", flush=True)
    print(f"dc/dr_sw: adjoint {S.values['swelling_ratio']:.4f}", flush=True)
    for h in (3e-3, 3e-2):
        r = params.swelling_ratio
        rate = (c_of(swelling_ratio=r + h) - c_of(swelling_ratio=r - h)) / (2 * h)
        print(f"  re-solved, r_sw +- {h:g}: {rate:.4f}", flush=True)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--presets", default="draft,default,publication")
    parser.add_argument("--finite", action="store_true", help="the default case against re-solved finite steps")
    args = parser.parse_args(argv)
    from _machine import machine_report

    warnings.simplefilter("ignore")
    print(machine_report(), flush=True)
    started = time.perf_counter()
    for preset in args.presets.split(","):
        if preset:
            cost(preset)
    if args.finite:
        finite()
    print(f"({time.perf_counter() - started:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
