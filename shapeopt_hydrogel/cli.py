"""The ``hydrogel`` command: the paper's confined-bead study from the terminal.

Subcommands::

    hydrogel confine [options]     the unconfined and confined equilibria, analysis, figures
    hydrogel free [options]        the unconfined equilibrium alone
    hydrogel sweep [options]       swelling suppression c vs N_b (Fig. 3G), in parallel
    hydrogel converge [options]    c on nested meshes, Richardson-extrapolated
    hydrogel run SCENE.toml        a declarative scene (see docs/study.md)

Every run prints a table at the end; progress bars go to stderr (``--quiet`` turns them off).

Exit status (:data:`EXIT_CODES`): 0 when every solve converged and every state passed its
geometric checks; 3 when a solve stopped before converging (the results are written and
marked NOT CONVERGED); 4 when a solved state fails its geometric checks (a bead inside the
gel, a face through an obstacle: nothing is written); 2 for bad input; 130 when interrupted.
"""

import argparse
import sys
from types import SimpleNamespace

from shapeopt.errors import ShapeOptError

__all__ = ["main", "build_parser", "parameters_from_args", "EXIT_CODES"]

#: what each exit status of ``hydrogel`` means
EXIT_CODES = {
    0: "every solve converged and every state passed its geometric checks",
    2: "bad input (the message names it)",
    3: "a solve stopped before converging: results written, marked NOT CONVERGED",
    4: "a solved state failed its geometric checks: nothing written",
    130: "interrupted",
}


def _defaults():
    from .study.parameters import ConfinementParameters

    return ConfinementParameters.defaults()


def _method_help():
    from .study.parameters import method_names

    names = method_names()
    default = _defaults()["method"]
    listed = ", ".join(f"{n} (default)" if n == default else n for n in names)
    return f"optimizer: {listed}, or several joined by '+'"


def _gel_options(p, out_default):
    from .study.parameters import NETWORKS, PROTOCOLS, QUALITY_PRESETS

    d = _defaults()
    g = p.add_argument_group("gel")
    g.add_argument("--swelling-ratio", type=float, default=d["swelling_ratio"], metavar="R",
                   help=f"free swelling ratio r_sw = V_free / V_i (default {d['swelling_ratio']:g})")
    g.add_argument("--chi", type=float, default=d["chi"], help=f"Flory-Huggins parameter (default {d['chi']:g})")
    g.add_argument("--phi-ref", type=float, default=d["phi_ref"],
                   help=f"reference polymer fraction (default {d['phi_ref']:g})")
    g.add_argument("--elastic", type=float, default=d["elastic"],
                   help=f"relative elastic strength (default {d['elastic']:g})")
    g.add_argument("--gel-radius", type=float, default=d["gel_radius"],
                   help=f"radius of the initial ball (default {d['gel_radius']:g})")
    g.add_argument("--network-scale", type=float, default=d["network_scale"], metavar="EPS",
                   help=f"prefactor of the network's shear energy, 0 (volume-only) to 1 (default {d['network_scale']:g})")
    g.add_argument("--network", choices=NETWORKS, default=d["network"],
                   help=f"network elasticity: neo-hookean (resists shear) or isotropic "
                        f"(the paper's volume-only energy); default {d['network']}")
    g.add_argument("--quality", choices=list(QUALITY_PRESETS), default=None,
                   help=("mesh preset, measured on the default case: " + "; ".join(
                       f"{q.name}: {q.summary}" for q in QUALITY_PRESETS.values())
                       + " (--mesh-size, --refinements, --surface-mesh-size override it)").replace("%", "%%"))
    g.add_argument("--mesh-size", type=float, default=None, metavar="H",
                   help=f"edge length of the generated ball (default {d['mesh_size']:g})")
    g.add_argument("--refinements", type=int, default=None, metavar="N",
                   help="uniform refinements of the generated ball, each halving every edge: nested meshes "
                        f"(default {d['refinements']})")
    g.add_argument("--surface-mesh-size", type=float, default=d["surface_mesh_size"], metavar="H",
                   help="edge length on the ball's surface (default min(H, 0.18 R), finer where beads need "
                        "it: two swollen edges per bead radius)")
    s = p.add_argument_group("solver")
    s.add_argument("--protocol", choices=PROTOCOLS, default=d["protocol"],
                   help="equilibrium: solved to the force test (default); paper: the paper's fixed-step protocol "
                        "(volume-only energy, --steps steps of relax at --stepsize, free gel after the same steps), "
                        "labelled as not an equilibrium")
    s.add_argument("--steps", type=int, default=d["steps"], metavar="N",
                   help=f"fixed steps of the paper's protocol (default {d['steps']}; the paper ran 100000)")
    s.add_argument("--stepsize", type=float, default=d["stepsize"],
                   help=f"its step (default {d['stepsize']:g}, the paper's)")
    s.add_argument("--method", default=d["method"], help=_method_help())
    s.add_argument("--max-iterations", type=int, default=d["max_iterations"], metavar="N",
                   help=f"iteration cap per solve (default {d['max_iterations']})")
    s.add_argument("--gtol", type=float, default=d["gtol"],
                   help=f"converged when the projected force is below GTOL times its scale (default {d['gtol']:g})")
    s.add_argument("--etol", type=float, default=d["etol"],
                   help=f"also stop (not converged) when an iteration changes the energy by less than this "
                        f"relative amount (default {d['etol']:g}: never)")
    s.add_argument("--ctol", type=float, default=d["ctol"], help=f"constraint tolerance (default {d['ctol']:g})")
    o = p.add_argument_group("output")
    o.add_argument("--seed", type=int, default=d["seed"],
                   help=f"seed of the bead placement and the mesh (default {d['seed']})")
    o.add_argument("--out", default=out_default, metavar="DIR", help=f"output directory (default {out_default})")
    o.add_argument("--quiet", action="store_true", help="no progress bars")


def _bead_options(p, with_count=True):
    d = _defaults()
    if with_count:
        p.add_argument("--beads", type=int, default=d["beads"], metavar="N",
                       help=f"number of beads N_b (default {d['beads']})")
    p.add_argument("--bead-radius", type=float, default=d["bead_radius"], metavar="R_B",
                   help=f"bead radius R_b (default {d['bead_radius']:g})")
    p.add_argument("--image-resolution", type=int, default=d["image_resolution"], metavar="N",
                   help=f"voxels across the simulated image (default {d['image_resolution']})")


def build_parser():
    """The argument parser of ``hydrogel`` (one subparser per subcommand)."""
    from .study.parameters import DEFAULT_BEAD_COUNTS

    parser = argparse.ArgumentParser(prog="hydrogel", description="Hydrogel swelling under confinement "
                                     "(the paper's confined-bead study).")
    sub = parser.add_subparsers(dest="command", required=True, metavar="{confine,free,sweep,converge,run}")
    confine = sub.add_parser("confine", help="unconfined and confined equilibria, analysis and figures")
    _bead_options(confine)
    _gel_options(confine, "results")
    free = sub.add_parser("free", help="the unconfined equilibrium alone")
    _gel_options(free, "results/free")
    sweep = sub.add_parser("sweep", help="swelling suppression c vs N_b (Fig. 3G), in parallel")
    counts = ",".join(str(n) for n in DEFAULT_BEAD_COUNTS)
    sweep.add_argument("--bead-counts", default=counts, metavar="LIST",
                       help=f"comma-separated N_b values (default {counts})")
    sweep.add_argument("--jobs", type=int, default=None, metavar="N", help="worker processes (default: all cores)")
    _bead_options(sweep, with_count=False)
    _gel_options(sweep, "results/sweep")
    converge = sub.add_parser("converge", help="c on nested meshes (each level halves every edge), extrapolated")
    converge.add_argument("--levels", type=int, default=3, metavar="N",
                          help="mesh levels: the base and N-1 refinements (default 3; 3 give a Richardson limit)")
    _bead_options(converge)
    _gel_options(converge, "results/converge")
    run = sub.add_parser("run", help="run a scene file (TOML)")
    run.add_argument("scene", metavar="SCENE.toml")
    run.add_argument("--out", default=None, metavar="DIR", help="output directory (default: the scene's, else results/<scene name>)")
    run.add_argument("--quiet", action="store_true", help="no progress bars")
    return parser


def parameters_from_args(args):
    """The :class:`ConfinementParameters` of the options (each option that names a parameter
    sets it; the others keep their defaults)."""
    from .study import ConfinementParameters

    given = vars(args)
    values = {k: given[k] for k in ConfinementParameters.defaults() if k in given}
    if given.get("quality"):
        return ConfinementParameters.preset(given["quality"], **values)
    # mesh options left out keep the parameters' defaults
    return ConfinementParameters(**{k: v for k, v in values.items() if v is not None or k == "surface_mesh_size"})


def _bead_counts(text):
    try:
        counts = [int(t) for t in text.split(",") if t.strip()]
    except ValueError:
        raise ShapeOptError(f"--bead-counts must be comma-separated integers, got {text!r}") from None
    if not counts or min(counts) < 1:
        raise ShapeOptError(f"--bead-counts needs integers >= 1, got {text!r}")
    return counts


def _advice(stages, network):
    """What to try, for the stages that did not converge (one line each)."""
    lines = []
    for name, st in stages.items():
        if st.converged:
            continue
        if network == "isotropic":
            hint = ("the volume-only energy (--network isotropic) is held in shear only by volumetric locking "
                    "(5 isochoric zero modes), so its confined solve has no isolated minimum and does not converge; "
                    "use the default network, or --protocol paper "
                    "for the paper's fixed-step protocol")
        elif st.criterion == "maxiter":
            hint = "raise --max-iterations"
        elif st.criterion == "etol":
            hint = "the energy stopped changing first: set --etol 0 to run to the force test"
        else:
            hint = "every trial step was refused: refine the mesh (--mesh-size, --surface-mesh-size) or try another --method"
        lines.append(f"warning: the {name} solve did not converge ({st.criterion}; force {st.relative_force:.1e} of "
                     f"its scale): {hint}")
    return lines


def main(argv=None):
    """Entry point of ``hydrogel``; returns the exit status (:data:`EXIT_CODES`)."""
    from .analysis import GeometryError

    args = build_parser().parse_args(argv)
    progress = not args.quiet
    network = getattr(args, "network", None)
    try:
        if args.command == "confine":
            from .study import run_confinement

            result = run_confinement(parameters_from_args(args), out_dir=args.out, progress=progress)
            print(result.table())
            print(f"wrote {len(result.files)} files to {args.out}")
            stages = result.stages
        elif args.command == "free":
            from .study import run_free

            result = run_free(parameters_from_args(args), out_dir=args.out, progress=progress)
            print(result.table())
            print(f"wrote {len(result.files)} files to {args.out}")
            stages = {"free": result.stage}
        elif args.command == "sweep":
            from .study import run_sweep

            result = run_sweep(_bead_counts(args.bead_counts), parameters_from_args(args), jobs=args.jobs, out_dir=args.out,
                               progress=progress)
            print(result.table())
            print(f"wrote {len(result.files)} files to {args.out}")
            failed = [r for r in result.rows if r["criterion"] == "geometry"]
            for r in failed:
                print(f"hydrogel sweep: N_b = {r['beads']}: the solved state fails its geometric checks: {r['error']}",
                      file=sys.stderr)
            if failed:
                return 4
            stages = {f"N_b = {r['beads']} confined": SimpleNamespace(**r) for r in result.rows}
        elif args.command == "converge":
            from .study.convergence import run_convergence

            result = run_convergence(parameters_from_args(args), levels=args.levels, progress=progress)
            print(result.table())
            path = result.write_csv(args.out)
            print(f"wrote {path}")
            stages = {f"level {row['refinements']} confined": r.stages["confined"]
                      for row, r in zip(result.levels, result.results)}
        else:
            from .scene import load_scene, run_scene

            scene = load_scene(args.scene)
            result = run_scene(scene, out_dir=args.out, progress=progress)
            print(result.table())
            print(f"wrote {len(result.files)} files to {result.out_dir}")
            stages = result.stages
            network = result.built.get("network")
    except GeometryError as err:
        print(f"hydrogel {args.command}: the solved state fails its geometric checks: {err}", file=sys.stderr)
        return 4
    except ShapeOptError as err:
        print(f"hydrogel {args.command}: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"hydrogel {args.command}: interrupted", file=sys.stderr)
        return 130
    if getattr(args, "protocol", None) == "paper":
        # asked for a fixed number of steps, and labelled so everywhere: not a failure
        print("note: the paper's fixed-step protocol: the states are not equilibria", file=sys.stderr)
        return 0
    advice = _advice(stages, network)
    for line in advice:
        print(line, file=sys.stderr)
    return 3 if advice else 0


if __name__ == "__main__":
    sys.exit(main())
