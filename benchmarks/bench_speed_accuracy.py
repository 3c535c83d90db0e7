"""The speed-accuracy trade of the default confined case, measured in one run.

    python benchmarks/bench_speed_accuracy.py [--out benchmarks/results] [--levels 3] [--quick]

Runs, each in its own process (so its peak memory is its own):

* a nested family: ``ball(h = 0.4, surface_h = 0.24)`` refined 0 .. levels-1 times (each
  level x8 tetrahedra, 1,390 -> 88,960), solved by Newton to the default force test; its
  finest level is the reference ``c_ref``; and the same family with the gel's rotation left
  free (``hold_rotation=False``: the mesh's own minimum);
* the quality presets (``--quality draft|default|publication``) and single meshes of
  h = 0.4, 0.3, 0.25, 0.15, 0.1 and 0.07 (10^5 tetrahedra);
* the default mesh at a looser force test (``gtol`` 1e-6), and L-BFGS on the draft mesh.

Writes ``speed_accuracy.csv`` (one row per run: mesh, method, gtol, tetrahedra, confined
solve and total seconds, peak memory, iterations, c), ``machine.json`` (CPU, cores, package
versions) and ``pareto.png`` (total wall time against |c - c_ref|, c_ref the finest level,
with the Pareto front), and prints the family's Richardson extrapolation.  ``--quick`` stops
the family at two levels and skips the publication preset.
"""

import argparse
import csv
import json
import math
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))


def run_one(spec):
    """One run described by ``spec`` (a dict), in this process: its row."""
    import resource

    from shapeopt.optimize import retain_freed_memory
    from shapeopt_hydrogel.study import ConfinementParameters, run_confinement

    retain_freed_memory()  # as the hydrogel command does

    params = (ConfinementParameters.preset(spec["quality"], **spec.get("overrides", {}))
              if "quality" in spec else ConfinementParameters(**spec["parameters"]))
    t = time.perf_counter()
    result = run_confinement(params, progress=False, outputs=("summary",))
    total = time.perf_counter() - t
    stage = result.stages["confined"]
    return dict(label=spec["label"], group=spec["group"], method=params.method, gtol=params.gtol,
                mesh_size=params.mesh_size, refinements=params.refinements,
                tetrahedra=int(result.mesh_stats["tetrahedra"]),
                min_dihedral=result.mesh_stats["min_dihedral_angle"], c=float(result.c),
                converged=bool(result.converged), iterations=int(stage.iterations),
                confined_s=float(stage.seconds), total_s=total,
                peak_gb=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20)


def specs(levels, quick):
    """The runs: the nested family of three levels (the reference), the presets (the
    default family's first refinement is the publication preset), single meshes between,
    a looser force test and another method."""
    family = dict(mesh_size=0.4, surface_mesh_size=0.24)  # level 0 is the draft preset's mesh here
    out = [dict(label=f"nested level {level}" + (" (--quality draft)" if level == 0 else ""), group="nested",
                parameters=dict(family, refinements=level))
           for level in range(levels if not quick else min(levels, 2))]
    out += [dict(label=f"nested level {level}, rotation free", group="rotation free",
                 parameters=dict(family, refinements=level, hold_rotation=False))
            for level in range(levels if not quick else min(levels, 2))]
    for quality in ("default",) + (() if quick else ("publication",)):
        out.append(dict(label=f"--quality {quality}", group="preset", quality=quality))
    for h in (0.4, 0.3, 0.25, 0.15, 0.1) + (() if quick else (0.07,)):
        out.append(dict(label=f"h {h:g}", group="mesh", parameters=dict(mesh_size=h)))
    out.append(dict(label="default, gtol 1e-6", group="tolerance", quality="default", overrides=dict(gtol=1e-6)))
    out.append(dict(label="draft, lbfgs", group="method", quality="draft",
                    overrides=dict(method="lbfgs", max_iterations=5000, gtol=1e-6)))
    # (L-BFGS is here to show what a first-order method costs on this problem: on h = 0.4
    # it ran its 5,000 iterations, 410 s, without meeting gtol 1e-6)
    return out


def pareto_front(rows, reference):
    """The rows no other row beats on both wall time and error, by increasing time."""
    scored = sorted(rows, key=lambda r: r["total_s"])
    front, best = [], float("inf")
    for r in scored:
        err = abs(r["c"] - reference)
        if err < best:
            front.append(r)
            best = err
    return front


def plot(rows, reference, path, spread=None):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    floor = 1e-3
    for group, marker in (("nested", "o"), ("rotation free", "x"), ("preset", "s"), ("mesh", "D"), ("tolerance", "v"),
                          ("method", "^")):
        mine = [r for r in rows if r["group"] == group]
        ax.scatter([r["total_s"] for r in mine], [max(abs(r["c"] - reference), floor) for r in mine],
                   marker=marker, label=group, zorder=3)
        for r in mine:
            below = group == "tolerance"  # it sits on the default run: label it underneath
            ax.annotate(r["label"], (r["total_s"], max(abs(r["c"] - reference), floor)), fontsize=7,
                        xytext=(4, -9 if below else 3), textcoords="offset points")
    front = pareto_front(rows, reference)
    ax.plot([r["total_s"] for r in front], [max(abs(r["c"] - reference), floor) for r in front], "k--", lw=0.8,
            label="Pareto front")
    if spread is not None:
        ax.axhline(spread, color="0.6", lw=0.8, ls=":")
        ax.annotate("scatter of the nested levels", (ax.get_xlim()[0], spread), fontsize=7, color="0.4",
                    xytext=(2, 2), textcoords="offset points")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("wall time of the run [s]")
    ax.set_ylabel("|c - c_ref| [points]")
    ax.set_title(f"Default confined case: c_ref = {reference:.2f} % (finest level; shown at {floor:g})", fontsize=10)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def cost_exponents(rows):
    """``(label, exponent of the confined solve, exponent per Newton iteration)`` between
    consecutive runs of each sequence: the nested families and the meshes of 10^4 tetrahedra
    and more."""
    sequences = {group: sorted((r for r in rows if r["group"] == group), key=lambda r: r["tetrahedra"])
                 for group in ("nested", "rotation free")}
    sequences["mesh"] = sorted((r for r in rows if r["group"] == "mesh" and r["tetrahedra"] >= 10_000),
                               key=lambda r: r["tetrahedra"])
    out = []
    for group, seq in sequences.items():
        for a, b in zip(seq, seq[1:]):
            n = math.log(b["tetrahedra"] / a["tetrahedra"])
            per = math.log((b["confined_s"] / b["iterations"]) / (a["confined_s"] / a["iterations"])) / n
            out.append((f"{group}: {a['tetrahedra']:,} -> {b['tetrahedra']:,}",
                        math.log(b["confined_s"] / a["confined_s"]) / n, per))
    return out


def cost_fit(rows, low=10_000, high=200_000):
    """The confined solve's cost exponent fitted by least squares to every converged run with
    the rotation held of ``low`` to ``high`` tetrahedra (the nested levels, the generated
    meshes and the presets together): ``(exponent, its standard error, runs)``, or None
    with fewer than three runs.  One pair of runs gives an exponent only to the timing noise
    of its smaller run (10 % there moves it by 0.05 over a factor of 8); the fit averages it."""
    sample = [r for r in rows if r["group"] in ("nested", "mesh", "preset") and r["converged"]
              and low <= r["tetrahedra"] <= high]
    if len(sample) < 3:
        return None
    x = [math.log(r["tetrahedra"]) for r in sample]
    y = [math.log(r["confined_s"]) for r in sample]
    mx, my = sum(x) / len(x), sum(y) / len(y)
    sxx = sum((a - mx) ** 2 for a in x)
    slope = sum((a - mx) * (b - my) for a, b in zip(x, y)) / sxx
    residual = sum((b - my - slope * (a - mx)) ** 2 for a, b in zip(x, y))
    return slope, math.sqrt(residual / (len(x) - 2) / sxx), len(x)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=os.path.join(HERE, "results"))
    parser.add_argument("--levels", type=int, default=3)
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--one", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.one:
        print(json.dumps(run_one(json.loads(args.one))))
        return 0
    from _isolated import run_each
    from _machine import machine_info, machine_report

    from shapeopt_hydrogel.study.convergence import richardson

    os.makedirs(args.out, exist_ok=True)
    print(machine_report(), flush=True)
    def report(row):
        print(f"{row['label']:>26}: {row['tetrahedra']:>7} tets, c = {row['c']:.4f} %, {row['iterations']} it, "
              f"confined {row['confined_s']:.1f} s, total {row['total_s']:.1f} s, {row['peak_gb']:.2f} GB", flush=True)

    rows = run_each(__file__, specs(args.levels, args.quick), report)
    nested = sorted((r for r in rows if r["group"] == "nested"), key=lambda r: r["refinements"])
    reference = nested[-1]["c"]
    if len(nested) >= 3:
        e = richardson([r["c"] for r in nested])
        print("Richardson:", f"c_inf = {e.limit:.4f} +- {e.error:.4f}, order {e.order:.2f}" if e.converging
              else f"no limit (the last differences do not shrink: {e.error:.4f})")
    for r in nested:
        print(f"level {r['refinements']}: |c - c_ref| = {abs(r['c'] - reference):.4f}")
    for label, total, per in cost_exponents(rows):
        print(f"cost exponent, {label}: confined solve {total:.2f}, per Newton iteration {per:.2f}")
    fit = cost_fit(rows)
    if fit is not None:
        print(f"cost exponent, 10^4 to 2*10^5 tetrahedra, fitted to {fit[2]} runs: {fit[0]:.2f} +- {fit[1]:.2f}")
    with open(os.path.join(args.out, "speed_accuracy.csv"), "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    with open(os.path.join(args.out, "machine.json"), "w") as fh:
        json.dump(machine_info(), fh, indent=2)
    spread = max(r["c"] for r in nested) - min(r["c"] for r in nested) if len(nested) > 1 else None
    plot(rows, reference, os.path.join(args.out, "pareto.png"), spread)
    print("Pareto front:", ", ".join(r["label"] for r in pareto_front(rows, reference)))
    print(f"wrote {args.out}/speed_accuracy.csv, machine.json, pareto.png")
    return 0


if __name__ == "__main__":
    sys.path.insert(0, HERE)
    sys.exit(main())
