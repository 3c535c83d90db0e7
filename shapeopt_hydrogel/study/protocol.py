"""The paper's protocol for a :class:`~.parameters.ConfinementParameters`: the confined-bead
run, the free equilibrium alone and the sweep over bead counts, each a
:class:`~.pipeline.Case` run by the one pipeline."""

import time
from dataclasses import replace

import numpy as np

from shapeopt.errors import ParameterError

from ..progress import StageProgress
from .analyze import swelling_suppression
from .model import gel_functional, network_energies, reference_ball
from .outputs import OUTPUTS
from .parameters import DEFAULT_BEAD_COUNTS, ConfinementParameters
from .pipeline import Case, run_case
from .restarts import RESTART_AMPLITUDE
from .results import ConfinementResult, FreeResult, finite_or_none, mesh_statistics
from .solver import SolverSettings

__all__ = ["confinement_case", "run_confinement", "run_free", "run_sweep", "sweep_point", "clear_free_states"]

# free equilibria solved in this process, by what they depend on (the gel, its mesh and the
# solver; not the beads): a script that varies N_b or R_b solves each gel once
_FREE_STATES = {}
_FREE_STATES_KEPT = 4


def _free_key(params):
    from .model import surface_mesh_size

    # a graded mesh follows the beads' placement, so it depends on the beads too
    graded = ((params.contact_mesh_size, params.contact_patch_radius, params.beads, params.bead_radius)
              if params.contact_mesh_size is not None else None)
    return (params.gel_radius, params.mesh_size, params.refinements, surface_mesh_size(params), graded, params.seed,
            params.chi, params.phi_ref, params.elastic, params.charge_fraction, params.salt, params.swelling_ratio,
            params.model_network,
            params.network_scale, SolverSettings.of(params))


def _keep_free_state(key, result):
    while len(_FREE_STATES) >= _FREE_STATES_KEPT:
        _FREE_STATES.pop(next(iter(_FREE_STATES)))
    _FREE_STATES[key] = (result.reference.copy(), result.free.vertices.copy(), result.stages["free"],
                         result.geometry.get("free"))


def clear_free_states():
    """Forget the free equilibria :func:`run_confinement` kept for reuse."""
    _FREE_STATES.clear()


def confinement_case(params, outputs=OUTPUTS, free=None, progress=True, timings=None, bead_centers=None):
    """The :class:`~.pipeline.Case` of ``params``: the reference ball (or ``free[0]``), its
    gel and network, and ``params.beads`` beads placed on the shell.

    ``free``: ``(reference, free_equilibrium, stage)`` solved before (see
    :func:`run_confinement`).  The wall times of the mesh and bead stages go into ``timings``.
    ``bead_centers``: the packing of ``params`` placed before (a sweep shares one per
    ``(N_b, R_b, seed)``), instead of placing it again.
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
        hold_rotation=params.hold_rotation and params.protocol != "paper",
        restarts=params.restarts, restart_amplitude=RESTART_AMPLITUDE * params.edge_length, restart_seed=params.seed,
        label=f"$N_b$ = {params.beads}, $R_b$ = {params.bead_radius:g}, $r_{{sw}}$ = {params.swelling_ratio:g}",
        note=params.protocol_note)
    return case, centers


def run_confinement(params=None, out_dir=None, progress=True, outputs=OUTPUTS, free=None, start=None,
                    reuse_free=True, bead_centers=None):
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
        and mesh (as :func:`run_sweep` does): the free stage is then skipped.
    start : ndarray (nv, 3), optional
        Vertex positions the confined solve starts from instead of the reference ball (a
        coarser level's answer carried to this mesh, say: see
        :func:`~.convergence.run_convergence`).
    reuse_free : bool
        The free equilibrium does not depend on the beads: a run keeps it, and a later run in
        this process with the same gel, mesh and solver takes it instead of solving it again
        (the last four are kept; :func:`clear_free_states` forgets them).  False: solve it.
    bead_centers : ndarray (N_b, 3), optional
        The bead packing of ``params`` placed before (the seeded placement gives the same).
    """
    params = params or ConfinementParameters()
    started = time.perf_counter()
    timings = {}
    key = _free_key(params) if free is None and reuse_free else None
    free_geometry = None
    if key in _FREE_STATES:
        reference, vertices, stage, free_geometry = _FREE_STATES[key]
        free = (reference.copy(), reference.with_vertices(vertices.copy()), stage)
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
        return ConfinementResult(
            parameters=params, reference=case.reference, free=run.free, confined=run.confined,
            bead_centers=centers if run.bead_centers is None else run.bead_centers,
            V_i=run.V_i, V_free=run.V_free, V_conf=run.V_conf,
            c=swelling_suppression(run.V_i, run.V_free, run.V_conf), stages=run.stages, timings=run.timings,
            analysis=run.analysis, mesh_stats=mesh_statistics(case.reference, params.edge_length),
            geometry=run.geometry, untouched=run.untouched,
            moved_beads={"placed": centers.tolist(), **run.beads} if run.beads else {}, restarts=run.restarts)

    out = run_case(case, result, out_dir, progress, timings, started)
    if key is not None and key not in _FREE_STATES and out.free is not None:
        _keep_free_state(key, out)
    return out


def run_free(params=None, out_dir=None, progress=True):
    """The unconfined equilibrium alone; returns a :class:`~.results.FreeResult`.

    Writes ``summary.json``, ``free.vtu`` and ``render.png`` into ``out_dir`` when given.
    """
    params = params or ConfinementParameters()
    started = time.perf_counter()
    timings = {}
    with StageProgress("mesh", None, progress) as bar:
        reference = reference_ball(params)
        gel = gel_functional(reference, params)
    timings["mesh"] = bar.seconds
    case = Case(reference=reference, gel=gel, energies=network_energies(gel, params),
                solver=SolverSettings.of(params), outputs=("summary", "meshes", "render"), confined=False,
                note=params.protocol_note)

    def result(run):
        return FreeResult(params, reference, run.free, run.V_i, run.V_free, run.stages["free"], run.timings,
                          mesh_statistics(reference, params.edge_length))

    return run_case(case, result, out_dir, progress, timings, started)


def sweep_point(task):
    """One ``N_b`` of a sweep (runs in a worker process): the confined solve only.

    ``task``: ``(reference vertices, reference tetrahedra, free vertices, free StageResult,
    ConfinementParameters)``.  Returns the sweep's row.
    """
    vertices, tets, free_vertices, free_stage, params = task
    import shapeopt as so

    reference = so.Mesh(vertices, tets)
    free = reference.with_vertices(free_vertices)
    from ..analysis import GeometryError

    t = time.perf_counter()
    try:
        res = run_confinement(params, progress=False, outputs=(), free=(reference, free, free_stage))
    except GeometryError as err:  # recorded, not a result: the other points go on
        return {"beads": params.beads, "c": None, "V_conf": None, "converged": False, "criterion": "geometry",
                "relative_force": None, "iterations": None, "seconds": time.perf_counter() - t,
                "closest_distance": None, "error": str(err)}
    st = res.stages["confined"]
    return {"beads": params.beads, "c": res.c, "V_conf": res.V_conf, "converged": st.converged,
            "criterion": st.criterion, "relative_force": st.relative_force,
            "iterations": st.iterations, "seconds": time.perf_counter() - t,
            "closest_distance": finite_or_none(res.closest_bead_distance), "error": None}


def run_sweep(bead_counts=DEFAULT_BEAD_COUNTS, params=None, jobs=None, out_dir=None, progress=True, *,
              bead_radii=None, swelling_ratios=None, mesh_sizes=None, seeds=None, networks=None, quality=None,
              scheduler=None, retry_failed=False, bead_stiffnesses=None):
    """Swelling suppression ``c`` over a grid of cases (by default against ``N_b``, the
    paper's Fig. 3G); returns a :class:`~.sweep.GridSweepResult` (``rows``, ``c``,
    ``table()``, ``summary()``).

    Each of ``bead_counts``, ``bead_radii``, ``swelling_ratios``, ``mesh_sizes``, ``seeds``,
    ``networks`` and ``bead_stiffnesses`` (tethered beads) is a list, a range text ``"start:stop:step"`` (both ends included) or
    None (``params``' value); the cases are their product (:func:`~.sweep.grid_cases`).  The
    free equilibrium is computed once per gel and mesh and the bead packing once per
    ``(N_b, R_b, seed)``; the cases run on dask.distributed: a ``LocalCluster`` of ``jobs``
    worker processes (default: all cores; ``jobs=1`` runs in this process), or the cluster
    whose scheduler is at ``scheduler``.

    With ``out_dir``, every finished case is a record ``out_dir/records/<hash>.json`` and
    ``sweep.csv``, ``sweep.png`` and ``summary.json`` are rebuilt from the records; a case
    with a record is not run again (one that failed only with ``retry_failed``).  See
    :func:`~.sweep.sweep`.
    """
    from .sweep import grid_cases, sweep

    axes = dict(beads=bead_counts, bead_radius=bead_radii, swelling_ratio=swelling_ratios, mesh_size=mesh_sizes,
                seed=seeds, network=networks, bead_stiffness=bead_stiffnesses)
    axes = {name: values for name, values in axes.items() if values is not None}
    params = params or ConfinementParameters()
    cases = grid_cases(params, quality=quality, **axes)
    return sweep(cases, out_dir, parameters=params, axes=list(axes), scheduler=scheduler, jobs=jobs,
                 retry_failed=retry_failed, progress=progress)
