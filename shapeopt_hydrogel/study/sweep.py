"""Sweeps over a grid of study parameters on dask.distributed, with resumable records.

A sweep is the Cartesian product of value lists for any of :data:`SWEEP_AXES` (``N_b``,
``R_b``, ``r_sw``, ``h``, the seed, the network), or of value lists for keys of a scene file
(:func:`scene_cases`).  Each case is one task; what several cases share is computed once and
handed to every task that needs it (dask keeps it on the workers):

* the reference mesh and the free equilibrium, once per gel and mesh (the key of
  :func:`~.protocol.run_confinement`'s free-state cache: they do not depend on the beads);
* the bead packing (a Thomson problem), once per ``(N_b, R_b, gel radius, seed)``.

Every finished case becomes a record, ``OUT/records/<hash>.json`` (:mod:`~.records`), written
as it arrives; ``sweep.csv``, the figures and ``summary.json`` are rebuilt from the records.
Running the same sweep again runs only the cases without a record; a case that raised is
recorded as failed, with its error, and runs again only with ``retry_failed``.
"""

import math
import os
import platform
import shutil
import tempfile
import time
import uuid
from dataclasses import dataclass, field, replace
from datetime import datetime, timezone
from itertools import product
from pathlib import Path

import numpy as np

from shapeopt.errors import ParameterError

from ..progress import StageProgress
from .parameters import NETWORKS, ConfinementParameters
from .records import check_sweep_directory, package_version, parameter_hash, read_records, write_record

__all__ = ["SWEEP_AXES", "SWEEP_TABLE_COLUMNS", "SweepCase", "GridSweepResult", "parse_values", "grid_cases",
           "scene_cases", "free_state", "bead_packing", "confinement_record", "scene_record", "sweep"]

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

#: the columns of ``sweep.csv`` after the grid's (the varied parameters come first)
SWEEP_TABLE_COLUMNS = ("status", "c", "V_i", "V_free", "V_conf", "converged", "criterion", "relative_force",
                       "iterations", "seconds", "closest_distance", "error", "hash")


# -- the grid -------------------------------------------------------------------------------
def _range_values(text, kind, option):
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
            values.extend(_range_values(item, kind, option) if ":" in item and kind is not str else [kind(item)])
    except ValueError:
        what = {int: "integers", float: "numbers", str: "names"}[kind]
        raise ParameterError(f"{option} must be comma-separated {what} or a range start:stop:step, "
                             f"got {text!r}") from None
    return values


@dataclass(frozen=True)
class SweepCase:
    """One case of a sweep: its fully resolved parameters (or, for a scene sweep, the scene
    with its grid keys set), the grid values that pick it, and its record's hash."""

    grid: dict
    hash: str
    parameters: ConfinementParameters = None
    scene: dict = None
    scene_path: str = None
    scene_text: str = ""

    def identity(self):
        """What the record's hash is of (JSON-ready)."""
        if self.parameters is not None:
            return self.parameters.as_dict()
        return {"scene": self.scene}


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
        cases.append(SweepCase(grid=chosen, hash=parameter_hash(p.as_dict()), parameters=p))
    return cases


def _toml_value(text):
    """A grid value given on the command line, read as TOML would (``0.3``, ``20``,
    ``true``, ``"newton"``), a bare word as a string."""
    from ..scene.document import toml_module

    try:
        return toml_module().loads(f"v = {text}")["v"]
    except Exception:
        return text


def scene_cases(scene, grid):
    """The cases of a sweep over keys of a scene: ``grid`` maps a dotted key
    (``"beads.count"``, ``"gel.mesh_size"``, ``"beads.seed"``) to its values (a list, or
    the text of :func:`parse_values`' forms).  Every case's scene is validated before any
    runs (a bad key or value is a :class:`~shapeopt_hydrogel.scene.SceneError`)."""
    import copy

    from ..scene.document import Scene
    from ..scene.schema import validate

    if not grid:
        raise ParameterError("a scene sweep needs at least one --grid KEY=VALUES")
    keys = list(grid)
    values = []
    for key in keys:
        v = grid[key]
        if isinstance(v, str):
            items = [t.strip() for t in v.split(",") if t.strip()]
            v = []
            for item in items:
                if ":" in item:
                    number = float if any(c in item for c in ".eE") else int
                    v.extend(_range_values(item, number, f"--grid {key}"))
                else:
                    v.append(_toml_value(item))
        if not v:
            raise ParameterError(f"--grid {key} needs at least one value")
        values.append(list(v))
    cases = []
    for combo in product(*values):
        data = copy.deepcopy(scene.data)
        for key, value in zip(keys, combo):
            *tables, last = key.split(".")
            d = data
            for t in tables:
                d = d.setdefault(t, {})
                if not isinstance(d, dict):
                    raise ParameterError(f"--grid {key}: {t} is not a table of the scene")
            d[last] = value
        validate(Scene(data, scene.path, scene.text))
        chosen = dict(zip(keys, combo))
        cases.append(SweepCase(grid=chosen, hash=parameter_hash({"scene": data}), scene=data,
                               scene_path=None if scene.path is None else str(scene.path), scene_text=scene.text))
    return cases


# -- the tasks (module-level: they run in worker processes) ---------------------------------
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


def _where():
    return f"{platform.node()}:{os.getpid()}"


def _failure(err, started, criterion="error"):
    from ..analysis import GeometryError

    return {"status": "failed", "criterion": "geometry" if isinstance(err, GeometryError) else criterion,
            "error": f"{type(err).__name__}: {err}", "seconds": time.perf_counter() - started, "worker": _where()}


def confinement_record(params, free, centers):
    """Run one case (the confined solve; the free state and the beads given) and return its
    record's content: ``status`` "done" (with ``c``, the volumes, each stage's solver report
    and the timings) or "failed" (with ``error``).  Never raises for the case's own errors,
    so one bad case does not stop the others."""
    from .protocol import run_confinement
    from .results import finite_or_none

    started = time.perf_counter()
    try:
        import shapeopt as so

        reference = so.Mesh(free.reference_vertices, free.tetrahedra)
        free_mesh = reference.with_vertices(free.free_vertices)
        res = run_confinement(params, progress=False, outputs=(), free=(reference, free_mesh, free.stage),
                              bead_centers=centers, reuse_free=False)
    except Exception as err:  # recorded with its message: the other cases go on
        return _failure(err, started)
    st = res.stages["confined"]
    return {"status": "done", "c": res.c, "V_i": res.V_i, "V_free": res.V_free, "V_conf": res.V_conf,
            "converged": bool(st.converged), "criterion": st.criterion, "relative_force": st.relative_force,
            "iterations": st.iterations, "closest_distance": finite_or_none(res.closest_bead_distance),
            "solver": {"free": free.stage.as_dict(), "confined": st.as_dict()},
            "timings": dict(res.timings), "seconds": time.perf_counter() - started, "error": None,
            "worker": _where()}


def scene_record(data, path, text):
    """Run one scene case (every stage, no files) and return its record's content, as
    :func:`confinement_record` does."""
    from ..scene.build import build_case
    from ..scene.document import Scene
    from .analyze import swelling_suppression
    from .pipeline import run_case

    started = time.perf_counter()
    try:
        case, _ = build_case(Scene(data, None if path is None else Path(path), text), False)
        run = run_case(replace(case, outputs=()), progress=False)
    except Exception as err:
        return _failure(err, started)
    c = (swelling_suppression(run.V_i, run.V_free, run.V_conf)
         if run.free is not None and run.V_conf is not None and run.V_free > run.V_i else None)
    last = run.stages.get("confined") or run.stages.get("free")
    return {"status": "done", "c": c, "V_i": run.V_i, "V_free": run.V_free, "V_conf": run.V_conf,
            "converged": all(s.converged for s in run.stages.values()), "criterion": last.criterion,
            "relative_force": last.relative_force, "iterations": last.iterations, "closest_distance": None,
            "solver": {name: s.as_dict() for name, s in run.stages.items()}, "timings": dict(run.timings),
            "seconds": time.perf_counter() - started, "error": None, "worker": _where()}


def _confinement_task(params, free, centers):
    return confinement_record(params, free, centers)


# -- the result -----------------------------------------------------------------------------
@dataclass
class GridSweepResult:
    """What :func:`sweep` (and :func:`~.protocol.run_sweep`) produced.

    Attributes
    ----------
    parameters : ConfinementParameters or None
        The base parameters (None for a scene sweep).
    axes : list of str
        The varied parameters (or scene keys), in grid order.
    cases : list of SweepCase
    records : list of dict
        One per case, in grid order (None for a case that has not finished: an interrupted sweep).
    ran, skipped : int
        Cases run now, and cases that already had a record.
    seconds : float
    files : list of Path
    """

    parameters: object
    axes: list
    cases: list
    records: list
    ran: int = 0
    skipped: int = 0
    seconds: float = 0.0
    files: list = field(default_factory=list)

    @property
    def rows(self):
        """One dict per finished case: the grid values, then :data:`SWEEP_TABLE_COLUMNS`
        (and ``beads``, as a sweep over bead counts always had)."""
        out = []
        for case, record in zip(self.cases, self.records):
            if record is None:
                continue
            row = dict(case.grid)
            if self.parameters is not None:
                row.setdefault("beads", case.parameters.beads)
            row.update({k: record.get(k) for k in SWEEP_TABLE_COLUMNS})
            out.append(row)
        return out

    @property
    def failed(self):
        """The finished cases that failed (their rows)."""
        return [r for r in self.rows if r["status"] == "failed"]

    @property
    def c(self):
        """``c`` per finished case (NaN where it failed)."""
        return np.array([np.nan if r["c"] is None else r["c"] for r in self.rows], dtype=float)

    @property
    def bead_counts(self):
        return np.array([r["beads"] for r in self.rows])

    def summary(self):
        """The JSON-ready content of ``summary.json``."""
        from .results import jsonable, package_versions

        rows = self.rows
        return jsonable({
            "parameters": None if self.parameters is None else self.parameters.as_dict(), "axes": self.axes,
            "cases": len(self.cases), "done": sum(r["status"] == "done" for r in rows),
            "failed": sum(r["status"] == "failed" for r in rows), "ran": self.ran, "skipped": self.skipped,
            "rows": rows, "seconds": self.seconds, "versions": package_versions()})

    def table(self):
        """The terminal table: one line per case."""
        from .results import format_table

        def line(r):
            if r["status"] == "failed":
                return f"FAILED ({r['criterion']}): {r['error']}"
            flag = "" if r["converged"] else f"  NOT CONVERGED ({r['criterion']})"
            c = "c = n/a" if r["c"] is None else f"c = {r['c']:6.2f} %"
            return f"{c}   {r['iterations']} it  {r['seconds']:.1f} s{flag}"

        def name(case):
            return ", ".join(f"{k} = {v}" for k, v in case.grid.items()) or "case"

        lines = [(name(case), line(row)) for case, row in zip([c for c, r in zip(self.cases, self.records) if r],
                                                               self.rows)]
        missing = sum(r is None for r in self.records)
        if missing:
            lines.append(("not finished", f"{missing} cases"))
        lines.append(("cases", f"{self.ran} run now, {self.skipped} finished before"))
        lines.append(("wall time", f"{self.seconds:.1f} s"))
        return format_table(lines, f"hydrogel sweep: {len(self.cases)} cases over {', '.join(self.axes) or 'none'}")


# -- outputs --------------------------------------------------------------------------------
def _group_label(key, names):
    symbols = {"bead_radius": "$R_b$", "swelling_ratio": "$r_{sw}$", "mesh_size": "$h$", "network": "network",
               "beads": "$N_b$", "bead_stiffness": "$K$"}
    return ", ".join(f"{symbols.get(n, n)} = {v:g}" if isinstance(v, float) else f"{symbols.get(n, n)} = {v}"
                     for n, v in zip(names, key))


def _plot_against(rows, x_name, group_names, path, xlabel):
    """``c`` against ``x_name``, one curve per value of ``group_names``, the mean over seeds
    with their standard deviation as error bars."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure

    fig = Figure(figsize=(5.5, 4), dpi=150)
    ax = fig.add_subplot()
    groups = {}
    for r in rows:
        groups.setdefault(tuple(r[n] for n in group_names), {}).setdefault(r[x_name], []).append(
            np.nan if r["c"] is None else r["c"])
    for key, by_x in sorted(groups.items(), key=lambda kv: str(kv[0])):
        xs = np.array(sorted(by_x))
        values = [np.array(by_x[x], dtype=float) for x in xs]
        mean = np.array([np.nanmean(v) if np.isfinite(v).any() else np.nan for v in values])
        spread = np.array([np.nanstd(v) if np.isfinite(v).sum() > 1 else 0.0 for v in values])
        ax.errorbar(xs, mean, yerr=spread if spread.any() else None, marker="o", capsize=3,
                    label=_group_label(key, group_names) or None)
    if x_name == "bead_stiffness":
        ax.set_xscale("log")  # tethers span decades
    ax.set_xlabel(xlabel)
    ax.set_ylabel(r"swelling suppression $c$ (%)")
    seeds = {r["seed"] for r in rows}
    if len(seeds) > 1:
        ax.set_title(f"mean over {len(seeds)} seeds (error bars: standard deviation)", fontsize=9)
    if groups and any(group_names):
        ax.legend(fontsize=8)
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path)
    return Path(path)


def _figure_rows(result):
    rows = []
    for case, record in zip(result.cases, result.records):
        if record is None:
            continue
        p = case.parameters
        rows.append({"beads": p.beads, "bead_radius": p.bead_radius, "swelling_ratio": p.swelling_ratio,
                     "mesh_size": p.mesh_size, "network": p.network, "seed": p.seed, "c": record.get("c"),
                     # fixed beads (None) sort and plot as an infinitely stiff tether
                     "bead_stiffness": np.inf if p.bead_stiffness is None else p.bead_stiffness,
                     "converged": record.get("converged"), "status": record["status"],
                     "criterion": record.get("criterion")})
    return rows


def write_sweep_tables(result, out_dir):
    """``sweep.csv``, ``sweep.png`` (c vs N_b, one curve per (R_b, r_sw), network and tether
    stiffness, error bars over seeds), ``sweep_mesh_size.png`` when h varies,
    ``sweep_bead_stiffness.png`` (c vs K) when the tethers' stiffness does, and ``summary.json``, rebuilt
    from the records; each file replaces its previous version whole.  Returns the paths."""
    from . import outputs
    from .outputs import write_csv, write_json

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    for stale in out.glob(".*.tmp"):  # a previous sweep killed while writing its tables
        shutil.rmtree(stale, ignore_errors=True) if stale.is_dir() else stale.unlink(missing_ok=True)
    rows = result.rows
    staging = Path(tempfile.mkdtemp(prefix=".tables-", suffix=".tmp", dir=out))
    try:
        columns = list(dict.fromkeys([*result.axes, *(["beads"] if result.parameters is not None else []),
                                      *SWEEP_TABLE_COLUMNS]))
        files = [write_csv(staging / "sweep.csv", columns, [[r.get(k) for r in rows] for k in columns])]
        figure_rows = _figure_rows(result) if result.parameters is not None else []
        if figure_rows:
            varying = [n for n in ("bead_radius", "swelling_ratio", "mesh_size", "network", "bead_stiffness")
                       if len({r[n] for r in figure_rows}) > 1]
            figures = [(_plot_against(figure_rows, "beads", varying, staging / "sweep.png", r"number of beads $N_b$"),
                        "beads")]
            if "bead_stiffness" in varying:
                finite = [r for r in figure_rows if np.isfinite(r["bead_stiffness"])]
                figures.append((_plot_against(finite, "bead_stiffness",
                                              ["beads"] + [n for n in varying if n != "bead_stiffness"],
                                              staging / "sweep_bead_stiffness.png", r"tether stiffness $K$"),
                                "bead_stiffness"))
            if "mesh_size" in varying:
                figures.append((_plot_against(figure_rows, "mesh_size", ["beads"] + [n for n in varying if n != "mesh_size"],
                                              staging / "sweep_mesh_size.png", r"mesh size $h$"), "mesh_size"))
            note = getattr(result.parameters, "protocol_note", None)
            reasons = [", ".join(f"{k} = {v}" for k, v in case.grid.items()) + f": {rec['criterion']}"
                       for case, rec in zip(result.cases, result.records)
                       if rec is not None and not (rec["status"] == "done" and rec.get("converged"))]
            for path, _ in figures:
                if note or reasons:
                    outputs.mark_not_converged(path, [note] if note else reasons,
                                               "NOT AN EQUILIBRIUM" if note else "NOT CONVERGED")
                files.append(path)
        files.append(write_json(staging / "summary.json", result.summary()))
        for f in files:
            os.replace(f, out / f.name)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    if result.parameters is not None and "mesh_size" not in {n for n in result.axes}:
        (out / "sweep_mesh_size.png").unlink(missing_ok=True)  # a previous sweep's, over other meshes
    return [out / f.name for f in files]


# -- running --------------------------------------------------------------------------------
def _finish_record(case, content, attempts):
    record = {"hash": case.hash, "version": package_version(), "grid": case.grid, **content,
              "finished": datetime.now(timezone.utc).isoformat(timespec="seconds"), "attempts": attempts}
    if case.parameters is not None:
        record["parameters"] = case.parameters.as_dict()
    else:
        record["scene"] = case.scene
    return record


def _run_here(cases, on_record):
    """The cases in this process, one after another, sharing free states and packings."""
    frees, packings = {}, {}
    for case in cases:
        if case.scene is not None:
            on_record(case, scene_record(case.scene, case.scene_path, case.scene_text))
            continue
        p = case.parameters
        key = _free_key(p)
        started = time.perf_counter()
        try:
            if key not in frees:
                frees[key] = free_state(p)
            pack = (p.beads, p.bead_radius, p.gel_radius, p.seed)
            if pack not in packings:
                packings[pack] = bead_packing(*pack)
        except Exception as err:
            on_record(case, _failure(err, started))
            continue
        on_record(case, confinement_record(p, frees[key], packings[pack]))


def _free_key(params):
    from .protocol import _free_key as key

    return key(params)


def _run_on_cluster(client, cases, on_record, progress_update):
    """The cases as dask tasks: one free-state task per gel and mesh, one packing task per
    ``(N_b, R_b, R, seed)``, one task per case depending on both."""
    from distributed import as_completed

    token = uuid.uuid4().hex[:8]  # keys of this run only: a shared scheduler may hold another sweep's
    frees, packings, futures = {}, {}, {}
    for case in cases:
        if case.scene is not None:
            fut = client.submit(scene_record, case.scene, case.scene_path, case.scene_text,
                                key=f"case-{case.hash}-{token}", pure=False)
        else:
            p = case.parameters
            key = _free_key(p)
            if key not in frees:
                frees[key] = client.submit(free_state, p, key=f"free-{len(frees)}-{token}", pure=False)
            pack = (p.beads, p.bead_radius, p.gel_radius, p.seed)
            if pack not in packings:
                packings[pack] = client.submit(bead_packing, *pack, key=f"beads-{len(packings)}-{token}", pure=False)
            fut = client.submit(_confinement_task, p, frees[key], packings[pack], key=f"case-{case.hash}-{token}",
                                pure=False, retries=0)
        futures[fut] = case
    shared = list(frees.values()) + list(packings.values())
    try:
        for fut in as_completed(list(futures)):
            case = futures[fut]
            started = time.perf_counter()
            if fut.status == "finished":
                content = fut.result()
            else:  # the free state or the packing it needs raised, or its worker died
                err = fut.exception()
                content = _failure(err, started)
                content["error"] = f"{type(err).__name__}: {err} (in the case or a state it shares)"
            on_record(case, content)
            fut.release()
            # the scheduler queues tasks on the workers ahead of time: running is at most one per thread
            queued = sum(1 for keys in client.processing().values() for k in keys if str(k).startswith("case-"))
            progress_update(min(queued, sum(client.nthreads().values())))
    finally:
        client.cancel(list(futures) + shared)


def sweep(cases, out_dir=None, *, parameters=None, axes=None, scheduler=None, jobs=None, retry_failed=False,
          progress=True):
    """Run ``cases`` (from :func:`grid_cases` or :func:`scene_cases`); returns a
    :class:`GridSweepResult`.

    Parameters
    ----------
    cases : list of SweepCase
    out_dir : str or Path, optional
        The sweep's directory (:func:`~.records.check_sweep_directory`, checked first): a
        record per finished case in ``records/``, written as it finishes, and the tables
        rebuilt from them.  Cases with a record are not run again.  None: nothing is written
        and every case runs.
    parameters : ConfinementParameters, optional
        The base parameters (for the summary).
    axes : list of str, optional
        The varied names (default: the keys of the first case's grid).
    scheduler : str, optional
        Address of a running dask scheduler; None: a ``LocalCluster`` of ``jobs`` worker
        processes on this machine (``jobs=1``: the cases run in this process, no cluster).
    jobs : int, optional
        Local worker processes (default: every core, at most one per case).
    retry_failed : bool
        Run the cases whose record says they failed again (by default they are skipped).
    progress : bool
        A progress bar on stderr: done / failed / running.

    Ctrl-C cancels the remaining cases, shuts the cluster down, rewrites the tables from the
    records finished so far and raises ``KeyboardInterrupt``.
    """
    started = time.perf_counter()
    axes = list(axes if axes is not None else (cases[0].grid if cases else []))
    if out_dir is not None:
        check_sweep_directory(out_dir)  # before any work
    existing = read_records(out_dir) if out_dir is not None else {}
    seen, unique = set(), []
    for case in cases:  # the same case twice in a grid (e.g. a repeated value) runs once
        if case.hash not in seen:
            seen.add(case.hash)
            unique.append(case)
    cases = unique

    def wanted(case):
        record = existing.get(case.hash)
        return record is None or (retry_failed and record.get("status") == "failed")

    pending = [c for c in cases if wanted(c)]
    finished = {c.hash: existing[c.hash] for c in cases if c.hash in existing}
    counts = {"done": 0, "failed": 0}
    with StageProgress("sweep", len(pending), progress) as bar:
        def on_record(case, content):
            attempts = int((existing.get(case.hash) or {}).get("attempts", 0)) + 1
            record = _finish_record(case, content, attempts)
            if out_dir is not None:
                write_record(out_dir, record)
            finished[case.hash] = record
            counts[record["status"]] += 1
            bar.update(1, **counts, running=status["running"])

        status = {"running": 0}

        def progress_update(running):
            status["running"] = running
            bar.update(0, **counts, running=running)

        try:
            if pending and scheduler is None and jobs == 1:
                _run_here(pending, on_record)
            elif pending:
                from .cluster import dask_client
                from .execution import worker_count

                with dask_client(scheduler, n_workers=worker_count(len(pending), jobs)) as client:
                    _run_on_cluster(client, pending, on_record, progress_update)
        except KeyboardInterrupt:
            if out_dir is not None:
                _result(parameters, axes, cases, finished, counts, len(cases) - len(pending), started, out_dir)
            raise
    return _result(parameters, axes, cases, finished, counts, len(cases) - len(pending), started, out_dir)


def _result(parameters, axes, cases, finished, counts, skipped, started, out_dir):
    records = [finished.get(c.hash) for c in cases]
    result = GridSweepResult(parameters, axes, cases, records, ran=counts["done"] + counts["failed"],
                             skipped=skipped, seconds=time.perf_counter() - started)
    if out_dir is not None:
        result.files = write_sweep_tables(result, out_dir)
    return result


# -- the command ----------------------------------------------------------------------------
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
    import sys

    from .parameters import DEFAULT_BEAD_COUNTS

    check_sweep_directory(args.out)  # before any work: a bad --out fails now
    axes_given = {name: getattr(args, dest) for name, dest in _AXIS_DESTS.items() if getattr(args, dest) is not None}
    if args.scene is not None:
        from ..scene import load_scene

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
