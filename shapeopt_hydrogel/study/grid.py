"""The cases of a sweep: value lists for any of :data:`SWEEP_AXES` (``N_b``, ``R_b``,
``r_sw``, ``h``, the seed, the network, the tethers' stiffness), their Cartesian product as
:class:`SweepCase` s (:func:`grid_cases`), and what the cases of a parameter grid share.

A :class:`SweepCase` carries what the sweep needs to run it, so the sweep runs any case
given to it (a scene file's grid makes its own): a builder, a module-level function that
returns the case's :class:`~.pipeline.Case` (worker processes import it), its arguments,
and the :class:`Shared` inputs it takes, each computed once for every case with the same
key.  A parameter grid's cases share

* the reference mesh and the free equilibrium, once per gel and mesh (:func:`free_state`,
  by :func:`~.free_states.free_key`: they do not depend on the beads);
* the bead packing (a Thomson problem), once per ``(N_b, R_b, gel radius, seed)``
  (:func:`bead_packing`).
"""

import math
from dataclasses import dataclass, replace
from itertools import product

import numpy as np

from shapeopt.errors import ParameterError

from .free_states import free_key
from .parameters import NETWORKS, ConfinementParameters
from .protocol import confinement_case
from .records import parameter_hash

__all__ = ["SWEEP_AXES", "range_values", "parse_values", "Shared", "SweepCase", "grid_cases", "FreeState",
           "free_state", "bead_packing", "parameter_case"]

#: the parameters a sweep can vary: name -> (command-line option, type of a value)
SWEEP_AXES = {
    "beads": ("--bead-counts", int),
    "bead_radius": ("--bead-radii", float),
    "swelling_ratio": ("--swelling-ratios", float),
    "mesh_size": ("--mesh-sizes", float),
    "seed": ("--seeds", int),
    "network": ("--networks", str),
    "bead_stiffness": ("--bead-stiffnesses", float),
}


def range_values(text, kind, option):
    """``start:stop:step``, both ends included (``5:40:5`` is 5, 10, ..., 40)."""
    parts = text.split(":")
    if len(parts) != 3:
        raise ParameterError(f"{option}: a range is start:stop:step (both ends included), got {text!r}")
    start, stop, step = (kind(p) for p in parts)
    if not step > 0 or stop < start:
        raise ParameterError(f"{option}: a range start:stop:step needs step > 0 and stop >= start, got {text!r}")
    count = int(math.floor((stop - start) / step + 1e-9)) + 1
    # start + i * step, not a running sum: 0.1 + 0.1 + 0.1 is not 0.3
    return [kind(round(start + i * step, 12)) if kind is float else start + i * step for i in range(count)]


def parse_values(text, kind, option):
    """The values of a sweep option: comma-separated (``5,10,20``), a range
    ``start:stop:step`` with both ends included (``5:40:5``), or a list or tuple already.
    Raises :class:`~shapeopt.errors.ParameterError` naming ``option``."""
    if not isinstance(text, str):
        values = list(text) if np.iterable(text) else [text]
        if not values:
            raise ParameterError(f"{option} needs at least one value")
        try:
            return [kind(v) for v in values]
        except (TypeError, ValueError):
            raise ParameterError(f"{option} must be values of type {kind.__name__}, got {text!r}") from None
    items = [t.strip() for t in text.split(",") if t.strip()]
    if not items:
        raise ParameterError(f"{option} needs at least one value, got {text!r}")
    values = []
    try:
        for item in items:
            values.extend(range_values(item, kind, option) if ":" in item and kind is not str else [kind(item)])
    except ValueError:
        what = {int: "integers", float: "numbers", str: "names"}[kind]
        raise ParameterError(f"{option} must be comma-separated {what} or a range start:stop:step, "
                             f"got {text!r}") from None
    return values


@dataclass(frozen=True)
class Shared:
    """An input that cases of a sweep share: ``function(*arguments)`` (module-level),
    computed once for every case with the same ``key`` and given to each case's builder as
    the keyword ``name``."""

    name: str
    key: tuple
    function: object
    arguments: tuple = ()


@dataclass(frozen=True)
class SweepCase:
    """One case of a sweep.

    Attributes
    ----------
    grid : dict
        The grid values that pick it.
    hash : str
        Its record's name (:func:`~.records.parameter_hash` of what it is).
    identity : dict
        What it is, as its record says: ``{"parameters": ...}`` (its fully resolved
        parameters) or ``{"scene": ...}`` (the scene with its grid keys set).
    build : callable
        ``build(*arguments, **shared)`` -> ``(Case, timings)``: the case to run and the wall
        seconds of the stages that built it (a module-level function: worker processes
        import it).
    arguments : tuple
    shared : tuple of Shared
        The inputs it shares with other cases.
    parameters : ConfinementParameters, optional
        A parameter grid's case: its parameters (for the tables and figures).
    """

    grid: dict
    hash: str
    identity: dict
    build: object
    arguments: tuple = ()
    shared: tuple = ()
    parameters: ConfinementParameters | None = None


def grid_cases(params=None, quality=None, **axes):
    """The cases of a sweep over ``axes`` (``name=[values]`` for names in
    :data:`SWEEP_AXES`; the others keep ``params``' values), in grid order (the last axis
    fastest).

    ``params``: the base parameters (default: the paper's Fig. 3 case).  ``quality``: a
    preset applied to every case (its mesh, then the case's values: the surface follows each
    case's beads, as ``hydrogel confine --quality`` does).  Raises
    :class:`~shapeopt.errors.ParameterError` for an unknown axis or a bad value.
    """
    base = (params or ConfinementParameters()).as_dict()
    unknown = sorted(set(axes) - set(SWEEP_AXES))
    if unknown:
        raise ParameterError(f"a sweep varies {', '.join(SWEEP_AXES)}; unknown: {', '.join(unknown)}")
    grid = {name: parse_values(values, SWEEP_AXES[name][1], SWEEP_AXES[name][0])
            for name, values in axes.items() if values is not None}
    if "network" in grid:
        bad = sorted(set(grid["network"]) - set(NETWORKS))
        if bad:
            raise ParameterError(f"--networks must name {', '.join(NETWORKS)}, got {', '.join(bad)}")
    if "beads" in grid and min(grid["beads"]) < 1:
        raise ParameterError(f"a sweep needs bead counts >= 1, got {grid['beads']!r}")
    if base.get("contact_mesh_size") is not None:
        raise ParameterError("a sweep solves every bead count on one mesh, and contact_mesh_size grades the mesh "
                             "towards one bead placement: leave it out, or run confine per bead count")
    names = list(grid)
    cases = []
    for combo in product(*(grid[n] for n in names)):
        chosen = dict(zip(names, combo))
        values = {**base, **chosen}
        if quality is not None:
            # the preset's mesh under the case's values (an explicit mesh size still wins)
            explicit_mesh = "mesh_size" in chosen
            values.update(surface_mesh_size=None, **({} if explicit_mesh else {"mesh_size": None}))
            p = ConfinementParameters.preset(quality, **values)
        else:
            p = ConfinementParameters(**values)
        packing = (p.beads, p.bead_radius, p.gel_radius, p.seed)
        shared = (Shared("free", ("free", free_key(p)), free_state, (p,)),
                  Shared("bead_centers", ("beads", packing), bead_packing, packing))
        cases.append(SweepCase(grid=chosen, hash=parameter_hash(p.identity()), identity={"parameters": p.as_dict()},
                               build=parameter_case, arguments=(p,), shared=shared, parameters=p))
    return cases


# -- what a parameter grid's cases share (module-level: they run in worker processes) -------
@dataclass
class FreeState:
    """A reference mesh and its free equilibrium, as the cases that share it need them."""

    reference_vertices: np.ndarray
    tetrahedra: np.ndarray
    free_vertices: np.ndarray
    stage: object
    geometry: object
    V_i: float
    V_free: float


def free_state(params):
    """The reference ball of ``params`` and its free equilibrium (one per gel and mesh)."""
    from .model import gel_functional, network_energies, reference_ball
    from .pipeline import Case, run_case
    from .solver import SolverSettings

    reference = reference_ball(params)
    gel = gel_functional(reference, params)
    case = Case(reference=reference, gel=gel, energies=network_energies(gel, params),
                solver=SolverSettings.of(params), outputs=(), confined=False)
    run = run_case(case, progress=False)
    return FreeState(reference.vertices.copy(), reference.cells(3).copy(), run.free.vertices.copy(),
                     run.stages["free"], run.geometry.get("free"), run.V_i, run.V_free)


def bead_packing(beads, bead_radius, gel_radius, seed):
    """The bead centres of a case (a seeded Thomson problem; one per ``(N_b, R_b, R, seed)``)."""
    from ..beads import place_beads

    return place_beads(beads, bead_radius, gel_radius, seed=seed)


def parameter_case(params, free, bead_centers):
    """The :class:`~.pipeline.Case` of ``params`` on the shared free state ``free`` (a
    :class:`FreeState`) with the shared packing ``bead_centers``: the confined solve alone.
    Returns ``(case, timings)``."""
    import shapeopt as so

    reference = so.Mesh(free.reference_vertices, free.tetrahedra)
    timings = {}
    case, _ = confinement_case(params, free=(reference, reference.with_vertices(free.free_vertices), free.stage),
                               progress=False, timings=timings, bead_centers=bead_centers)
    return replace(case, free_geometry=free.geometry), timings
