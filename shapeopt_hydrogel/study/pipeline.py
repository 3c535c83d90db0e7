"""The one pipeline every run goes through: a :class:`Case` (what to solve and what to
write) run as the stages free -> confined -> analysis -> sensitivities (the derivatives of
``c``, :mod:`~.sensitivities`) -> mesh error (the case's partner on a coarser mesh,
:mod:`~.mesh_error`) -> outputs, checkpointed and resumed when asked
(:class:`~.checkpoint.CheckpointOptions`).

:func:`~shapeopt_hydrogel.study.run_confinement`, :func:`~shapeopt_hydrogel.study.run_free`,
the cases of :func:`~shapeopt_hydrogel.study.sweep.sweep` and the run of a scene file
differ only in how they build their case and which result they make of it.
"""

import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ..analysis import GeometryError, untouched_obstacles
from ..progress import StageProgress
from .analyze import Analysis, analyze
from .continuation import continue_in_swelling
from .output_dir import check_output_directory, staged_directory
from .outputs import OUTPUTS, write_outputs, write_summary
from .mesh_error import estimate, no_estimate
from .record import RunRecord, swelling_suppression
from .parameters import DEFAULT_CONTACT
from .sensitivities import Sensitivities
from .solver import SolverSettings, confine

__all__ = ["Case", "CaseRun", "run_case"]


@dataclass
class Case:
    """One run, described.

    Attributes
    ----------
    reference : shapeopt.Mesh
        The initial (reference) gel; every stage starts from it.
    gel : Hydrogel
        The gel's functional.
    energies : list of (functional, prefactor)
        Energies besides the gel (the network's shear stiffness, surface tension...), in
        every stage.
    obstacles : list
        Level-set potentials, each a one-sided constraint on the boundary vertices of the
        confined stage.
    bead_centers : ndarray (N_b, 3), optional
    bead_radius : float, optional
        The beads, for the analyses and figures that need them.
    solver : SolverSettings
    outputs : tuple of str
        Names in :data:`~.outputs.OUTPUTS`: what is written, and so what is analysed.
    free : bool
        Solve the free (unconfined) equilibrium.
    confined : bool
        Solve the confined equilibrium (``False``: the free state alone).
    free_state : (Mesh, StageResult), optional
        A free equilibrium solved before for this reference and gel: the free stage uses it.
    free_geometry : GeometryReport, optional
        The geometric check that ``free_state`` passed when it was solved (reported again;
        without it the free state is checked again).
    confined_start : ndarray (nv, 3), optional
        Vertex positions the confined solve starts from (default: the reference), e.g. a
        coarser mesh's answer carried to this one (nested iteration).
    hold_rotation : bool
        Hold the gel's mean rotation against ``reference`` at zero in the confined solve and
        its restarts (:class:`shapeopt.constraints.MeanRotation`: for a reference whose
        rotations the energy does not see, a ball).  Default False.
    contact : str
        How the obstacles hold the gel: ``"surface"`` (default: its whole boundary surface,
        :class:`shapeopt.constraints.SurfaceContact`) or ``"vertices"`` (each obstacle's
        one-sided rows on its boundary vertices, the paper's model).
    self_contact : bool
        Keep the gel's surface from itself in the confined solves
        (:class:`shapeopt.constraints.SelfContact`) and check their states for
        self-intersection.
    continuation : SwellingPath, optional
        The swelling ratios solved before the confined answer, each from the one before
        (:mod:`~.continuation`; None: none); skipped when the confined solve has a
        ``confined_start``.
    restarts : int
        Restart the confined solve this many times from its answer pushed by a smooth random
        displacement (:mod:`~.restarts`), and keep the lowest equilibrium found (0: none).
    restart_amplitude : float
        The largest displacement of a push (a length; :data:`~.restarts.RESTART_AMPLITUDE`
        edge lengths for the study).
    restart_seed : int
        Seed of the pushes.
    image_resolution : int
        Voxels across the simulated image.
    coarse : callable, optional
        ``coarse()`` -> the same case on the partner mesh (:mod:`~.mesh_error`), whose ``c``
        against this one's estimates the discretization error; None: no estimate.
    coarse_method : str
        What the pair is: ``"nested pair"`` or ``"coarser-mesh pair"``.
    coarse_edge_length : float, optional
        The partner's nominal edge length.
    no_estimate_reason : str, optional
        Why a case that would estimate its error has no partner (reported in its place).
    sensitivities : bool
        Compute the derivatives of ``c`` with respect to the model's parameters after the
        analysis (:mod:`~.sensitivities`; where the case does not support them, the reason
        is reported in their place).
    gel_at : callable, optional
        ``gel_at(**changes)`` -> ``(gel, energies)`` rebuilt with parameters changed (the
        sensitivities of the gel's parameters); None: the gel cannot be rebuilt.
    gel_parameters : dict
        The values of the parameters ``gel_at`` changes
        (:data:`~.sensitivities.GEL_PARAMETERS`).
    label : str, optional
        What the figures' titles call the run.
    note : str, optional
        What the run is, when it is not an equilibrium (the paper's fixed-step protocol):
        stamped on every figure, in the table and the summary.
    """

    reference: object
    gel: object
    energies: list = field(default_factory=list)
    obstacles: list = field(default_factory=list)
    bead_centers: object | None = None
    bead_radius: float | None = None
    solver: SolverSettings = field(default_factory=SolverSettings)
    outputs: tuple = OUTPUTS
    free: bool = True
    confined: bool = True
    free_state: tuple | None = None
    free_geometry: object | None = None
    confined_start: object | None = None
    hold_rotation: bool = False
    contact: str = DEFAULT_CONTACT
    continuation: object | None = None
    self_contact: bool = False
    restarts: int = 0
    restart_amplitude: float = 0.0
    restart_seed: int = 0
    image_resolution: int = 128
    coarse: object | None = None
    coarse_method: str = "coarser-mesh pair"
    coarse_edge_length: float | None = None
    no_estimate_reason: str | None = None
    sensitivities: bool = False
    gel_at: object | None = None
    gel_parameters: dict = field(default_factory=dict)
    label: str | None = None
    note: str | None = None


@dataclass
class CaseRun:
    """What the pipeline computed for a :class:`Case` (the states that were not asked for
    are ``None``): ``geometry`` holds the passing
    :class:`~shapeopt_hydrogel.analysis.GeometryReport` of each solved state, ``untouched``
    the obstacles the confined gel never touches, ``restarts`` the
    :class:`~.restarts.RestartCheck` of the confined answer (None without restarts),
    ``continuation`` the :class:`~.continuation.SwellingContinuation` that led to it (None
    without), ``resumed`` the :class:`~.checkpoint.Checkpoint` the run resumed from (None: started
    afresh), ``mesh_error`` the :class:`~.mesh_error.MeshError` of its ``c`` (None: the case
    has no partner mesh), ``sensitivities`` the :class:`~.sensitivities.Sensitivities` of its
    ``c``, or the reason it has none (a str; None: not asked for)."""

    case: Case
    free: object
    confined: object
    stages: dict
    analysis: Analysis
    V_i: float
    V_free: float
    V_conf: float
    timings: dict
    files: list = field(default_factory=list)
    geometry: dict = field(default_factory=dict)
    untouched: list = field(default_factory=list)
    bead_centers: object | None = None
    beads: dict = field(default_factory=dict)
    restarts: object | None = None
    continuation: object | None = None
    resumed: object | None = None
    mesh_error: object | None = None
    sensitivities: object | None = None

    def record(self):
        """The run as data: its :class:`~.record.RunRecord`."""
        return RunRecord.of_run(self)


def _mesh_error(case, c, sensitivities=None):
    """The :class:`~.mesh_error.MeshError` of ``c``: ``case``'s partner solved by this
    pipeline, quietly and without outputs.  With the run's ``sensitivities`` (a
    :class:`~.sensitivities.Sensitivities`) the partner computes its own, which become their
    error bars (:meth:`~.sensitivities.Sensitivities.with_partner`)."""
    def partner():
        coarse = replace(case.coarse(), sensitivities=isinstance(sensitivities, Sensitivities))
        run = run_case(coarse, progress=False)
        converged = all(stage.converged for stage in run.stages.values())
        if isinstance(sensitivities, Sensitivities) and isinstance(run.sensitivities, Sensitivities):
            sensitivities.with_partner(run.sensitivities)
        return run.record().c, int(coarse.reference.count(coarse.reference.dim)), converged

    return estimate(c, partner, case.coarse_method, case.coarse_edge_length)


def _sensitivities(case, free, confined, stages, V_i, V_free, V_conf):
    """The :class:`~.sensitivities.Sensitivities` of the run's ``c``, or why it has none."""
    from .sensitivities import sensitivities, unsupported_reason

    reason = unsupported_reason(case)
    if reason is None and case.note is not None:
        reason = f"the run is not an equilibrium ({case.note})"
    if reason is None and not all(stage.converged for stage in stages.values()):
        reason = "a solve did not converge: the derivatives are an equilibrium's"
    return reason if reason is not None else sensitivities(case, free, confined, V_i, V_free, V_conf)


def solved_bead_centers(case):
    """The bead centres after a solve: where the obstacle of beads is now (tethered beads
    move), else the case's."""
    beads = [o for o in case.obstacles if o.kind == "bead"]
    return beads[0].interior_points()[0] if beads else case.bead_centers


def _displacements(beads):
    return None if not beads else np.asarray(beads["displacements"], dtype=float)


def check_stage(mesh, case, obstacles):
    """The geometric truth of a solved state: no boundary face in an obstacle beyond the chord
    error, no bead or sphere centre inside the gel, no inverted element (against the
    reference).  The obstacles are asked where they are now (tethered beads where the solve
    left them).  Returns the :class:`~shapeopt_hydrogel.analysis.GeometryReport`; raises
    :class:`~shapeopt_hydrogel.analysis.GeometryError` if a check fails: such a state is
    never a result."""
    from ..analysis import check_geometry

    crossed = None
    if case.self_contact and obstacles:
        import shapeopt as so

        crossed = so.constraints.SelfContact(case.reference).intersects(mesh.vertices)
    return check_geometry(mesh, list(obstacles), reference=case.reference, held=case.contact,
                          self_intersecting=crossed).raise_if_failed()


def _held_rows(case):
    """The Jacobians of the equality rows the confined answer balances besides its obstacles:
    the held rotation's, when the case holds it."""
    if not (case.hold_rotation and case.obstacles):
        return []
    import shapeopt as so

    hold = so.constraints.MeanRotation(case.reference.vertices)
    hold.freeze(case.reference)
    return [hold.jacobian]


def _restarted(case, confined, stage, report, solver, progress, checkpointer):
    """The confined answer checked by restarts (:func:`~.restarts.restart_confined`): the
    lowest equilibrium found, its stage and geometric report, and the record."""
    from .restarts import restart_confined

    def solve(start, index):
        return confine(case.reference, case.gel, case.obstacles, name=f"restart {index + 1}", progress=progress,
                       extra_energies=case.energies, start=start, hold_rotation=case.hold_rotation,
                       checkpointer=checkpointer, contact=case.contact, self_contact=case.self_contact,
                       check_geometry=False, **solver)

    mesh, st, lower_report, record = restart_confined(
        confined, stage, solve, case.restarts, case.restart_amplitude, case.restart_seed,
        check=lambda m: check_stage(m, case, case.obstacles))
    return mesh, st, report if lower_report is None else lower_report, record


#: what a run whose confined state fails its geometric check leaves in its output directory
REFUSED_FILES = ("free.vtu", "refused_confined.vtu", "refused.json")


def keep_refused(out_dir, case, free, stages, confined, report):
    """Write what a run refused by its geometric check leaves for inspection into ``out_dir``
    (whole, as every run's directory: :func:`~.output_dir.staged_directory`): the free
    equilibrium (``free.vtu``, a valid answer of its own), the refused confined state
    (``refused_confined.vtu``, labelled as refused, with each vertex's signed distance to
    the nearest obstacle) and ``refused.json`` (the check's report and the stages' numbers).
    Returns the directory.  A state that fails the check is never a result: nothing else
    (no c, no figures, no summary.json) is written."""
    import json

    from .outputs import write_mesh

    with staged_directory(out_dir) as staging:
        if free is not None:
            write_mesh(staging / "free.vtu", free)
        distance = np.min([np.asarray(o.signed_distance(confined.vertices)) for o in case.obstacles], axis=0)
        write_mesh(staging / "refused_confined.vtu", confined, point_data={"obstacle_distance": distance})
        (staging / "refused.json").write_text(json.dumps({
            "refused": "the confined state fails its geometric check: not a result",
            "geometry": report.as_dict(),
            "stages": {name: stage.to_json() for name, stage in stages.items()},
        }, indent=2) + "\n")
    return Path(out_dir)


def run_case(case, make_result=None, out_dir=None, progress=True, timings=None, started=None, checkpoint=None):
    """Run ``case`` as the stages free -> confined -> analysis -> sensitivities -> mesh error
    -> outputs (the mesh error: ``case.coarse``, the partner, solved by this same pipeline without outputs;
    its ``c`` against this one's is the answer's error bar, :mod:`~.mesh_error`).

    Parameters
    ----------
    case : Case
    make_result : callable, optional
        ``make_result(CaseRun)`` -> the run's result (an object with ``files``, ``timings``
        and ``summary()``), made before anything is written.  Default: the
        :class:`CaseRun` itself (which has no summary).
    out_dir : str or Path, optional
        Where the case's outputs go (``summary.json`` last, after the total wall time);
        nothing is written without it.  It is checked before the first solve
        (:func:`~.output_dir.check_output_directory`), and written whole
        (:func:`~.output_dir.staged_directory`): the files go into a temporary sibling that
        replaces ``out_dir`` when every one is written, so an error or Ctrl-C while writing
        leaves ``out_dir`` as it was.
    progress : bool
        A progress bar per stage on stderr.
    timings : dict, optional
        Wall seconds of the stages that built the case; the pipeline adds its own.
    started : float, optional
        ``time.perf_counter()`` when the run began (for ``timings["total"]``).
    checkpoint : CheckpointOptions, optional
        Checkpoint every stage solved (:mod:`~.checkpoint`), and with ``resume`` start from
        the checkpoint an interrupted run of the same identity left
        (:meth:`~.checkpoint.CheckpointOptions.start`); the checkpoint is removed once the
        run is complete.

    Returns
    -------
    What ``make_result`` returned (or the :class:`CaseRun`), with ``files`` set.
    """
    import shapeopt as so

    if out_dir is not None:
        check_output_directory(out_dir)  # before any solve: a bad directory is no reason to lose one
    started = time.perf_counter() if started is None else started
    timings = {} if timings is None else timings
    checkpointer = resumed = None
    if checkpoint is not None:
        case, checkpointer, resumed = checkpoint.start(case)
    solver = case.solver.as_dict()
    stages = {}
    free = confined = None
    if case.free_state is not None:
        free, stages["free"] = case.free_state
        if checkpointer is not None:
            checkpointer.keep("free", free, stages["free"])
    elif case.free:
        # (every stage is checked below, against the reference: the framework's check is off)
        free, stages["free"] = confine(case.reference, case.gel, (), name="free", progress=progress,
                                       extra_energies=case.energies, checkpointer=checkpointer,
                                       check_geometry=False, **solver)
    if "free" in stages:
        timings["free"] = stages["free"].seconds
    geometry, untouched, restarts, continuation = {}, [], None, None
    if free is not None:
        given = case.free_state is not None and case.free_geometry is not None
        geometry["free"] = case.free_geometry if given else check_stage(free, case, ())
    analysis = Analysis()
    bead_centers, beads = case.bead_centers, {}
    if case.confined:
        start = case.confined_start
        if start is None and case.continuation is not None:
            def step(gel, energies, at, name):
                return confine(case.reference, gel, case.obstacles, name=name, progress=progress,
                               extra_energies=energies, start=at, hold_rotation=case.hold_rotation,
                               contact=case.contact, self_contact=case.self_contact, check_geometry=False,
                               **solver)

            start, continuation = continue_in_swelling(case, step)
            timings["continuation"] = continuation.seconds
        confined, stages["confined"] = confine(case.reference, case.gel, case.obstacles, progress=progress,
                                               extra_energies=case.energies, start=start,
                                               hold_rotation=case.hold_rotation, checkpointer=checkpointer,
                                               contact=case.contact, self_contact=case.self_contact,
                                               check_geometry=False, **solver)
        timings["confined"] = stages["confined"].seconds
        try:
            geometry["confined"] = check_stage(confined, case, case.obstacles)
        except GeometryError as error:
            if out_dir is not None:
                error.kept = keep_refused(out_dir, case, free, stages, confined, error.report)
            raise
        if case.restarts:
            confined, stages["confined"], geometry["confined"], restarts = _restarted(
                case, confined, stages["confined"], geometry["confined"], solver, progress, checkpointer)
            timings["restarts"] = sum(r.seconds for r in restarts.restarts)
        obstacles = case.obstacles
        bead_centers = solved_bead_centers(case)
        beads = next((r for r in (o.report(confined) for o in obstacles) if r), {})  # where movable beads went
        untouched = untouched_obstacles(confined, obstacles)
        with StageProgress("analysis", None, progress) as bar:
            analysis = analyze(free, confined, case.gel, bead_centers, case.bead_radius, outputs=case.outputs,
                               image_resolution=case.image_resolution, energies=case.energies,
                               obstacles=obstacles, held=_held_rows(case))
        timings["analysis"] = bar.seconds
    vol = so.Volume()
    V_i, V_free, V_conf = (None if m is None else float(vol.total(m)) for m in (case.reference, free, confined))
    sensitivities = None
    if case.sensitivities and V_conf is not None and V_free is not None and V_free > V_i:
        with StageProgress("sensitivities", None, progress) as bar:
            sensitivities = _sensitivities(case, free, confined, stages, V_i, V_free, V_conf)
        timings["sensitivities"] = bar.seconds
    mesh_error, label = None, case.label
    if (case.coarse is not None or case.no_estimate_reason) and V_conf is not None and V_free > V_i:
        c = swelling_suppression(V_i, V_free, V_conf)
        if case.coarse is None:
            mesh_error = no_estimate(c, case.no_estimate_reason)
        else:
            with StageProgress("mesh error", None, progress) as bar:
                mesh_error = _mesh_error(case, c, sensitivities)
            timings["mesh_error"] = bar.seconds
        label = mesh_error.short() if label is None else f"{label}, {mesh_error.short()}"
    run = CaseRun(case, free, confined, stages, analysis, V_i, V_free, V_conf, timings, geometry=geometry,
                  untouched=untouched, bead_centers=bead_centers, beads=beads, restarts=restarts,
                  continuation=continuation, resumed=resumed, mesh_error=mesh_error, sensitivities=sensitivities)
    result = run if make_result is None else make_result(run)
    result.files = []
    if out_dir is None:
        timings["total"] = time.perf_counter() - started
    else:
        with staged_directory(out_dir) as staging:
            with StageProgress("output", None, progress) as bar:
                files = write_outputs(staging, [o for o in case.outputs if o not in ("summary", "report")], case.gel,
                                      free, confined,
                                      bead_centers, case.bead_radius, analysis, history=stages, label=label,
                                      note=case.note, bead_displacements=_displacements(beads))
            timings["output"] = bar.seconds
            timings["total"] = time.perf_counter() - started
            if "summary" in case.outputs:
                files.append(write_summary(staging, result.summary()))
            if "report" in case.outputs:
                from .report import write_report, write_report_from_directory

                files.append(write_report_from_directory(staging) if "summary" in case.outputs
                             else write_report(staging, result.summary()))
        result.files = [Path(out_dir) / Path(f).relative_to(staging) for f in files]
    if checkpointer is not None:
        checkpointer.remove()  # the run is complete
    return result
