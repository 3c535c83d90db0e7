"""Resolution where it matters: c error against tetrahedra and wall time, for uniform meshes
and meshes graded towards the contacts (``contact_mesh_size``), measured in one run.

    python benchmarks/bench_adaptive.py [--out benchmarks/results] [--quick]

The case is 6 beads of radius 0.7 around a gel that swells freely by r_sw = 3: along a nested
uniform family its c falls monotonically (the default 20-bead case has several nearby
equilibria, and its c scatters by +-0.4 points between meshes, which would hide any trend).
Runs, each in its own process (so its peak memory is its own):

* uniform: the nested family ``ball(h = 0.4, surface_h = 0.24)`` refined 0, 1, 2 times
  (1,390 -> 88,960 tetrahedra); its finest level is the reference ``c_ref``;
* adaptive: the same ball (interior h = 0.4, surface 0.24) graded to ``contact_mesh_size``
  = 0.16, 0.12, 0.08 on the patches facing the beads (patch radius the default
  ``R_b / r_sw^(1/3)``), and ``contact_mesh_size`` 0.12 on patches of half that radius.

Writes ``adaptive.csv`` (one row per run: kind, contact_mesh_size, patch radius, refinements,
tetrahedra, mesh quality, mesh and confined-solve seconds, total wall time, peak memory,
iterations, c, |c - c_ref|), ``machine.json`` and ``adaptive.png`` (|c - c_ref| against
tetrahedra and against wall time, uniform and adaptive), and prints the table.  ``--quick``
leaves out the reference level and the finest adaptive mesh, and takes the finest run left as
the reference.
"""

import argparse
import csv
import json
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))

#: the case: a monotone nested family (docs/speed-accuracy.md), draft-sized base mesh
CASE = dict(beads=6, bead_radius=0.7, swelling_ratio=3.0, mesh_size=0.4, surface_mesh_size=0.24,
            image_resolution=16)


def run_one(spec):
    """One run described by ``spec`` (a dict), in this process: its row."""
    import resource

    from shapeopt_hydrogel.study import ConfinementParameters, run_confinement
    from shapeopt_hydrogel.study.model import contact_patch_radius

    params = ConfinementParameters(**{**CASE, **spec["parameters"]})
    t = time.perf_counter()
    result = run_confinement(params, progress=False, outputs=("summary",))
    total = time.perf_counter() - t
    stage = result.stages["confined"]
    stats = result.mesh_stats
    return dict(label=spec["label"], kind=spec["kind"], contact_mesh_size=params.contact_mesh_size,
                patch_radius=contact_patch_radius(params) if params.contact_mesh_size else None,
                refinements=params.refinements, tetrahedra=int(stats["tetrahedra"]),
                min_dihedral=float(stats["min_dihedral_angle"]), min_radius_ratio=float(stats["min_radius_ratio"]),
                c=float(result.c), converged=bool(result.converged), iterations=int(stage.iterations),
                mesh_s=float(result.timings["mesh"]), confined_s=float(stage.seconds), total_s=total,
                peak_gb=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20)


def specs(quick):
    """The runs, cheapest first within each kind."""
    out = [dict(label=f"uniform level {level}", kind="uniform", parameters=dict(refinements=level))
           for level in range(2 if quick else 3)]
    for h in (0.16, 0.12) + (() if quick else (0.08,)):
        out.append(dict(label=f"adaptive {h:g}", kind="adaptive", parameters=dict(contact_mesh_size=h)))
    out.append(dict(label="adaptive 0.12, half patch", kind="adaptive",
                    parameters=dict(contact_mesh_size=0.12, contact_patch_radius=0.5 * 0.7 / 3.0 ** (1 / 3))))
    return out


def plot(rows, reference, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    floor = 1e-3
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.2), sharey=True)
    for ax, x, xlabel in ((axes[0], "tetrahedra", "tetrahedra"), (axes[1], "total_s", "wall time of the run [s]")):
        for kind, style in (("uniform", "o-"), ("adaptive", "s")):
            mine = sorted((r for r in rows if r["kind"] == kind and r is not reference), key=lambda r: r[x])
            ax.plot([r[x] for r in mine], [max(abs(r["c"] - reference["c"]), floor) for r in mine], style,
                    label=kind, zorder=3)
            for r in mine:
                ax.annotate(r["label"].replace("uniform ", "").replace("adaptive ", "h_c "),
                            (r[x], max(abs(r["c"] - reference["c"]), floor)), fontsize=7,
                            xytext=(4, 3), textcoords="offset points")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())  # decades only: no crowded labels
        ax.set_xlabel(xlabel)
        ax.grid(True, which="both", lw=0.3, color="0.85")
    axes[0].set_ylabel("|c - c_ref| [points]")
    axes[0].legend(fontsize=8)
    fig.suptitle(f"6 beads, R_b = 0.7, r_sw = 3: c_ref = {reference['c']:.2f} % ({reference['label']}, "
                 f"{reference['tetrahedra']:,} tetrahedra)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=os.path.join(HERE, "results"))
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--one", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.one:
        print(json.dumps(run_one(json.loads(args.one))))
        return 0
    from _isolated import run_each
    from _machine import machine_info, machine_report

    os.makedirs(args.out, exist_ok=True)
    print(machine_report(), flush=True)
    def report(row):
        print(f"{row['label']:>26}: {row['tetrahedra']:>7} tets, c = {row['c']:.4f} %, {row['iterations']} it, "
              f"mesh {row['mesh_s']:.1f} s, confined {row['confined_s']:.1f} s, total {row['total_s']:.1f} s, "
              f"{row['peak_gb']:.2f} GB, min dihedral {row['min_dihedral']:.1f}", flush=True)

    rows = run_each(__file__, specs(args.quick), report)
    if not rows:
        return 1
    # the reference: the finest uniform level (the most refined mesh everywhere)
    uniform = sorted((r for r in rows if r["kind"] == "uniform"), key=lambda r: r["tetrahedra"])
    reference = uniform[-1] if uniform else max(rows, key=lambda r: r["tetrahedra"])
    for r in rows:
        r["error"] = abs(r["c"] - reference["c"])
    print(f"\nreference: {reference['label']}, {reference['tetrahedra']:,} tetrahedra, c_ref = {reference['c']:.4f} %")
    print("| run | tetrahedra | min dihedral | iterations | wall time | c | abs(c - c_ref) |")
    print("|---|---|---|---|---|---|---|")
    for r in sorted(rows, key=lambda r: (r["kind"] != "uniform", r["tetrahedra"])):
        print(f"| {r['label']} | {r['tetrahedra']:,} | {r['min_dihedral']:.1f}° | {r['iterations']} | "
              f"{r['total_s']:.1f} s | {r['c']:.2f} % | {r['error']:.2f} |")
    with open(os.path.join(args.out, "adaptive.csv"), "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    with open(os.path.join(args.out, "machine.json"), "w") as fh:
        json.dump(machine_info(), fh, indent=2)
    plot(rows, reference, os.path.join(args.out, "adaptive.png"))
    print(f"wrote {args.out}/adaptive.csv, machine.json, adaptive.png")
    return 0


if __name__ == "__main__":
    sys.path.insert(0, HERE)
    sys.exit(main())
