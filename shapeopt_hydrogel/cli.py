"""The ``hydrogel`` command: the paper's confined-bead study from the terminal.

Subcommands::

    hydrogel confine [options]     the unconfined and confined equilibria, analysis, figures
    hydrogel free [options]        the unconfined equilibrium alone
    hydrogel sweep [options]       swelling suppression c over a grid of cases (Fig. 3G), on dask
    hydrogel converge [options]    c on nested meshes, Richardson-extrapolated
    hydrogel kinetics [options]    the gel swelling in time among its beads and freely
    hydrogel run SCENE.toml        a declarative scene (see docs/study.md)

Every run prints a table at the end; progress bars go to stderr (``--quiet`` turns them off).
``confine``, ``free`` and ``run`` write what ``--outputs`` names (default: everything they can
write; a scene: its ``[output] write`` list), and compute only the analyses those outputs need.

Starting is cheap: this module imports argparse-level things alone, the parser is built from
the light :mod:`~.study.parameters` and :mod:`~.study.output_kinds`, and the options are
checked before the solvers (numpy, scipy) load, so ``--help``, ``--version`` and a bad
option's error take a fraction of a second (``benchmarks/bench_startup.py``).

Exit status (:data:`EXIT_CODES`): 0 when every solve converged and every state passed its
geometric checks; 3 when a solve stopped before converging (the results are written and
marked NOT CONVERGED; for ``kinetics``: a flow step failed even retried smaller); 4 when a solved state fails its geometric checks (a bead inside the
gel, a face through an obstacle: no result is written, only the free equilibrium and the
refused state for inspection); 2 for bad input; 130 when interrupted.
"""

import argparse
import sys
from pathlib import Path

from shapeopt.errors import ParameterError, ShapeOptError

__all__ = ["main", "build_parser", "parameters_from_args", "EXIT_CODES"]

#: what each exit status of ``hydrogel`` means
EXIT_CODES = {
    0: "every solve converged and every state passed its geometric checks",
    2: "bad input (the message names it)",
    3: "a solve stopped before converging: results written, marked NOT CONVERGED",
    4: "a solved state failed its geometric checks: no result written (the refused state is kept for inspection)",
    5: "a sweep's case raised an error: recorded as failed (--retry-failed runs it again)",
    130: "interrupted",
}


def _defaults():
    from .study.parameters import ConfinementParameters

    return ConfinementParameters.defaults()


def _method_help():
    from .study.parameters import method_names

    names = method_names()  # the static list: the optimizers stay unloaded
    default = _defaults()["method"]
    listed = ", ".join(f"{n} (default)" if n == default else n for n in names)
    return f"optimizer: {listed}, or several joined by '+'"


def _gel_options(p, out_default, beads=True, paper_protocol=True):
    """The gel's, the solver's and the output's options (``beads``: the gel is confined by
    beads, so its mesh options include the patches facing them); returns the argument groups
    by title, for a subcommand to add its own options to."""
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
    g.add_argument("--charge-fraction", type=float, default=d["charge_fraction"], metavar="F",
                   help="fixed charges per monomer of an ionic gel, with the ideal Donnan term (default 0: neutral)")
    g.add_argument("--salt", type=float, default=d["salt"], metavar="C_S",
                   help="salt concentration of the bath per lattice site, for an ionic gel (default 0)")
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
                   help="edge length on the ball's surface (default min(H, 0.18 R)"
                        + (", finer where beads need it: two swollen edges per bead radius)" if beads else
                           ", and the confined study's surface edge: the same mesh as hydrogel confine's)"))
    if beads:
        g.add_argument("--contact-mesh-size", type=float, default=d["contact_mesh_size"], metavar="H",
                       help="grade the ball: this edge length on the surface patches facing the beads, coarser "
                            "elsewhere (default: an ungraded ball)")
        g.add_argument("--contact-patch-radius", type=float, default=d["contact_patch_radius"], metavar="R",
                       help="radius of those patches on the initial ball (default R_b / r_sw^(1/3))")
    s = p.add_argument_group("solver")
    if paper_protocol:
        s.add_argument("--protocol", choices=PROTOCOLS, default=d["protocol"],
                       help="equilibrium: solved to the force test (default); paper: the paper's fixed-step protocol "
                            "(volume-only energy, --steps steps of relax at --stepsize, free gel after the same "
                            "steps), labelled as not an equilibrium")
        s.add_argument("--steps", type=int, default=d["steps"], metavar="N",
                       help=f"fixed steps of the paper's protocol (default {d['steps']}; the paper ran 100000)")
        s.add_argument("--stepsize", type=float, default=d["stepsize"],
                       help=f"its step (default {d['stepsize']:g}, the paper's)")
    else:  # a command without the paper's fixed steps (the kinetics: a flow in time) keeps their defaults
        p.set_defaults(protocol=d["protocol"], steps=d["steps"], stepsize=d["stepsize"])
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
                   help=f"seed of {'the bead placement and ' if beads else ''}the mesh (default {d['seed']})")
    o.add_argument("--out", default=out_default, metavar="DIR", help=f"output directory (default {out_default})")
    o.add_argument("--quiet", action="store_true", help="no progress bars")
    return {"gel": g, "solver": s, "output": o}


def _outputs_option(group, allowed, default):
    """``--outputs LIST``: which of ``allowed`` (output names) the run computes and writes;
    ``default`` when not given (the names are checked by :func:`_chosen_outputs`)."""
    from .study.output_kinds import OUTPUT_KINDS

    listed = "; ".join(f"{name}: {OUTPUT_KINDS[name].files}" for name in allowed)
    shown = "all" if tuple(default) == tuple(allowed) else ",".join(default)
    group.add_argument("--outputs", default=None, metavar="LIST",
                       help=f"what to compute and write, comma-separated (default {shown}): {listed}. Only the "
                            "analyses they need run: --outputs summary renders nothing")


def _chosen_outputs(args, allowed, default):
    """The output names of ``args.outputs`` (``default`` without the option), checked."""
    from .study.output_kinds import select_outputs

    return tuple(default) if args.outputs is None else select_outputs(args.outputs, allowed)


def _bead_options(p, with_count=True, with_error_estimate=True, with_image=True, with_continuation=True):
    """The beads' options (``with_image``: the run can write the simulated image; ``"record"``:
    it writes none, but the resolution is part of its records' names, as a sweep's are;
    ``with_continuation``: the confined solve starts from the reference, so a large swelling
    ratio may be reached by continuation)."""
    from .study.parameters import CONTACTS, CONTINUATIONS, ERROR_ESTIMATES

    d = _defaults()
    if with_count:
        p.add_argument("--beads", type=int, default=d["beads"], metavar="N",
                       help=f"number of beads N_b (default {d['beads']})")
    p.add_argument("--bead-radius", type=float, default=d["bead_radius"], metavar="R_B",
                   help=f"bead radius R_b (default {d['bead_radius']:g})")
    p.add_argument("--bead-stiffness", type=float, default=d["bead_stiffness"], metavar="K",
                   help="tether each bead to its place by K/2 |c - c0|^2 (a finite confinement; the beads move, "
                        "summary.json reports their displacements and pressures); default: fixed beads")
    p.add_argument("--contact", choices=CONTACTS, default=d["contact"],
                   help="how the beads hold the gel: 'surface' (default: its whole boundary surface, faces and edges "
                        "too, no part of the gel inside a bead) or 'vertices' (its boundary vertices, faces dip into a "
                        "bead by their chord error: the paper's model, the default of --protocol paper; faster)")
    p.add_argument("--self-contact", action="store_true", default=d["self_contact"],
                   help="keep the gel's surface from passing through itself in the confined solve (a barrier within "
                        "a hundredth of an edge, every step's collision checked) and check the answer for "
                        "self-intersection; default off: no case measured brings the surface near itself")
    if with_continuation:
        p.add_argument("--continuation", choices=CONTINUATIONS, default=d["continuation"],
                       help="how the confined solve of a swelling ratio above 3 starts: 'auto' (default: through "
                            "the equilibria of gels swelling less, from 3 in steps of at most 1.5x, each from the one "
                            "before; the table and summary.json report them) or 'off' (straight from the reference "
                            "ball)")
    p.add_argument("--free-rotation", dest="hold_rotation", action="store_false", default=d["hold_rotation"],
                   help="leave the gel's mean rotation against its reference free in the confined solve (the mesh's "
                        "own minimum; default: held at zero, a symmetry of the continuum problem that the mesh "
                        "breaks only weakly: the same c to a few hundredths of a point, far fewer iterations on fine "
                        "meshes)")
    if with_image == "record":
        p.add_argument("--image-resolution", type=int, default=d["image_resolution"], metavar="N",
                       help=f"the cases write no image, but this parameter is part of their records' names: a sweep "
                            f"run with another value resumes no record (default {d['image_resolution']})")
    elif with_image:
        p.add_argument("--image-resolution", type=int, default=d["image_resolution"], metavar="N",
                       help=f"voxels across the simulated image (default {d['image_resolution']})")
    if not with_error_estimate:  # (converge: its levels are each other's estimate, and report c alone)
        return
    p.add_argument("--no-sensitivities", dest="sensitivities", action="store_false", default=d["sensitivities"],
                   help="leave out the derivatives of c with respect to chi, the elastic strength, the swelling ratio, "
                        "the bead radius and each bead's centre (default: reported in summary.json and the table, "
                        "from one adjoint solve per equilibrium)")
    p.add_argument("--error-estimate", choices=ERROR_ESTIMATES, default=d["error_estimate"],
                   help="the error bar of c: 'pair' (default: the case solved again on a mesh twice as coarse, "
                        "its c against this one's giving c_error, about a fifth more time) or 'none' (no estimate)")


def _version():
    from . import __version__

    return __version__


class _VersionAction(argparse.Action):
    """``--version``: argparse's, with the version looked up when asked for (reading the
    distribution's metadata costs more than building the parser)."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS, help=None):
        super().__init__(option_strings, dest=dest, default=default, nargs=0, help=help)

    def __call__(self, parser, namespace, values, option_string=None):
        parser._print_message(f"{parser.prog} (shapeopt) {_version()}\n", sys.stdout)
        parser.exit()


def build_parser():
    """The argument parser of ``hydrogel`` (one subparser per subcommand)."""
    from .study.parameters import DEFAULT_BEAD_COUNTS

    parser = argparse.ArgumentParser(prog="hydrogel", description="Hydrogel swelling under confinement "
                                     "(the paper's confined-bead study).")
    parser.add_argument("--version", action=_VersionAction, help="show program's version number and exit")
    sub = parser.add_subparsers(dest="command", required=True, metavar="{confine,free,sweep,converge,kinetics,run}")
    confine = sub.add_parser("confine", help="unconfined and confined equilibria, analysis and figures")
    from .study.output_kinds import FREE_DEFAULT_OUTPUTS, FREE_OUTPUTS, OUTPUTS

    _bead_options(confine)
    groups = _gel_options(confine, "results/confine")
    _outputs_option(groups["output"], OUTPUTS, OUTPUTS)
    groups["solver"].add_argument(
        "--restarts", type=int, default=_defaults()["restarts"], metavar="N",
        help="check the confined answer: solve again N times from it pushed by a smooth random displacement of a "
             "quarter edge; reports whether each came back to the same equilibrium, and a lower one found becomes "
             "the answer (default 0: no check)")
    _checkpoint_options(confine)
    free = sub.add_parser("free", help="the unconfined equilibrium alone")
    _outputs_option(_gel_options(free, "results/free", beads=False)["output"], FREE_OUTPUTS, FREE_DEFAULT_OUTPUTS)
    sweep = sub.add_parser("sweep", help="swelling suppression c over a grid of cases (Fig. 3G), on dask")
    _sweep_options(sweep, DEFAULT_BEAD_COUNTS)
    _bead_options(sweep, with_count=False, with_image="record")
    _gel_options(sweep, "results/sweep")
    converge = sub.add_parser("converge", help="c on nested meshes (each level halves every edge), extrapolated")
    converge.add_argument("--levels", type=int, default=3, metavar="N",
                          help="mesh levels: the base and N-1 refinements (default 3; 3 give a Richardson limit)")
    _bead_options(converge, with_error_estimate=False, with_image=False)
    _gel_options(converge, "results/converge")
    kinetics = sub.add_parser("kinetics", help="the gel swelling in time from its reference state, among its beads "
                                               "and freely (gradient flows through the network-solvent friction)")
    _bead_options(kinetics, with_error_estimate=False, with_image=False, with_continuation=False)
    _kinetics_options(kinetics, _gel_options(kinetics, "results/kinetics", paper_protocol=False))
    run = sub.add_parser("run", help="run a scene file (TOML)")
    run.add_argument("scene", metavar="SCENE.toml")
    run.add_argument("--out", default=None, metavar="DIR", help="output directory (default: the scene's, else results/<scene name>)")
    run.add_argument("--quiet", action="store_true", help="no progress bars")
    run.add_argument("--outputs", default=None, metavar="LIST",
                     help=f"what to compute and write instead of the scene's [output] write list, comma-separated "
                          f"names of {', '.join(OUTPUTS)}")
    _checkpoint_options(run)
    return parser


#: the kinetics' defaults, written out for the parser (``shapeopt_hydrogel.study.kinetics``
#: loads numpy; the two are tested equal)
KINETICS_DEFAULTS = {"friction": 1.0, "t_end": 10.0, "dt": 1e-4, "frames": 40, "rtol": 0.2}


def _kinetics_options(p, groups):
    """``hydrogel kinetics``' own options: the friction, the times, the frames, the free gel
    alone, the outputs."""
    from .study.output_kinds import KINETICS_OUTPUTS

    d = KINETICS_DEFAULTS
    k = p.add_argument_group("kinetics (times in units of tau, the free gel's Tanaka-Fillmore time a^2 / (pi^2 D) of "
                             "the linear theory)")
    k.add_argument("--friction", type=float, default=d["friction"], metavar="F",
                   help=f"network-solvent friction per reference volume (default {d['friction']:g}); time scales "
                        "with it, so results in tau do not")
    k.add_argument("--t-end", type=float, default=None, metavar="T",
                   help=f"end of the run in units of tau (default {d['t_end']:g} slowest relaxation times of the "
                        "free gel, near its equilibrium)")
    k.add_argument("--dt", type=float, default=None, metavar="DT",
                   help=f"first time step in units of tau (default {d['dt']:g}; the steps adapt to the error)")
    k.add_argument("--rtol", type=float, default=d["rtol"], metavar="R",
                   help=f"each time step's local error bound, relative to the step's change (default {d['rtol']:g}): "
                        "the speed-accuracy trade of time (docs/kinetics.md measures it)")
    k.add_argument("--frames", type=int, default=d["frames"], metavar="N",
                   help=f"output times of the ParaView series and the animation, spaced geometrically from "
                        f"1e-3 t_end to t_end (default {d['frames']})")
    k.add_argument("--free", action="store_true", help="the unconfined gel alone (no bead columns are written)")
    listed = "; ".join(f"{name}: {files}" for name, files in KINETICS_OUTPUTS.items())
    groups["output"].add_argument("--outputs", default=None, metavar="LIST",
                                  help=f"what to write, comma-separated (default all): {listed}")


def _kinetics_arguments(args):
    """The kinetics options of ``args`` checked before anything heavy loads; raises
    :class:`ParameterError` naming the bad option."""
    from shapeopt.arguments import positive

    for option, value in (("--friction", args.friction), ("--t-end", args.t_end), ("--dt", args.dt),
                          ("--rtol", args.rtol)):
        if value is not None:
            positive(option, value)
    if args.dt is not None and args.t_end is not None and args.dt >= args.t_end:
        raise ParameterError(f"--dt ({args.dt:g} tau) must be shorter than --t-end ({args.t_end:g} tau)")
    if args.frames < 1:
        raise ParameterError(f"--frames must be at least 1, got {args.frames}")
    if args.charge_fraction:
        raise ParameterError("--charge-fraction: the kinetics measures time in the linear theory's tau, which is for a "
                             "neutral gel; leave --charge-fraction at 0")


def kinetics_command(args, params, outputs, progress=True):
    """``hydrogel kinetics``: run the flows, write the files, print the table; returns the exit
    status (0; 3 when a flow step failed even retried smaller, or did not converge)."""
    from shapeopt.optimize.flow import FlowError

    from .study.kinetics import run_kinetics

    try:
        result = run_kinetics(params, out_dir=args.out, free_only=args.free, friction=args.friction,
                              t_end=args.t_end, dt=args.dt, frames=args.frames, progress=progress, outputs=outputs,
                              rtol=args.rtol)
    except FlowError as err:
        print(f"hydrogel kinetics: the free flow failed, nothing written: {err}", file=sys.stderr)
        return 3
    print(result.table())
    print(f"wrote {len(result.files)} files to {args.out}")
    print(result.answer())
    failed = [s for s in result.flows if not s.converged]
    for s in failed:
        print(f"warning: the {s.name} flow did not finish: {s.message} (the series stops there; every retry is in "
              f"the retries column): try a smaller --dt, or raise --max-iterations", file=sys.stderr)
    return 3 if failed else 0


def _sweep_options(p, default_counts):
    counts = f"{default_counts[0]}:{default_counts[-1]}:{default_counts[1] - default_counts[0]}"
    g = p.add_argument_group("grid (each LIST is comma-separated values or a range start:stop:step, both ends "
                             "included; the cases are every combination)")
    g.add_argument("--bead-counts", default=None, metavar="LIST", help=f"N_b values (default {counts})")
    g.add_argument("--bead-radii", default=None, metavar="LIST", help="R_b values (default: --bead-radius)")
    g.add_argument("--swelling-ratios", default=None, metavar="LIST", help="r_sw values (default: --swelling-ratio)")
    g.add_argument("--mesh-sizes", default=None, metavar="LIST", help="h values (default: --mesh-size)")
    g.add_argument("--seeds", default=None, metavar="LIST", help="seeds of the beads and the mesh (default: --seed)")
    g.add_argument("--networks", default=None, metavar="LIST", help="networks (default: --network)")
    g.add_argument("--bead-stiffnesses", default=None, metavar="LIST",
                   help="tether stiffnesses K of the beads (c against K; default: --bead-stiffness)")
    g.add_argument("--scene", default=None, metavar="SCENE.toml",
                   help="sweep a scene file instead, over the keys given by --grid")
    g.add_argument("--grid", action="append", default=[], metavar="KEY=LIST",
                   help="with --scene: a scene key and its values, e.g. --grid beads.count=5,10 (repeatable)")
    x = p.add_argument_group("execution")
    x.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run the cases on the dask cluster of this scheduler (e.g. tcp://host:8786); default: a "
                        "local cluster of --jobs worker processes")
    x.add_argument("--jobs", type=int, default=None, metavar="N",
                   help="local worker processes (default: all cores; 1: in this process)")
    x.add_argument("--retry-failed", action="store_true",
                   help="run the cases recorded as failed again (finished cases are always skipped)")


def _checkpoint_options(p):
    c = p.add_argument_group("checkpoints")
    c.add_argument("--checkpoint-every", default=None, metavar="N|Ss",
                   help="save the solve every N iterations (or every S seconds: 30s) beside the output directory "
                        "(.DIR.checkpoint.npz, removed when the run completes)")
    c.add_argument("--resume", action="store_true",
                   help="continue from the checkpoint an interrupted run of the same options left (a run without "
                        "one starts afresh)")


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


#: why a confined solve of the volume-only energy fails, whatever the mesh: the model's premise
ISOTROPIC_PREMISE = ("the volume-only energy (--network isotropic) is held in shear only by volumetric locking "
                     "(5 isochoric zero modes, docs/study.md), so its confined solve has no isolated minimum and "
                     "{outcome}; use the default network, or --protocol paper for the paper's fixed-step protocol")


def _advice(stages, network):
    """What to try, for the stages that did not converge (one line each)."""
    lines = []
    for name, st in stages.items():
        if st.converged:
            continue
        if network == "isotropic":
            hint = ISOTROPIC_PREMISE.format(outcome="does not converge")
        elif st.criterion == "maxiter":
            hint = "raise --max-iterations"
        elif st.criterion == "etol":
            hint = "the energy stopped changing first: set --etol 0 to run to the force test"
        else:
            hint = "every trial step was refused: refine the mesh (--mesh-size, --surface-mesh-size) or try another --method"
        lines.append(f"warning: the {name} solve did not converge ({st.criterion}; force {st.relative_force:.1e} of "
                     f"its scale): {hint}")
    return lines


def _say_resumed(checkpoint):
    if checkpoint is not None:
        print(f"resumed from the checkpoint of the {checkpoint.stage} stage at iteration {checkpoint.iteration} "
              f"({checkpoint.meta.get('phase', 'stage finished')})", file=sys.stderr)


def _grid_option(items):
    """``--grid KEY=VALUES`` options as ``{key: values text}``."""
    grid = {}
    for item in items or []:
        key, sep, values = item.partition("=")
        if not sep or not key.strip() or not values.strip():
            raise ParameterError(f"--grid takes KEY=VALUES (e.g. --grid beads.count=5,10,20), got {item!r}")
        grid[key.strip()] = values.strip()
    return grid


def sweep_command(args, base_parameters, progress=True):
    """``hydrogel sweep``: build the grid from the options, run it, print the table; returns
    the exit status (0; 3 when a case did not converge; 4 when one failed its geometric
    checks; 5 when one raised an error)."""
    from .study.grid import SWEEP_AXES, grid_cases
    from .study.parameters import DEFAULT_BEAD_COUNTS
    from .study.records import check_sweep_directory
    from .study.sweep import sweep

    check_sweep_directory(args.out)  # before any work: a bad --out fails now
    axes_given = {name: getattr(args, dest) for name, dest in _AXIS_DESTS.items() if getattr(args, dest) is not None}
    if args.scene is not None:
        from .scene import load_scene, scene_cases

        if axes_given:
            options = ", ".join(SWEEP_AXES[n][0] for n in axes_given)
            raise ParameterError(f"--scene sweeps over the scene's keys (--grid KEY=VALUES); {options} do not apply: "
                                 f"give them as --grid keys (e.g. --grid beads.count=5,10)")
        cases = scene_cases(load_scene(args.scene), _grid_option(args.grid))
        parameters, axes = None, list(_grid_option(args.grid))
    else:
        if args.grid:
            raise ParameterError("--grid sets keys of a scene file: give the scene with --scene, or use the sweep "
                                 "options (--bead-counts, --bead-radii, --swelling-ratios, --mesh-sizes, --seeds, "
                                 "--networks, --bead-stiffnesses)")
        axes_given.setdefault("beads", list(DEFAULT_BEAD_COUNTS))
        axes_given = {name: axes_given[name] for name in SWEEP_AXES if name in axes_given}
        cases = grid_cases(base_parameters, quality=getattr(args, "quality", None), **axes_given)
        parameters, axes = base_parameters, list(axes_given)
    result = sweep(cases, args.out, parameters=parameters, axes=axes, scheduler=args.scheduler, jobs=args.jobs,
                   retry_failed=args.retry_failed, progress=progress)
    print(result.table())
    print(f"{len(result.cases)} cases: {result.ran} run now, {result.skipped} finished before; "
          f"records in {Path(args.out) / 'records'}; wrote {len(result.files)} files to {args.out}")
    failed = result.failed
    for r in failed:
        name = ", ".join(f"{k} = {r[k]}" for k in axes)
        print(f"hydrogel sweep: {name}: failed ({r['criterion']}): {r['error']}", file=sys.stderr)
    if failed:
        print("hydrogel sweep: failed cases are recorded and skipped when the sweep runs again; "
              "--retry-failed runs them again", file=sys.stderr)
        return 4 if any(r["criterion"] == "geometry" for r in failed) else 5
    unconverged = [r for r in result.rows if not r["converged"]]
    for r in unconverged:
        name = ", ".join(f"{k} = {r[k]}" for k in axes)
        print(f"warning: {name}: the confined solve did not converge ({r['criterion']}; force "
              f"{r['relative_force']:.1e} of its scale): raise --max-iterations, or refine the mesh", file=sys.stderr)
    if getattr(args, "protocol", None) == "paper":
        return 0
    return 3 if unconverged else 0


#: option destinations of the sweep's axes (``hydrogel sweep``)
_AXIS_DESTS = {"beads": "bead_counts", "bead_radius": "bead_radii", "swelling_ratio": "swelling_ratios",
               "mesh_size": "mesh_sizes", "seed": "seeds", "network": "networks",
               "bead_stiffness": "bead_stiffnesses"}


def _start_run():
    """Set up this process for a run, once its options are checked (the optimizers load here,
    not before: a bad option fails without them)."""
    from shapeopt.optimize import retain_freed_memory

    retain_freed_memory()  # this process is the run: large temporaries reuse their pages


def _scene_with_outputs(scene, text):
    """``scene`` writing the outputs named by ``text`` (``run --outputs``) instead of its
    ``[output] write`` list, checked as that list is."""
    import copy
    from dataclasses import replace

    from .study.output_kinds import select_outputs

    names = select_outputs(text)
    if "contact" in names and "beads" not in scene.data:
        raise ParameterError("--outputs: the contact output needs beads, and the scene has no [beads]")
    data = copy.deepcopy(scene.data)
    data.setdefault("output", {})["write"] = list(names)
    return replace(scene, data=data)


def _geometry_error(err):
    """Whether ``err`` is a :class:`~shapeopt.geometry.check_report.GeometryError`, without
    importing the geometry checks (no such error exists unless their module is loaded)."""
    report = sys.modules.get("shapeopt.geometry.check_report")
    return report is not None and isinstance(err, report.GeometryError)


def main(argv=None):
    """Entry point of ``hydrogel``; returns the exit status (:data:`EXIT_CODES`).

    The options are checked (parameters, output names, the output directory, a scene file)
    before the solvers load, so that bad input fails at once."""
    args = build_parser().parse_args(argv)
    progress = not args.quiet
    network = getattr(args, "network", None)
    try:
        if args.command not in ("run", "sweep"):  # a sweep's directory accumulates records: it checks its own
            from .study.output_dir import check_output_directory

            check_output_directory(args.out)  # before any work: a bad --out fails now, not after the solve
        if args.command == "confine":
            from .study.output_kinds import OUTPUTS

            params, outputs = parameters_from_args(args), _chosen_outputs(args, OUTPUTS, OUTPUTS)
            _start_run()
            from .study.protocol import run_confinement

            result = run_confinement(params, out_dir=args.out, progress=progress, outputs=outputs,
                                     checkpoint_every=args.checkpoint_every, resume=args.resume)
            _say_resumed(result.resumed)
            print(result.table())
            print(f"wrote {len(result.files)} files to {args.out}")
            print(result.answer())
            stages = result.stages
        elif args.command == "free":
            from .study.output_kinds import FREE_DEFAULT_OUTPUTS, FREE_OUTPUTS

            params, outputs = parameters_from_args(args), _chosen_outputs(args, FREE_OUTPUTS, FREE_DEFAULT_OUTPUTS)
            _start_run()
            from .study.protocol import run_free

            result = run_free(params, out_dir=args.out, progress=progress, outputs=outputs)
            print(result.table())
            print(f"wrote {len(result.files)} files to {args.out}")
            stages = {"free": result.stage}
        elif args.command == "sweep":
            params = parameters_from_args(args)
            _start_run()
            return sweep_command(args, params, progress)
        elif args.command == "kinetics":
            from .study.output_kinds import KINETICS_OUTPUTS, select_outputs

            _kinetics_arguments(args)
            params = parameters_from_args(args)
            outputs = tuple(KINETICS_OUTPUTS) if args.outputs is None else select_outputs(args.outputs,
                                                                                           tuple(KINETICS_OUTPUTS))
            _start_run()
            return kinetics_command(args, params, outputs, progress)
        elif args.command == "converge":
            params = parameters_from_args(args)
            _start_run()
            from .study.convergence import run_convergence

            result = run_convergence(params, levels=args.levels, progress=progress, outputs=())  # c alone
            print(result.table())
            path = result.write_csv(args.out)
            print(f"wrote {path}")
            stages = {f"level {row['refinements']} confined": r.stages["confined"]
                      for row, r in zip(result.levels, result.results)}
        else:
            from .scene.schema import load_scene
            from .study.output_dir import check_output_directory

            scene = load_scene(args.scene)
            if args.outputs is not None:
                scene = _scene_with_outputs(scene, args.outputs)
            _start_run()
            from .scene.run import output_directory, run_scene

            check_output_directory(output_directory(scene, args.out), "--out" if args.out else "output.dir")
            result = run_scene(scene, out_dir=args.out, progress=progress, checkpoint_every=args.checkpoint_every,
                               resume=args.resume)
            _say_resumed(result.resumed)
            print(result.table())
            print(f"wrote {len(result.files)} files to {result.out_dir}")
            print(result.answer())
            stages = result.stages
            network = result.built.get("network")
    except ShapeOptError as err:
        if not _geometry_error(err):
            print(f"hydrogel {args.command}: error: {err}", file=sys.stderr)
            return 2
        from .study.pipeline import REFUSED_FILES

        print(f"hydrogel {args.command}: the solved state fails its geometric checks: {err}", file=sys.stderr)
        if getattr(args, "network", None) == "isotropic":
            # refining does not help: the premise fails (the mesh distorts without resistance)
            outcome = "its mesh distorts without resistance until faces stretch past the beads"
            print(f"hydrogel {args.command}: {ISOTROPIC_PREMISE.format(outcome=outcome)}", file=sys.stderr)
        kept = getattr(err, "kept", None)
        if kept is not None:
            print(f"hydrogel {args.command}: the free equilibrium and the refused state (for inspection, not a "
                  f"result) are in {kept}: {', '.join(REFUSED_FILES)}", file=sys.stderr)
        return 4
    except KeyboardInterrupt:
        print(f"hydrogel {args.command}: interrupted", file=sys.stderr)
        return 130
    except OSError as err:  # the disk filled up, a directory vanished...: the output is left as it was
        print(f"hydrogel {args.command}: error: cannot write the results: {err}", file=sys.stderr)
        return 2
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
