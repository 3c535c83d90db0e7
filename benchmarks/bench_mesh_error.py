"""The error bar of c: each run's estimate (``c_error``, the pair of its mesh and one twice
as coarse) against its true error, measured from a finer reference, in one run.

    python benchmarks/bench_mesh_error.py [--scenes default,six,...] [--levels 3] [--out benchmarks/results]

For each scene the presets ``draft``, ``default`` and ``publication`` run as a user runs them
(the estimate on).  The reference is the nested family of the default mesh, refined
``0 .. levels - 1`` times, Richardson-extrapolated over its last three levels (its first two
levels are the ``default`` and ``publication`` runs themselves); its own error bar is
Richardson's ``|c_inf - c_finest|``, and the effectivity ``c_error / |c - c_inf|`` is reported
with the range that error bar allows.  Scenes:

* ``default``: 20 beads of radius 0.7, r_sw = 3 (the paper's Fig. 3 case);
* ``six``: 6 beads of radius 0.7;
* ``small``: 40 beads of radius 0.3 (Fig. 4);
* ``tethered``: the default case with its beads tethered, K = 1.

Writes ``mesh_error.csv`` (one row per run: scene, run, tetrahedra, c, c_error, method,
c_coarse, seconds, the reference and the effectivity), ``machine.json`` and ``trade.png``
(each run's true error ``|c - c_inf|`` against its wall time and its peak memory, with its
own estimate ``c_error`` beside it and the reference's error bar as a band), and prints the
table.  ``--plot CSV[,CSV...]`` draws ``trade.png`` again from finished runs' tables.  Each run is a fresh process (its memory its own).  Above the auto linear solver's
threshold for penalized contact rows the finest levels are factored by PARDISO (multigrid
preconditions them poorly: ``shapeopt.optimize.linalg``).
"""

import argparse
import csv
import json
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))

SCENES = {
    "default": dict(beads=20, bead_radius=0.7),
    "six": dict(beads=6, bead_radius=0.7),
    "small": dict(beads=40, bead_radius=0.3),
    "tethered": dict(beads=20, bead_radius=0.7, bead_stiffness=1.0),
}


def run_one(spec):
    """One run described by ``spec``, in this process: its row."""
    import resource

    from shapeopt.optimize.linalg import Auto
    from shapeopt_hydrogel.study import ConfinementParameters, run_confinement

    Auto.penalized_multigrid_threshold = 10**7  # the finest levels: PARDISO's factor, not multigrid
    scene = SCENES[spec["scene"]]
    if spec["kind"] == "preset":
        params = ConfinementParameters.preset(spec["preset"], image_resolution=16, **scene)
    else:
        # (the reference's finest levels report c alone: no partner, no sensitivities)
        params = ConfinementParameters(image_resolution=16, refinements=spec["level"],
                                       error_estimate="pair" if spec["level"] < 2 else "none",
                                       sensitivities=spec["level"] < 2, **scene)
    t = time.perf_counter()
    result = run_confinement(params, progress=False, outputs=())
    total = time.perf_counter() - t
    error = result.mesh_error
    return dict(scene=spec["scene"], label=spec["label"], tetrahedra=int(result.mesh_stats["tetrahedra"]),
                c=float(result.c), c_error=None if error is None else error.error,
                method=None if error is None else error.method, c_coarse=None if error is None else error.c_coarse,
                converged=bool(result.converged), iterations=int(result.stages["confined"].iterations),
                seconds=total, estimate_seconds=None if error is None else error.seconds,
                peak_gb=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20)


def specs(scene, levels):
    out = [dict(scene=scene, kind="preset", preset="draft", label="draft")]
    out += [dict(scene=scene, kind="level", level=level,
                 label={0: "default", 1: "publication"}.get(level, f"level {level}")) for level in range(levels)]
    return out


def effectivities(rows, reference):
    """``rows`` with ``c_ref``, ``true_error`` and the effectivity (with the range the
    reference's own error bar allows)."""
    out = []
    for row in rows:
        row = dict(row, c_ref=reference.limit, c_ref_error=reference.error)
        if reference.converging and row["c_error"] is not None:
            true = abs(row["c"] - reference.limit)
            near, far = max(true - reference.error, 1e-12), true + reference.error
            row.update(true_error=true, effectivity=row["c_error"] / true,
                       effectivity_low=row["c_error"] / far, effectivity_high=row["c_error"] / near)
        out.append(row)
    return out


def read_rows(paths):
    """The rows of finished ``mesh_error.csv`` tables, numbers as numbers."""
    rows = []
    for path in paths:
        with open(path, newline="") as fh:
            for row in csv.DictReader(fh):
                rows.append({k: (v if k in ("scene", "label", "method") else None if v in ("", "None") else
                                 v == "True" if v in ("True", "False") else float(v)) for k, v in row.items()})
    return rows


def plot_trade(rows, path):
    """``trade.png``: per scene, each run's true error against its wall time (left) and its peak
    memory (right), the estimate ``c_error`` as an open marker beside it, the reference's own
    error bar as a grey band."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    fig, axes = plt.subplots(1, 2, figsize=(9.6, 4.2), sharey=True)
    scenes = list(dict.fromkeys(r["scene"] for r in rows))
    errors = [r[k] for r in rows for k in ("true_error", "c_error", "c_ref_error") if r.get(k)]
    low = 0.3 * min(errors + [0.1])
    for color, scene in zip(("C0", "C1", "C2", "C3"), scenes):
        mine = [r for r in rows if r["scene"] == scene and r.get("true_error") is not None]
        finest = [r for r in rows if r["scene"] == scene and r.get("true_error") is None and r.get("c_ref_error")]
        if not mine:
            continue
        for ax, key in zip(axes, ("seconds", "peak_gb")):
            ax.plot([r[key] for r in mine], [r["true_error"] for r in mine], "o-", color=color,
                    label=f"{scene}: |c - c_inf| (c_inf {mine[0]['c_ref']:.2f} +- {mine[0]['c_ref_error']:.2f} %)")
            ax.plot([r[key] for r in mine], [r["c_error"] for r in mine], "o", mfc="none", color=color,
                    label=f"{scene}: its estimate c_error")
            # the finest level: its distance from the limit is the limit's own error bar
            ax.plot([r[key] for r in finest], [r["c_ref_error"] for r in finest], "s", color=color, alpha=0.5,
                    label=f"{scene}: the finest level of the reference")
            for r in (mine if scene == scenes[0] else []) + finest:  # (the presets named once)
                ax.annotate(r["label"], (r[key], r.get("true_error") or r["c_ref_error"]), fontsize=7,
                            xytext=(4, 3), textcoords="offset points")
            ax.axhspan(low, mine[0]["c_ref_error"], color=color, alpha=0.08, lw=0)
    # the targets the presets are held to (docs/speed-accuracy.md)
    axes[0].plot([10, 60], [0.5, 0.1], "k*", ms=9, label="targets: default 0.5 in 10 s, publication 0.1 in 60 s")
    axes[0].set_ylim(bottom=low)
    for ax, label in zip(axes, ("wall time of the run, estimate included [s]", "peak memory [GB]")):
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.set_xlabel(label)
        ax.grid(True, which="both", lw=0.3, alpha=0.5)
    axes[0].set_ylabel("error of c [points]")
    handles, labels = axes[0].get_legend_handles_labels()
    axes[1].legend(handles, labels, fontsize=7, loc="lower left")
    fig.suptitle("The speed-accuracy trade against each scene's Richardson limit (band: the limit's own error bar)",
                 fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=os.path.join(HERE, "results"))
    parser.add_argument("--scenes", default="default,six,small,tethered")
    parser.add_argument("--levels", type=int, default=3)
    parser.add_argument("--plot", metavar="CSV[,CSV...]", help="draw trade.png from finished mesh_error.csv tables")
    parser.add_argument("--one", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.one:
        print(json.dumps(run_one(json.loads(args.one))))
        return 0
    if args.plot:
        os.makedirs(args.out, exist_ok=True)
        plot_trade(read_rows(args.plot.split(",")), os.path.join(args.out, "trade.png"))
        print(f"wrote {args.out}/trade.png")
        return 0
    sys.path.insert(0, HERE)
    from _isolated import run_each
    from _machine import machine_info, machine_report

    from shapeopt_hydrogel.study.convergence import richardson

    os.makedirs(args.out, exist_ok=True)
    print(machine_report(), flush=True)

    def report(row):
        bar = "no estimate" if row["c_error"] is None else f"+- {row['c_error']:.3f} ({row['method']})"
        print(f"{row['scene']:>9} {row['label']:>12}: {row['tetrahedra']:>7} tets, c = {row['c']:.3f} % {bar}, "
              f"{row['iterations']} it, {row['seconds']:.1f} s, {row['peak_gb']:.2f} GB", flush=True)

    table = []
    for scene in args.scenes.split(","):
        rows = run_each(os.path.abspath(__file__), specs(scene, args.levels), report)
        family = [r for r in rows if r["label"] != "draft"]
        if len(family) < 3:
            print(f"{scene}: no reference (fewer than three levels solved)")
            table += rows
            continue
        reference = richardson([r["c"] for r in family])
        print(f"{scene}: reference c_inf = {reference.limit} +- {reference.error} (order {reference.order})",
              flush=True)
        for row in effectivities(rows, reference):
            if "effectivity" in row:
                print(f"{scene:>9} {row['label']:>12}: true error {row['true_error']:.3f}, effectivity "
                      f"{row['effectivity']:.2f} ({row['effectivity_low']:.2f}-{row['effectivity_high']:.2f})")
            table.append(row)
    keys = ["scene", "label", "tetrahedra", "c", "c_error", "method", "c_coarse", "converged", "iterations",
            "seconds", "estimate_seconds", "peak_gb", "c_ref", "c_ref_error", "true_error", "effectivity",
            "effectivity_low", "effectivity_high"]
    with open(os.path.join(args.out, "mesh_error.csv"), "w", newline="") as fh:
        w = csv.DictWriter(fh, keys, extrasaction="ignore")
        w.writeheader()
        w.writerows(table)
    with open(os.path.join(args.out, "machine.json"), "w") as fh:
        json.dump(machine_info(), fh, indent=2)
    plot_trade(table, os.path.join(args.out, "trade.png"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
