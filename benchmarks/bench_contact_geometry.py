"""Contact as geometry: the cases of a gel among beads that vertex-only contact got wrong, held
at the gel's vertices and on its whole surface, and what the step filter costs.

    python benchmarks/bench_contact_geometry.py [--cases default,40x0.3@0.104,...] [--timeout 900]
    python benchmarks/bench_contact_geometry.py --filter-cost [--refinements 0,1,2] [--contacts surface]

For each case and each contact mode (``vertices``: one-sided rows on the boundary vertices;
``surface``: :class:`shapeopt.constraints.SurfaceContact`, the whole boundary surface), one
run of the study in its own process (``--timeout`` seconds at most): converged, iterations,
seconds of the confined solve, c, the deepest boundary face inside any bead (over R_b), the
beads a face cuts deeper than 1e-6 R_b, the beads whose centre the gel covers, and the
check's verdict.  ``level-set cage``: the framework alone (no study), a gel ball swelling in
a cage of six spheres on the axes given as generic ``ScalarPotential`` one-sided
constraints, declared convex (``convex=True``).

``--filter-cost``: the default case's confined solve with the step filter and without it
(every other check the same), at the default mesh refined ``--refinements`` times (0: 4,833
tetrahedra, 1: 38,664, 2: 309,312; default 0 and 2): the filter's share of a Newton
iteration; for each of ``--contacts``.
"""

import argparse
import json
import os
import subprocess
import sys
import time

sys.path.insert(0, os.path.dirname(__file__))

CASES = {
    "default": {},
    "40x0.3@0.104": dict(beads=40, bead_radius=0.3, surface_mesh_size=0.104),
    "40x0.3@0.3": dict(beads=40, bead_radius=0.3, surface_mesh_size=0.3),
    "60x0.25": dict(beads=60, bead_radius=0.25),
    "40x0.2@h0.3": dict(beads=40, bead_radius=0.2, mesh_size=0.3),
    "r_sw 9.9": dict(swelling_ratio=9.9),
    "tethered K 0.05@h0.3": dict(bead_stiffness=0.05, mesh_size=0.3),
    "h 0.14": dict(mesh_size=0.14),
    "publication": dict(preset="publication"),
}


def run_case(name, contact):
    """One study run: the row of the table (JSON-ready)."""
    from shapeopt_hydrogel.analysis import GeometryError
    from shapeopt_hydrogel.study import ConfinementParameters, run_confinement

    case = dict(CASES[name])
    preset = case.pop("preset", None)
    params = (ConfinementParameters.preset(preset, contact=contact, **case) if preset else
              ConfinementParameters(contact=contact, **case))
    start = time.perf_counter()
    row = {"case": name, "contact": contact}
    try:
        result = run_confinement(params, progress=False, outputs=("summary",))
        report, stage = result.geometry["confined"], result.stages["confined"]
        row.update(converged=stage.converged, iterations=stage.iterations, seconds=stage.seconds, c=result.c,
                   check="ok" if report.ok else "fails")
    except GeometryError as error:
        report = error.report
        row.update(converged=None, check="fails")
    row["wall"] = time.perf_counter() - start
    radius = params.bead_radius
    depths = [c.depth for c in report.obstacles if c.depth is not None]
    row["deepest_over_R"] = max(depths) / radius if depths else None
    row["beads_cut"] = sum(1 for c in report.obstacles if c.depth is not None and c.depth > 1e-6 * radius)
    row["centres_inside"] = len(report.centers_inside)
    return row


def run_cage(contact):
    """The framework alone: a gel ball (h 0.5) swelling threefold in a cage of six spheres of
    radius 0.2 on the axes, given as generic level sets, Newton."""
    import warnings

    import numpy as np

    import shapeopt as so
    from shapeopt.geometry import check_geometry
    from shapeopt_hydrogel import Hydrogel, NetworkShear, ScalarPotential, phi0_for_swelling_ratio

    gel = so.meshgen.ball(1.0, h=0.5)
    reference = gel.copy()
    network = Hydrogel.flory_rehner(reference, chi=0.499, phi_initial=phi0_for_swelling_ratio(3.0), phi_ref=0.0359465)
    problem = so.OptimizationProblem(gel)
    problem.add_energy(network)
    problem.add_energy(NetworkShear.for_gel(network))
    boundary = so.Selection(gel, boundary=True)
    r, spheres = 0.2, []
    for c in 1.25 * np.vstack([np.eye(3), -np.eye(3)]):  # on the axes: a cage the gel cannot slide out of
        sphere = ScalarPotential(lambda x, y, z, c=c: ((x - c[0]) ** 2 + (y - c[1]) ** 2 + (z - c[2]) ** 2) / r ** 2 - 1,
                                 convex=True)  # declared: a ball's inside is convex, so faces are certified
        spheres.append(sphere)
        if contact == "surface":
            problem.add_constraint(so.constraints.SurfaceContact(sphere, boundary))
        else:
            problem.add_local_constraint(sphere, selection=boundary, onesided=True)
    problem.add_constraint(so.constraints.MeanRotation(reference.vertices))
    start = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = so.ShapeOptimizer(problem, gel).newton(200, quiet=True, etol=0.0, gtol=1e-10)
    seconds = time.perf_counter() - start
    report = check_geometry(gel, spheres, held=contact)
    depths = [c.depth for c in report.obstacles if c.depth is not None]
    return {"case": "level-set cage", "contact": contact, "converged": result.converged, "criterion": result.criterion,
            "iterations": result.iterations, "seconds": seconds, "wall": seconds, "c": None,
            "check": "ok" if report.ok else "fails", "deepest_over_R": max(depths) / r if depths else None,
            "beads_cut": sum(1 for d in depths if d > 1e-6 * r), "centres_inside": len(report.centers_inside),
            "swelling": so.Volume().total(gel) / so.Volume().total(reference)}


def filter_cost(refinements, contact):
    """The default case's confined solve with and without the step filter."""
    from shapeopt.constraints import crossing
    from shapeopt_hydrogel.study import ConfinementParameters, run_confinement

    params = ConfinementParameters(refinements=refinements, contact=contact)
    out = {"refinements": refinements, "contact": contact}
    for label in ("with", "without"):
        if label == "without":
            crossing.step_crossing = lambda *args, **kwargs: None
        result = run_confinement(params, progress=False, outputs=("summary",))
        stage = result.stages["confined"]
        out[label] = {"seconds": stage.seconds, "iterations": stage.iterations, "c": result.c}
    out["tetrahedra"] = int(result.reference.count(3))
    return out


def _fmt(v, spec):
    return "-" if v is None else format(v, spec)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", default=",".join(list(CASES) + ["level-set cage"]))
    ap.add_argument("--contacts", default="vertices,surface")
    ap.add_argument("--timeout", type=float, default=900.0)
    ap.add_argument("--filter-cost", action="store_true")
    ap.add_argument("--refinements", default="0,2",
                    help="with --filter-cost: the default mesh's refinements to measure (0: 4,833 tetrahedra, "
                         "1: 38,664, 2: 309,312)")
    ap.add_argument("--one", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.one:
        spec = json.loads(args.one)
        if "refinements" in spec:
            row = filter_cost(spec["refinements"], spec.get("contact", "vertices"))
        elif spec["case"] == "level-set cage":
            row = run_cage(spec["contact"])
        else:
            row = run_case(spec["case"], spec["contact"])
        print(json.dumps(row))
        return
    from _machine import machine_report

    print(machine_report())
    if args.filter_cost:
        for contact in args.contacts.split(","):
            for refinements in (int(r) for r in args.refinements.split(",")):
                spec = json.dumps({"refinements": refinements, "contact": contact})
                out = subprocess.run([sys.executable, __file__, "--one", spec], capture_output=True, text=True)
                row = json.loads(out.stdout.strip().splitlines()[-1])
                w, wo = row["with"], row["without"]
                share = (w["seconds"] / w["iterations"] - wo["seconds"] / wo["iterations"]) / (w["seconds"] / w["iterations"])
                print(f"{contact}, refinements {refinements} ({row['tetrahedra']} tetrahedra): with the filter {w['iterations']} it, {w['seconds']:.2f} s; without "
                      f"{wo['iterations']} it, {wo['seconds']:.2f} s; c {w['c']:.4f} / {wo['c']:.4f} %; the filter's share "
                      f"of an iteration {100 * share:.0f} %", flush=True)
        return
    print("| case | contact | converged | iterations | confined solve | c | deepest face / R_b | beads cut | "
          "centres inside | check |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name in args.cases.split(","):
        for contact in args.contacts.split(","):
            spec = json.dumps({"case": name, "contact": contact})
            try:
                out = subprocess.run([sys.executable, __file__, "--one", spec], capture_output=True, text=True,
                                     timeout=args.timeout)
            except subprocess.TimeoutExpired:
                print(f"| {name} | {contact} | not finished in {args.timeout:.0f} s | | | | | | | |", flush=True)
                continue
            if out.returncode:
                print(f"| {name} | {contact} | failed: {out.stderr.strip().splitlines()[-1:]} | | | | | | | |", flush=True)
                continue
            r = json.loads(out.stdout.strip().splitlines()[-1])
            print(f"| {name} | {contact} | {r['converged']} | {_fmt(r.get('iterations'), 'd')} | "
                  f"{_fmt(r.get('seconds'), '.1f')} s | {_fmt(r.get('c'), '.2f')} | {_fmt(r['deepest_over_R'], '.2e')} | "
                  f"{r['beads_cut']} | {r['centres_inside']} | {r['check']} |", flush=True)


if __name__ == "__main__":
    main()
