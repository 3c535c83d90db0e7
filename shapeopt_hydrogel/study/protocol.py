"""The paper's protocol for a :class:`~.parameters.ConfinementParameters`: the confined-bead
run and the free equilibrium alone, each a :class:`~.pipeline.Case` run by the one
pipeline.  (A sweep over any of the parameters: :mod:`~.sweep`.)"""

import time
from dataclasses import replace
from functools import partial

import numpy as np

from shapeopt.errors import ParameterError

from ..progress import StageProgress
from .checkpoint import CheckpointOptions
from .continuation import continuation_steps
from .free_states import free_key, keep_free_state, kept_free_state
from .mesh_error import coarser_parameters
from .sensitivities import GEL_PARAMETERS, gel_builder
from .model import gel_functional, network_energies, reference_ball
from .output_kinds import FREE_DEFAULT_OUTPUTS, OUTPUTS
from .parameters import ConfinementParameters
from .pipeline import Case, run_case
from .record import swelling_suppression
from .restarts import RESTART_AMPLITUDE
from .results import ConfinementResult, FreeResult, mesh_statistics
from .solver import SolverSettings

__all__ = ["confinement_case", "run_confinement", "run_free"]


def confinement_case(params, outputs=OUTPUTS, free=None, progress=True, timings=None, bead_centers=None):
    """The :class:`~.pipeline.Case` of ``params``: the reference ball (or ``free[0]``), its
    gel and network, and ``params.beads`` beads placed on the shell.

    ``free``: ``(reference, free_equilibrium, stage)`` solved before (see
    :func:`run_confinement`).  The wall times of the mesh and bead stages go into ``timings``.
    ``bead_centers``: the packing of ``params`` placed before (a sweep shares one per
    ``(N_b, R_b, seed)``), instead of placing it again.  With ``params.error_estimate``
    ``"pair"`` and beads, the case carries its partner on a mesh twice as coarse
    (:func:`~.mesh_error.coarser_parameters`), built when the pipeline solves it.
    Returns ``(case, bead_centers)`` (``bead_centers`` of shape ``(0, 3)`` without beads).
    """
    from ..beads import place_beads
    from ..movable_beads import TetheredBeads
    from ..obstacles import Beads

    timings = {} if timings is None else timings
    # the beads first: a graded mesh (contact_mesh_size) is fine where they will touch the gel
    with StageProgress("beads", None, progress) as bar:
        centers = (np.asarray(bead_centers, dtype=float) if bead_centers is not None and params.beads else
                   place_beads(params.beads, params.bead_radius, params.gel_radius, seed=params.seed)
                   if params.beads else np.zeros((0, 3)))
    timings["beads"] = bar.seconds
    with StageProgress("mesh", None, progress) as bar:
        reference = reference_ball(params, bead_centers=centers) if free is None else free[0]
        gel = gel_functional(reference, params)
    timings["mesh"] = bar.seconds
    case = Case(
        reference=reference, gel=gel, energies=network_energies(gel, params),
        obstacles=([] if not params.beads else [Beads(centers, params.bead_radius)] if params.bead_stiffness is None
                   else [TetheredBeads(centers, params.bead_radius, params.bead_stiffness)]),
        bead_centers=centers if params.beads else None, bead_radius=params.bead_radius,
        solver=SolverSettings.of(params), outputs=tuple(outputs),
        free_state=None if free is None else (free[1], free[2]), image_resolution=params.image_resolution,
        hold_rotation=params.hold_rotation and params.protocol != "paper", contact=params.contact,
        continuation=continuation_steps(params, reference), self_contact=params.self_contact,
        restarts=params.restarts, restart_amplitude=RESTART_AMPLITUDE * params.edge_length, restart_seed=params.seed,
        label=case_label(params),
        note=params.protocol_note, sensitivities=params.sensitivities and bool(params.beads),
        gel_at=gel_builder(reference, params), gel_parameters={name: getattr(params, name) for name in GEL_PARAMETERS})
    if params.error_estimate == "pair" and params.beads:
        coarse, method = coarser_parameters(params)
        case = replace(case, coarse=partial(_partner_case, coarse, centers), coarse_method=method,
                       coarse_edge_length=coarse.edge_length)
    return case, centers


def case_label(params):
    """The case as every figure's title names it: the beads (how many, fixed or tethered
    with their stiffness), their radius and the swelling ratio, in matplotlib mathtext."""
    beads = "fixed beads" if params.bead_stiffness is None else f"tethered beads ($K$ = {params.bead_stiffness:g})"
    return f"$N_b$ = {params.beads} {beads}, $R_b$ = {params.bead_radius:g}, $r_{{sw}}$ = {params.swelling_ratio:g}"


def _partner_case(params, bead_centers):
    """The case of ``params`` (a partner mesh's) with the beads ``bead_centers``, quietly,
    without outputs."""
    return confinement_case(params, outputs=(), progress=False, bead_centers=bead_centers)[0]


def run_confinement(params=None, out_dir=None, progress=True, outputs=OUTPUTS, free=None, start=None,
                    reuse_free=True, bead_centers=None, checkpoint_every=None, resume=False):
    """The paper's confined-bead study for one ``(N_b, R_b, r_sw)``; returns a
    :class:`~.results.ConfinementResult`.

    Parameters
    ----------
    params : ConfinementParameters, optional
        Default: the paper's Fig. 3 case (20 beads of radius 0.7, r_sw = 3).
    out_dir : str or Path, optional
        Where to write ``outputs``; nothing is written without it.
    progress : bool
        Show a progress bar per stage on stderr.
    outputs : iterable of str
        Names from :data:`~.outputs.OUTPUTS`; only the analyses they need are computed.
    free : (Mesh, Mesh, StageResult), optional
        ``(reference, free_equilibrium, stage)`` computed before for the same gel parameters
        and mesh (as a sweep does): the free stage is then skipped.
    start : ndarray (nv, 3), optional
        Vertex positions the confined solve starts from instead of the reference ball (a
        coarser level's answer carried to this mesh, say: see
        :func:`~.convergence.run_convergence`).
    reuse_free : bool
        The free equilibrium does not depend on the beads: a run keeps it, and a later run in
        this process with the same gel, mesh and solver takes it instead of solving it again
        (the last four are kept; :func:`~.free_states.clear_free_states` forgets them).
        False: solve it.
    bead_centers : ndarray (N_b, 3), optional
        The bead packing of ``params`` placed before (the seeded placement gives the same).
    checkpoint_every : CheckpointPolicy or str, optional
        Save a checkpoint beside ``out_dir`` every so many iterations (``"10"``) or seconds
        (``"30s"``) of a solve, and at the end of each stage (:mod:`~.checkpoint`); it is
        removed when the run completes.  None: no checkpoints (unless ``resume``: then every
        10 iterations).
    resume : bool
        Continue from the checkpoint an interrupted run of the same ``params`` left beside
        ``out_dir`` (a run without one starts afresh; another run's is refused); the
        result's ``resumed`` is the checkpoint it continued from.
    """
    params = params or ConfinementParameters()
    started = time.perf_counter()
    timings = {}
    checkpoint = CheckpointOptions.of(out_dir, params.identity(), checkpoint_every, resume)
    key = free_key(params) if free is None and reuse_free else None
    kept = None if key is None else kept_free_state(key)
    free_geometry = None
    if kept is not None:
        reference, free_mesh, stage, free_geometry = kept
        free = (reference, free_mesh, stage)
    case, centers = confinement_case(params, outputs, free, progress, timings, bead_centers)
    if free_geometry is not None:
        case = replace(case, free_geometry=free_geometry)
    if start is not None:
        start = np.asarray(start, dtype=float)
        if start.shape != case.reference.vertices.shape:
            raise ParameterError(f"start must give every vertex of the mesh: shape {case.reference.vertices.shape}, "
                                 f"got {start.shape}")
        case = replace(case, confined_start=start)

    def result(run):
        record = run.record()
        if record.c is None:
            swelling_suppression(run.V_i, run.V_free, run.V_conf)  # raises: says why the gel has no c
        return ConfinementResult(
            parameters=params, reference=case.reference, free=run.free, confined=run.confined,
            bead_centers=centers if run.bead_centers is None else run.bead_centers, record=record,
            analysis=run.analysis, mesh_stats=mesh_statistics(case.reference, params.edge_length),
            geometry=run.geometry, restarts=run.restarts, continuation=run.continuation, resumed=run.resumed)

    out = run_case(case, result, out_dir, progress, timings, started, checkpoint)
    if key is not None and kept is None and out.free is not None:
        keep_free_state(key, out.reference, out.free, out.stages["free"], out.geometry.get("free"))
    return out


def run_free(params=None, out_dir=None, progress=True, outputs=FREE_DEFAULT_OUTPUTS):
    """The unconfined equilibrium alone; returns a :class:`~.results.FreeResult`.

    Writes ``outputs`` (names of :data:`~.output_kinds.FREE_OUTPUTS`; by default
    ``summary.json``, the meshes and ``render.png``) into ``out_dir`` when given.
    """
    params = params or ConfinementParameters()
    started = time.perf_counter()
    timings = {}
    with StageProgress("mesh", None, progress) as bar:
        reference = reference_ball(params)
        gel = gel_functional(reference, params)
    timings["mesh"] = bar.seconds
    case = Case(reference=reference, gel=gel, energies=network_energies(gel, params),
                solver=SolverSettings.of(params), outputs=tuple(outputs), confined=False,
                note=params.protocol_note)

    def result(run):
        return FreeResult(params, reference, run.free, run.record(), mesh_statistics(reference, params.edge_length))

    return run_case(case, result, out_dir, progress, timings, started)
