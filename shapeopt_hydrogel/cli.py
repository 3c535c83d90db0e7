"""The ``hydrogel`` command: the paper's confined-bead study from the terminal.

Subcommands::

    hydrogel confine [options]     the unconfined and confined equilibria, analysis, figures
    hydrogel free [options]        the unconfined equilibrium alone
    hydrogel sweep [options]       swelling suppression c vs N_b (Fig. 3G), in parallel
    hydrogel run SCENE.toml        a declarative scene (see docs/study.md)

Every run prints a table at the end; progress bars go to stderr (``--quiet`` turns them off).
Errors from bad input print one line naming the cause and exit with status 2.
"""

import argparse
import sys

from shapeopt.errors import ShapeOptError

__all__ = ["main", "build_parser"]


def _gel_options(p, out_default):
    from .study import DEFAULT_MESH_SIZE

    g = p.add_argument_group("gel")
    g.add_argument("--swelling-ratio", type=float, default=3.0, metavar="R",
                   help="free swelling ratio r_sw = V_free / V_i (default 3)")
    g.add_argument("--chi", type=float, default=0.499, help="Flory-Huggins parameter (default 0.499)")
    g.add_argument("--phi-ref", type=float, default=0.0359465, help="reference polymer fraction (default 0.0359465)")
    g.add_argument("--elastic", type=float, default=1.0, help="relative elastic strength (default 1)")
    g.add_argument("--gel-radius", type=float, default=1.0, help="radius of the initial ball (default 1)")
    g.add_argument("--network", choices=("neo-hookean", "isotropic"), default="neo-hookean",
                   help="network elasticity: neo-hookean (resists shear; default) or isotropic "
                        "(the paper's volume-only energy)")
    g.add_argument("--mesh-size", type=float, default=DEFAULT_MESH_SIZE, metavar="H",
                   help=f"edge length of the generated ball (default {DEFAULT_MESH_SIZE})")
    g.add_argument("--surface-mesh-size", type=float, default=None, metavar="H",
                   help="edge length on the ball's surface (default min(H, 0.18 R))")
    s = p.add_argument_group("solver")
    s.add_argument("--method", default="newton",
                   help="optimizer: newton (default), lbfgs, conjugate_gradient, linesearch, relax, "
                        "or several joined by '+'")
    s.add_argument("--max-iterations", type=int, default=500, metavar="N", help="iteration cap per solve (default 500)")
    s.add_argument("--etol", type=float, default=1e-10, help="relative energy change to stop at (default 1e-10)")
    s.add_argument("--ctol", type=float, default=1e-10, help="constraint tolerance (default 1e-10)")
    o = p.add_argument_group("output")
    o.add_argument("--seed", type=int, default=0, help="seed of the bead placement and the mesh (default 0)")
    o.add_argument("--out", default=out_default, metavar="DIR", help=f"output directory (default {out_default})")
    o.add_argument("--quiet", action="store_true", help="no progress bars")


def _bead_options(p, with_count=True):
    if with_count:
        p.add_argument("--beads", type=int, default=20, metavar="N", help="number of beads N_b (default 20)")
    p.add_argument("--bead-radius", type=float, default=0.7, metavar="R_B", help="bead radius R_b (default 0.7)")
    p.add_argument("--image-resolution", type=int, default=128, metavar="N",
                   help="voxels across the simulated image (default 128)")


def build_parser():
    """The argument parser of ``hydrogel`` (one subparser per subcommand)."""
    parser = argparse.ArgumentParser(prog="hydrogel", description="Hydrogel swelling under confinement "
                                     "(the paper's confined-bead study).")
    sub = parser.add_subparsers(dest="command", required=True, metavar="{confine,free,sweep,run}")
    confine = sub.add_parser("confine", help="unconfined and confined equilibria, analysis and figures")
    _bead_options(confine)
    _gel_options(confine, "results")
    free = sub.add_parser("free", help="the unconfined equilibrium alone")
    _gel_options(free, "results/free")
    sweep = sub.add_parser("sweep", help="swelling suppression c vs N_b (Fig. 3G), in parallel")
    sweep.add_argument("--bead-counts", default="5,10,15,20,25,30,35,40", metavar="LIST",
                       help="comma-separated N_b values (default 5,10,...,40)")
    sweep.add_argument("--jobs", type=int, default=None, metavar="N", help="worker processes (default: all cores)")
    _bead_options(sweep, with_count=False)
    _gel_options(sweep, "results/sweep")
    run = sub.add_parser("run", help="run a scene file (TOML)")
    run.add_argument("scene", metavar="SCENE.toml")
    run.add_argument("--out", default=None, metavar="DIR", help="output directory (default: the scene's, else results/<scene name>)")
    run.add_argument("--quiet", action="store_true", help="no progress bars")
    return parser


def _parameters(args, **extra):
    from .study import ConfinementParameters

    return ConfinementParameters(
        swelling_ratio=args.swelling_ratio, chi=args.chi, phi_ref=args.phi_ref, elastic=args.elastic,
        gel_radius=args.gel_radius, mesh_size=args.mesh_size,
        surface_mesh_size=args.surface_mesh_size, method=args.method,
        max_iterations=args.max_iterations, etol=args.etol, ctol=args.ctol, seed=args.seed,
        network=args.network, **extra)


def _bead_counts(text):
    try:
        counts = [int(t) for t in text.split(",") if t.strip()]
    except ValueError:
        raise ShapeOptError(f"--bead-counts must be comma-separated integers, got {text!r}") from None
    if not counts or min(counts) < 1:
        raise ShapeOptError(f"--bead-counts needs integers >= 1, got {text!r}")
    return counts


def main(argv=None):
    """Entry point of ``hydrogel``; returns the exit status: 0 when the run finished (with a warning on stderr if a solve
    stopped before converging), 2 for bad input, 130 when interrupted."""
    args = build_parser().parse_args(argv)
    progress = not args.quiet
    try:
        if args.command == "confine":
            from .study import run_confinement

            params = _parameters(args, beads=args.beads, bead_radius=args.bead_radius,
                                 image_resolution=args.image_resolution)
            result = run_confinement(params, out_dir=args.out, progress=progress)
            print(result.table())
            print(f"wrote {len(result.files)} files to {args.out}")
            converged = all(s.converged for s in result.stages.values())
        elif args.command == "free":
            from .study import run_free

            result = run_free(_parameters(args), out_dir=args.out, progress=progress)
            print(result.table())
            print(f"wrote {len(result.files)} files to {args.out}")
            converged = result.stage.converged
        elif args.command == "sweep":
            from .study import run_sweep

            params = _parameters(args, bead_radius=args.bead_radius, image_resolution=args.image_resolution)
            result = run_sweep(_bead_counts(args.bead_counts), params, jobs=args.jobs, out_dir=args.out,
                               progress=progress)
            print(result.table())
            print(f"wrote {len(result.files)} files to {args.out}")
            converged = all(r["converged"] for r in result.rows)
        else:
            from .scene import load_scene, run_scene

            scene = load_scene(args.scene)
            result = run_scene(scene, out_dir=args.out, progress=progress)
            print(result.table())
            print(f"wrote {len(result.files)} files to {result.out_dir}")
            converged = all(s.converged for s in result.stages.values())
    except ShapeOptError as err:
        print(f"hydrogel {args.command}: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"hydrogel {args.command}: interrupted", file=sys.stderr)
        return 130
    if not converged:
        print("warning: a solve stopped before converging (see the table); raise --max-iterations or "
              "try another --method", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
