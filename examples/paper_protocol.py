"""The paper's fixed-step protocol followed step by step, beside the default model's
equilibrium (docs/paper-protocol.md).

The paper minimizes the volume-only Flory–Rehner energy (``Hydrogel`` alone) with Morpho's
``relax``: fixed steps of 0.1 along the projected gradient, no convergence test.  This example
relaxes the free gel and the confined gel of one case once each and records both states at a
list of step counts (through the optimizer's callback: one run, not one run per count).  At
each count it measures

* ``c_same_step``: the swelling suppression against the free gel after the same steps (what
  ``hydrogel confine --protocol paper --steps N`` reports as ``c``);
* ``c_exact_free``: the suppression against the exact free volume ``V_i r_sw``;
* ``core_I3``, ``outer_I3``: the volume-weighted mean of ``I3 = det CG`` (the Cauchy–Green
  tensor of the confined state relative to the free state at the same step) over the elements
  whose centroids lie within 0.5 of the gel's radius from its centroid, and beyond 0.8 of it
  (the normalized radius of the study's profiles);
* ``core_J_free``, ``core_J_conf``: the mean volume ratio ``V / V0`` of those core elements in
  the free and the confined gel (the free gel's core has swollen once it reaches ``r_sw``);
* ``max_radius_over_shell``: the gel's largest distance from the centre over the radius
  ``R + R_b`` of the bead centres' shell (above 1: the gel has gone out between the beads);
* ``geometry_ok``: the study's geometric check of the confined state
  (:func:`~shapeopt_hydrogel.analysis.check_geometry`), and what it counts:
  ``faces_in_beads`` (boundary faces deeper into a bead than their chord error),
  ``bead_centers_inside`` (bead centres inside the gel), ``inverted_elements``,

and the same quantities for the default model's converged answer (``run_confinement`` with
``ConfinementParameters()``: the network's shear stiffness added, Newton to the force test).
It writes ``paper_protocol.csv`` and ``paper_protocol.png`` into ``--out``.

    python examples/paper_protocol.py [--out DIR] [--steps 100 300 ...] [--beads N]
                                      [--mesh-size H] [--surface-mesh-size H] [--quiet]
"""

import argparse
import csv
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

#: The step counts recorded by default (the paper ran 100,000).
DEFAULT_STEPS = (100, 300, 1000, 3000, 10000, 30000, 100000)

#: Normalized radius below which an element is in the core, and above which in the outer shell.
CORE_RADIUS = 0.5
OUTER_RADIUS = 0.8

#: The CSV's columns, in order.
COLUMNS = ("model", "steps", "converged", "V_free_over_V_i", "V_conf_over_V_i", "c_same_step", "c_exact_free",
           "core_I3", "outer_I3", "core_J_free", "core_J_conf", "max_radius_over_shell", "geometry_ok",
           "faces_in_beads", "bead_centers_inside", "inverted_elements", "free_seconds", "confined_seconds")

PAPER = "paper protocol"
DEFAULT_MODEL = "default model (converged)"

DEFAULT_OUT = Path("results") / "paper_protocol"


def confined_case(params):
    """``params`` if it has beads (this example compares confined gels); else a ValueError."""
    if params.beads < 1:
        raise ValueError(f"the paper's protocol is compared on a confined gel: beads must be >= 1, got {params.beads}")
    return params


def relax_states(reference, gel, obstacles, energies, steps, stepsize, ctol, name="relax", progress=False):
    """Fixed-step ``relax`` from ``reference`` with the gel (plus ``energies``, ``(functional,
    prefactor)`` pairs) and each obstacle's one-sided constraint on the boundary vertices
    (the paper's model), through the study's stage
    runner, run once for ``max(steps)`` steps with no convergence test.  Returns ``{step:
    (vertices, seconds)}`` for every requested step count (the positions after that many
    steps and the wall time taken to reach them)."""
    from shapeopt_hydrogel.study.solver import confine

    wanted = sorted({int(n) for n in steps})
    states = {}

    def record(state):
        if state.iteration in wanted:
            states[state.iteration] = (state.x.reshape(reference.vertices.shape).copy(), state.time)

    _, stage = confine(reference, gel, obstacles, name=name, progress=progress, extra_energies=energies,
                       callback=record, contact="vertices", method="relax", max_iterations=wanted[-1], gtol=0.0,
                       etol=0.0, ctol=ctol, stepsize=stepsize)
    missing = [n for n in wanted if n not in states]
    if missing:
        raise RuntimeError(f"{name}: relax stopped after {stage.iterations} steps ({stage.message}); "
                           f"no state at steps {missing}")
    return states


def shell_means(reference, free, confined):
    """Volume-weighted means of ``I3`` (confined relative to free) and of the volume ratios
    ``V / V0`` in the core (normalized radius < :data:`CORE_RADIUS`) and the outer shell
    (> :data:`OUTER_RADIUS`), the normalized radius measured as the study's profiles do: an
    element centroid's distance from the confined gel's centroid over the largest such
    distance."""
    from shapeopt_hydrogel import analysis as an

    I3 = an.strain_invariants(free, confined).I3
    centroids = an.element_centroids(confined)
    r = np.linalg.norm(centroids - an.gel_centroid(confined), axis=1)
    r = r / r.max()
    w = confined.measures()
    core, outer = r < CORE_RADIUS, r > OUTER_RADIUS
    V0 = reference.measures()

    def mean(values, where):
        return float(np.average(values[where], weights=w[where]))

    return {"core_I3": mean(I3, core), "outer_I3": mean(I3, outer),
            "core_J_free": mean(free.measures() / V0, core), "core_J_conf": mean(confined.measures() / V0, core)}


def measure(params, reference, bead_centers, free, confined):
    """The row of one (free, confined) pair of states of the gel ``reference`` confined by the
    beads of ``params`` at ``bead_centers``: volumes, both suppressions, the core and outer
    means of :func:`shell_means`, the largest radius over the bead shell's and the geometric
    check of the confined state."""
    import shapeopt as so

    from shapeopt_hydrogel import Beads
    from shapeopt_hydrogel.analysis import check_geometry
    from shapeopt_hydrogel.study import swelling_suppression

    vol = so.Volume()
    V_i, V_free, V_conf = (float(vol.total(m)) for m in (reference, free, confined))
    shell = params.gel_radius + params.bead_radius
    report = check_geometry(confined, [Beads(bead_centers, params.bead_radius)], reference=reference,
                            bead_centers=bead_centers, bead_radius=params.bead_radius)
    return {"V_free_over_V_i": V_free / V_i, "V_conf_over_V_i": V_conf / V_i,
            "c_same_step": swelling_suppression(V_i, V_free, V_conf),
            "c_exact_free": swelling_suppression(V_i, V_i * params.swelling_ratio, V_conf),
            **shell_means(reference, free, confined),
            "max_radius_over_shell": float(np.linalg.norm(confined.vertices, axis=1).max() / shell),
            "geometry_ok": bool(report.ok), "faces_in_beads": int(report.faces_beyond),
            "bead_centers_inside": len(report.centers_inside),
            "inverted_elements": 0 if report.inverted is None else len(report.inverted)}


def paper_protocol_rows(params=None, steps=DEFAULT_STEPS, progress=False):
    """The paper's protocol for ``params`` (default: the study's default case) followed
    through ``steps``: the free and the confined gel each relaxed once (the volume-only
    energy, ``params.stepsize``), measured at every step count.  Returns one row (a dict with
    the keys of :data:`COLUMNS`) per step count."""
    from shapeopt_hydrogel.study import ConfinementParameters
    from shapeopt_hydrogel.study import confinement_case

    steps = sorted({int(n) for n in steps})
    params = replace(confined_case(params or ConfinementParameters()), protocol="paper", contact="vertices",
                     steps=steps[-1])
    case, centers = confinement_case(params, outputs=(), progress=progress)
    run = dict(energies=case.energies, steps=steps, stepsize=case.solver.stepsize, ctol=case.solver.ctol,
               progress=progress)
    free = relax_states(case.reference, case.gel, (), name="free", **run)
    confined = relax_states(case.reference, case.gel, case.obstacles, name="confined", **run)
    rows = []
    for n in steps:
        free_mesh = case.reference.with_vertices(free[n][0])
        confined_mesh = case.reference.with_vertices(confined[n][0])
        rows.append({"model": PAPER, "steps": n, "converged": False,
                     **measure(params, case.reference, centers, free_mesh, confined_mesh),
                     "free_seconds": free[n][1], "confined_seconds": confined[n][1]})
    return rows


def converged_row(params=None, progress=False):
    """The default model's answer for ``params`` (default: ``ConfinementParameters()``):
    ``run_confinement``, measured as :func:`paper_protocol_rows` measures a step (``steps``:
    the confined solve's Newton iterations)."""
    from shapeopt_hydrogel.study import ConfinementParameters, run_confinement

    params = confined_case(params or ConfinementParameters())
    result = run_confinement(params, progress=progress, outputs=())
    free, confined = result.stages["free"], result.stages["confined"]
    return {"model": DEFAULT_MODEL, "steps": confined.iterations,
            "converged": bool(free.converged and confined.converged),
            **measure(params, result.reference, result.bead_centers, result.free, result.confined),
            "free_seconds": free.seconds, "confined_seconds": confined.seconds}


def write_csv(rows, path):
    """Write ``rows`` with the columns :data:`COLUMNS` to ``path``; returns the path."""
    path = Path(path)
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=COLUMNS)
        writer.writeheader()
        for row in rows:
            writer.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in row.items()})
    return path


def plot(rows, path, title=None):
    """The figure: both suppressions (left) and the core and outer ``I3`` (right) against the
    step count of the paper's protocol (log x), the default model's converged answer as
    horizontal lines.  Returns the path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import FuncFormatter, NullFormatter

    paper = [r for r in rows if r["model"] == PAPER]
    answer = next((r for r in rows if r["model"] == DEFAULT_MODEL), None)
    n = np.array([r["steps"] for r in paper])
    failed = np.array([not r["geometry_ok"] for r in paper], dtype=bool)
    fig, (left, right) = plt.subplots(1, 2, figsize=(10, 5.0))
    # (key, label, colour, draw the converged answer): the converged model's free state is the
    # exact free volume, so its two suppressions are one line
    panels = ((left, "swelling suppression c (%)",
               (("c_same_step", "c against the free gel after the same steps", "C0", True),
                ("c_exact_free", "c against the exact free volume $V_i r_{sw}$", "C1", False))),
              (right, "mean $I_3$ = det CG (confined / free, same step)",
               (("core_I3", "core (r < 0.5)", "C2", True), ("outer_I3", "outer shell (r > 0.8)", "C3", True))))
    for ax, ylabel, series in panels:
        for key, label, color, line in series:
            y = np.array([r[key] for r in paper])
            ax.plot(n, y, color=color, label=f"paper protocol: {label}")
            ax.plot(n[~failed], y[~failed], "o", color=color)
            # open markers: the confined state fails the study's geometric check
            ax.plot(n[failed], y[failed], "o", mfc="white", color=color)
            if answer is not None and line:
                what = "c" if ax is left else label
                ax.axhline(answer[key], color=color, ls="--", lw=1.2, label=f"default model, converged: {what}")
        ax.set_xscale("log")
        ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:,.0f}"))
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_xlabel("fixed relax steps (stepsize 0.1)")
        ax.set_ylabel(ylabel)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.16))
    right.axhline(1.0, color="0.5", lw=0.8)
    if failed.any():
        found = [what for key, what in (("faces_in_beads", "boundary faces inside beads"),
                                        ("bead_centers_inside", "bead centres inside the gel"),
                                        ("inverted_elements", "inverted elements"))
                 if any(r[key] for r in paper)]
        fig.text(0.5, 0.005, f"open markers: the confined state fails the study's geometric check ({', '.join(found)})",
                 ha="center", va="bottom", fontsize=7)
    fig.suptitle(title or "the paper's fixed-step protocol is not an equilibrium", fontsize=10)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def run(out_dir=DEFAULT_OUT, params=None, steps=DEFAULT_STEPS, converged=True, progress=False):
    """The whole example: :func:`paper_protocol_rows` and (with ``converged``)
    :func:`converged_row` for ``params``, written to ``out_dir/paper_protocol.csv`` and
    ``out_dir/paper_protocol.png``.  Returns ``(rows, [csv_path, png_path])``."""
    from shapeopt_hydrogel.study import ConfinementParameters

    params = params or ConfinementParameters()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rows = paper_protocol_rows(params, steps, progress)
    if converged:
        rows.append(converged_row(params, progress))
    title = (f"$N_b$ = {params.beads}, $R_b$ = {params.bead_radius:g}, $r_{{sw}}$ = {params.swelling_ratio:g}, "
             f"h = {params.mesh_size:g}: the paper's fixed-step protocol is not an equilibrium")
    return rows, [write_csv(rows, out / "paper_protocol.csv"), plot(rows, out / "paper_protocol.png", title)]


def format_table(rows):
    """``rows`` as a plain-text table (what :func:`main` prints)."""
    head = ("model", "steps", "V_free/V_i", "V_conf/V_i", "c same-step", "c exact-free", "core I3", "outer I3",
            "core J free", "core J conf", "r_max/shell", "geometry")
    lines = ["  ".join(f"{h:>12}" for h in head)]
    for r in rows:
        cells = ("paper" if r["model"] == PAPER else "converged", str(r["steps"]), f"{r['V_free_over_V_i']:.4f}",
                 f"{r['V_conf_over_V_i']:.4f}", f"{r['c_same_step']:.2f} %", f"{r['c_exact_free']:.2f} %",
                 f"{r['core_I3']:.4f}", f"{r['outer_I3']:.4f}", f"{r['core_J_free']:.4f}",
                 f"{r['core_J_conf']:.4f}", f"{r['max_radius_over_shell']:.4f}",
                 "ok" if r["geometry_ok"] else "FAILED")
        lines.append("  ".join(f"{c:>12}" for c in cells))
    return "\n".join(lines)


def main(argv=None):
    from shapeopt_hydrogel.study import ConfinementParameters

    defaults = ConfinementParameters.defaults()
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", default=str(DEFAULT_OUT), help=f"output directory (default {DEFAULT_OUT})")
    parser.add_argument("--steps", type=int, nargs="+", default=list(DEFAULT_STEPS),
                        help="step counts to record (default %(default)s)")
    parser.add_argument("--beads", type=int, default=defaults["beads"])
    parser.add_argument("--bead-radius", type=float, default=defaults["bead_radius"])
    parser.add_argument("--mesh-size", type=float, default=defaults["mesh_size"])
    parser.add_argument("--surface-mesh-size", type=float, default=defaults["surface_mesh_size"])
    parser.add_argument("--no-converged", action="store_true", help="skip the default model's converged answer")
    parser.add_argument("--quiet", action="store_true", help="no progress bars")
    args = parser.parse_args(argv)
    params = ConfinementParameters(beads=args.beads, bead_radius=args.bead_radius, mesh_size=args.mesh_size,
                                   surface_mesh_size=args.surface_mesh_size)
    started = time.perf_counter()
    rows, paths = run(args.out, params, args.steps, converged=not args.no_converged, progress=not args.quiet)
    print(format_table(rows))
    print(f"wall time {time.perf_counter() - started:.1f} s; wrote {', '.join(str(p) for p in paths)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
