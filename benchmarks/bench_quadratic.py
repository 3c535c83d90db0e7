"""The quadratic gel against the linear one on the same unknowns (docs/speed-accuracy.md,
"Quadratic elements").

    python benchmarks/bench_quadratic.py [--presets draft,default] [--contacts surface,vertices]

For each preset the default case's mesh is refined once; the linear run is the study's own
on that mesh (``refinements + 1``), the quadratic runs read it as quadratic tetrahedra
(:class:`shapeopt_hydrogel.quadratic.QuadraticHydrogel`) and hold the beads either by the flat
triangles through the nodes (``surface``: the study's ``SurfaceContact`` on the refined mesh)
or at the nodes alone (``vertices``).  Each row: c from the curved volumes (and from the
refined mesh's flat volumes; the linear run's c is the flat one), the solve's iterations and
wall time, and for the quadratic runs how far the curved surface enters the beads (each
boundary face sampled at 325 points), and how far the nodes stand off them, in units of the
bead radius.  Each run in its own process.
"""

import argparse
import json
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))


def curved_depths(vertices, elements, centers, radius, n=24):
    """``(deepest point of the curved faces inside a bead, nearest node's stand-off)``, both
    over the bead radius (the first negative where a face enters a bead)."""
    import numpy as np

    from shapeopt.geometry.quadratic_distance import feature_shape
    from shapeopt.mesh.quadratic import quadratic_boundary

    _, _, faces = quadratic_boundary(elements)
    points = np.array([(i / n, j / n) for i in range(n + 1) for j in range(n + 1 - i)])
    N, _, _ = feature_shape(2, points)
    S = np.einsum("sa,fai->fsi", N, vertices[faces])
    nodes = vertices[np.unique(faces)]
    deepest = min(float((np.linalg.norm(S - c, axis=2) - radius).min()) for c in centers)
    standoff = min(float((np.linalg.norm(nodes - c, axis=1) - radius).min()) for c in centers)
    return deepest / radius, standoff / radius


def _number(value):
    return "-" if value is None else f"{value:.4f}"


def run_one(spec):
    from dataclasses import replace

    import shapeopt as so
    from shapeopt.functionals.quadratic import QuadraticVolume
    from shapeopt.mesh.quadratic import QuadraticTetrahedra
    from shapeopt_hydrogel.quadratic import QuadraticHydrogel
    from shapeopt_hydrogel.study import ConfinementParameters
    from shapeopt_hydrogel.study.model import reference_ball
    from shapeopt_hydrogel.study.pipeline import run_case
    from shapeopt_hydrogel.study.protocol import confinement_case
    from shapeopt_hydrogel.study.record import swelling_suppression

    coarse_params = ConfinementParameters.preset(spec["preset"], image_resolution=16, error_estimate="none",
                                                 sensitivities=False, contact=spec["contact"])
    params = replace(coarse_params, refinements=coarse_params.refinements + 1)
    refinement = so.meshgen.refine(reference_ball(coarse_params), project=so.meshgen.onto_sphere(params.gel_radius),
                                   details=True)
    case, centers = confinement_case(params, (), None, False, {}, None)
    if not (case.reference.vertices == refinement.mesh.vertices).all():
        raise RuntimeError("the refined reference is not the study's mesh")
    elements = QuadraticTetrahedra.of_refinement(refinement)
    if spec["elements"] == "quadratic":
        shear = sum(f.modulus * scale for f, scale in case.energies)
        case = replace(case, gel=QuadraticHydrogel(case.gel, elements, shear_modulus=shear), energies=[],
                       continuation=None, gel_at=None, coarse=None, no_estimate_reason=None, sensitivities=False,
                       outputs=())
    else:
        case = replace(case, outputs=())
    t = time.perf_counter()
    run = run_case(case, progress=False)
    seconds = time.perf_counter() - t
    curved, flat = QuadraticVolume(elements), so.Volume()
    states = (case.reference, run.free, run.confined)
    # (the linear run's body is its flat faces, held whole by its SurfaceContact: no curved depth)
    deepest, standoff = curved_depths(run.confined.vertices, elements, centers, params.bead_radius)
    if spec["elements"] == "linear":
        deepest = None
    stage = run.stages["confined"]
    return dict(preset=spec["preset"], elements=spec["elements"], contact=spec["contact"],
                quadratic_elements=elements.n, c_curved=swelling_suppression(*(curved.total(m) for m in states)),
                c_flat=swelling_suppression(*(flat.total(m) for m in states)), converged=bool(stage.converged),
                iterations=int(stage.iterations), seconds=seconds, deepest_over_R=deepest,
                node_standoff_over_R=standoff)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--presets", default="draft,default")
    parser.add_argument("--contacts", default="surface,vertices")
    parser.add_argument("--one", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.one:
        print(json.dumps(run_one(json.loads(args.one))))
        return
    sys.path.insert(0, HERE)
    from _isolated import run_each
    from _machine import machine_report

    specs = []
    for preset in args.presets.split(","):
        specs.append(dict(preset=preset, elements="linear", contact="surface"))
        specs += [dict(preset=preset, elements="quadratic", contact=c) for c in args.contacts.split(",")]
    for spec in specs:
        spec["label"] = f"{spec['preset']} {spec['elements']} {spec['contact']}"
    print(machine_report())
    print(f"{'preset':>12} {'elements':>10} {'contact':>9} {'c (curved)':>11} {'c (flat)':>9} {'it':>4} "
          f"{'seconds':>8} {'deepest/R':>10} {'stand-off/R':>12}")

    def report(row):
        print(f"{row['preset']:>12} {row['elements']:>10} {row['contact']:>9} {row['c_curved']:>10.2f}% "
              f"{row['c_flat']:>8.2f}% {row['iterations']:>4} {row['seconds']:>8.1f} {_number(row['deepest_over_R']):>10} "
              f"{row['node_standoff_over_R']:>12.4f}", flush=True)

    run_each(__file__, specs, report)


if __name__ == "__main__":
    main()
