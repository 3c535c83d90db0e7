"""What a run produced, as data: the one record type (:class:`RunRecord`), each stage's
report (:class:`StageResult`), and the one conversion to JSON-ready data (:func:`jsonable`).

A record holds what any run has: its status, the volumes and the swelling suppression ``c``,
each solved stage, the wall times, the geometric checks' summaries, the obstacles the gel
never touched, the beads that moved, and the error of a run that failed.  It is written and
read back the same way everywhere: as the core of ``summary.json`` (a full result adds the
sections only it has: strain, contact, Hertz...), as a sweep's ``records/<hash>.json``
(with the case's bookkeeping: hash, grid, parameters, attempts...) and as the finished
stages of a checkpoint (with their per-iteration histories).
"""

import math
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

from shapeopt.errors import ParameterError

__all__ = ["HISTORIES", "jsonable", "swelling_suppression", "geometry_summary", "StageResult", "RunRecord"]

#: the per-iteration arrays of a :class:`StageResult` (in a checkpoint, not in a summary)
HISTORIES = ("history", "force_history", "violation_history", "active_history")

# the keys a sweep adds to a record: which case it is, and when and how often it ran
_CASE_KEYS = ("hash", "version", "grid", "finished", "attempts")

# what a record may say a case is: its resolved parameters, or its scene
_IDENTITY_KEYS = ("parameters", "scene")


def jsonable(value):
    """``value`` as JSON-ready data: dicts with text keys, lists for tuples and numpy
    arrays, Python numbers for numpy scalars, text for paths, and ``None`` for infinite or
    NaN floats (JSON has neither)."""
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    if isinstance(value, np.generic):
        return jsonable(value.item())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, Path):
        return str(value)
    return value


def swelling_suppression(V_i, V_free, V_conf):
    """The paper's ``c = (dV_free - dV_conf) / dV_free * 100`` with ``dV = V - V_i`` (percent)."""
    dV_free = V_free - V_i
    if not dV_free > 0:
        raise ParameterError(f"swelling suppression needs a gel that swells freely (V_free - V_i = {dV_free:g} <= 0)")
    return float((dV_free - (V_conf - V_i)) / dV_free * 100.0)


def geometry_summary(report):
    """The record's entry of a :class:`~shapeopt_hydrogel.analysis.GeometryReport`
    (JSON-ready): what was checked and how close the deepest face came to its tolerance (the
    per-obstacle details stay in the report)."""
    depths = [(c.depth / c.tolerance, c.label) for c in report.obstacles
              if c.depth is not None and c.tolerance and c.tolerance > 0]
    worst, where = max(depths) if depths else (None, None)
    held = sorted({c.held for c in report.obstacles})
    return jsonable({"ok": report.ok, "held": held[0] if len(held) == 1 else held, "deepest_face": report.deepest_face,
                     "problems": list(report.problems), "faces_checked": int(report.faces_checked),
                     "elements_checked": int(report.elements_checked),
                     "self_intersecting": getattr(report, "self_intersecting", None),
                     "faces_beyond_tolerance": int(report.faces_beyond), "deepest_face_over_tolerance": worst,
                     "deepest_at": where, "centers_inside": len(report.centers_inside),
                     "inverted": None if report.inverted is None else len(report.inverted),
                     "degenerate": len(report.degenerate)})


@dataclass
class StageResult:
    """What one solver stage did.

    Attributes
    ----------
    name : str
        ``free`` or ``confined`` (or a scene's stage name).
    method : str
    converged : bool
    iterations : int
    criterion, message : str
        Why it stopped (a key of ``shapeopt.optimize.result.MESSAGES`` and its sentence).
    energy : float
    n_energy, n_gradient, n_hessian : int
        Evaluations.
    constraint_violation : float
    seconds : float
        Wall time of the stage.
    history : ndarray
        Energy after every accepted iteration (not written to summary.json).
    rejected_trials : int
        Trial steps the optimizer rejected (they left the energy's domain, inverted an
        element, ...), summed over the methods of a ``+``-joined chain.
    force, force_scale : float
        The final projected force (the KKT residual) and what ``gtol`` is relative to.
    gtol : float
        The force test the stage was run to.
    active_contacts : int
        Gel vertices on an obstacle at the end (active one-sided rows).
    min_multiplier : float or None
        Smallest contact multiplier (>= 0: every contact pushes).
    force_history, violation_history, active_history : ndarray
        Per accepted iteration, with ``history`` (written to the history CSV).
    """

    name: str
    method: str
    converged: bool
    iterations: int
    criterion: str
    message: str
    energy: float
    n_energy: int
    n_gradient: int
    n_hessian: int
    constraint_violation: float
    seconds: float
    history: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0))
    rejected_trials: int = 0
    force: float = float("nan")
    force_scale: float = float("nan")
    gtol: float = float("nan")
    active_contacts: int = 0
    min_multiplier: float | None = None
    force_history: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0))
    violation_history: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0))
    active_history: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0, dtype=int))

    @property
    def relative_force(self):
        """``force / force_scale``: what ``gtol`` bounds."""
        return self.force / self.force_scale if self.force_scale > 0 else float("inf")

    def to_json(self, histories=False):
        """The stage as JSON-ready data, with its relative force; the per-iteration
        :data:`HISTORIES` only when ``histories`` (a checkpoint needs them, a summary not)."""
        data = {f.name: getattr(self, f.name) for f in fields(self) if histories or f.name not in HISTORIES}
        data["relative_force"] = self.relative_force
        return jsonable(data)

    @classmethod
    def from_json(cls, data):
        """The stage :meth:`to_json` wrote (floats JSON could not hold, written as ``None``
        (or by earlier versions as ``"nan"``, ``"inf"``), are floats again; missing
        histories are empty)."""
        known = {f.name for f in fields(cls)}
        values = {k: v for k, v in data.items() if k in known}
        for name in ("energy", "constraint_violation", "seconds", "force", "force_scale", "gtol"):
            if name in values and not isinstance(values[name], (int, float)):
                values[name] = float("nan") if values[name] is None else float(values[name])
        for name in HISTORIES:
            values[name] = np.asarray(values.get(name, []), dtype=int if name == "active_history" else float)
        return cls(**values)

    def outcome(self):
        """``converged``, or what the stop was: ``NOT CONVERGED (stopped at round-off, gtol
        1e-10)`` (the force is above ``gtol`` but no step is measurable), ``NOT CONVERGED``."""
        if self.converged:
            return "converged"
        if self.criterion == "roundoff":
            return f"NOT CONVERGED (stopped at round-off, above gtol {self.gtol:.1e})"
        return "NOT CONVERGED"

    def status(self):
        """One line for a terminal table: iterations, time, converged or not and why, and the
        force residual."""
        return (f"{self.iterations} it, {self.seconds:.2f} s, {self.outcome()} ({self.criterion}), "
                f"force {self.relative_force:.1e} of its scale")


@dataclass
class RunRecord:
    """What one run produced (see the module docstring).

    Attributes
    ----------
    status : str
        ``"done"``, ``"failed"`` (``error`` says why), or ``"running"`` (a checkpoint's).
    V_i, V_free, V_conf : float or None
        Volumes of the reference, free and confined states (None for a state not solved).
    c : float or None
        Swelling suppression in percent (None without both equilibria).
    mesh_error : dict or None
        The estimated discretization error of ``c``
        (:meth:`~.mesh_error.MeshError.as_dict`: ``c_error`` in points of ``c``, the
        method, the partner mesh); None for a run that made no estimate.
    sensitivities : dict or None
        The derivatives of ``c`` with respect to the model's parameters
        (:meth:`~.sensitivities.Sensitivities.as_dict`), ``{"reason": ...}`` where the run
        could not have them, None where they were not asked for.
    stages : dict
        ``{name: StageResult}`` in the order they were solved.
    timings : dict
        Wall seconds per stage.
    geometry : dict
        ``{state: summary}`` of each state's geometric checks (:func:`geometry_summary`).
    untouched : list of str
        The obstacles the confined gel never touches.
    moved_beads : dict
        For tethered beads: where they were placed (``placed``), their displacements, the
        gel's force on each, contact areas and pressures (empty for fixed beads).
    closest_distance : float or None
        Smallest distance between two bead centres.
    seconds : float or None
        Wall time of the whole case (a sweep's).
    error, failure : str or None
        A failed run's error (``"Type: message"``) and what failed: ``"geometry"`` (a
        state failed its checks) or ``"error"``.
    worker : str or None
        ``host:pid`` of the process that ran it (a sweep's).
    identity : dict
        What the case is, ``{"parameters": ...}`` or ``{"scene": ...}`` (a sweep's).
    hash, version, grid, finished, attempts
        A sweep's bookkeeping: the record's name, the package version, the grid values that
        pick the case, when it finished and how many times it ran.
    """

    status: str = "done"
    V_i: float | None = None
    V_free: float | None = None
    V_conf: float | None = None
    c: float | None = None
    mesh_error: dict | None = None
    sensitivities: dict | None = None
    stages: dict = field(default_factory=dict)
    timings: dict = field(default_factory=dict)
    geometry: dict = field(default_factory=dict)
    untouched: list = field(default_factory=list)
    moved_beads: dict = field(default_factory=dict)
    closest_distance: float | None = None
    seconds: float | None = None
    error: str | None = None
    failure: str | None = None
    worker: str | None = None
    identity: dict = field(default_factory=dict)
    hash: str | None = None
    version: str | None = None
    grid: dict | None = None
    finished: str | None = None
    attempts: int | None = None

    @classmethod
    def of_run(cls, run):
        """The record of a :class:`~.pipeline.CaseRun`: its volumes, ``c`` when it has both
        equilibria of a gel that swells freely, its stages, timings (the run's own dict, so
        stages timed later appear), checks, untouched obstacles and moved beads."""
        from ..beads import closest_distance

        both = run.V_free is not None and run.V_conf is not None
        c = swelling_suppression(run.V_i, run.V_free, run.V_conf) if both and run.V_free > run.V_i else None
        placed = run.case.bead_centers
        moved = {"placed": np.asarray(placed).tolist(), **run.beads} if run.beads else {}
        spacing = None if run.bead_centers is None else closest_distance(run.bead_centers)
        mesh_error = None if run.mesh_error is None else run.mesh_error.as_dict()
        sensitivities = (None if run.sensitivities is None else {"reason": run.sensitivities}
                         if isinstance(run.sensitivities, str) else run.sensitivities.as_dict())
        return cls(V_i=run.V_i, V_free=run.V_free, V_conf=run.V_conf, c=c, mesh_error=mesh_error,
                   sensitivities=sensitivities,
                   stages=run.stages, timings=run.timings,
                   geometry={name: geometry_summary(report) for name, report in run.geometry.items()},
                   untouched=list(run.untouched), moved_beads=moved, closest_distance=spacing)

    @classmethod
    def failed(cls, error, seconds=None, worker=None):
        """The record of a run that raised ``error`` (a failed geometric check is told apart)."""
        from ..analysis import GeometryError

        return cls(status="failed", failure="geometry" if isinstance(error, GeometryError) else "error",
                   error=f"{type(error).__name__}: {error}", seconds=seconds, worker=worker)

    @property
    def last_stage(self):
        """The confined stage, else the last one solved (None without stages)."""
        if "confined" in self.stages:
            return self.stages["confined"]
        return next(reversed(self.stages.values()), None)

    @property
    def c_error(self):
        """The estimated discretization error of ``c`` in points (None: no estimate)."""
        return None if not self.mesh_error else self.mesh_error.get("c_error")

    @property
    def converged(self):
        """Whether every stage converged (None for a run that did not finish)."""
        return None if self.status != "done" else all(st.converged for st in self.stages.values())

    @property
    def not_converged(self):
        """``{stage: "criterion: message"}`` of the stages that did not converge."""
        return {k: f"{st.criterion}: {st.message}" for k, st in self.stages.items() if not st.converged}

    @property
    def criterion(self):
        """Why the last stage stopped, or what failed."""
        if self.status == "failed":
            return self.failure
        return None if self.last_stage is None else self.last_stage.criterion

    def to_json(self, histories=False):
        """The record as JSON-ready data: the fields, the last stage's ``criterion``,
        ``relative_force`` and ``iterations``, ``converged`` and ``not_converged``, each
        stage under ``solver`` (with its histories when ``histories``), and the sweep's
        bookkeeping where it is set."""
        last = self.last_stage
        data = {"status": self.status, "V_i": self.V_i, "V_free": self.V_free, "V_conf": self.V_conf, "c": self.c,
                "c_error": self.c_error, "mesh_error": self.mesh_error, "sensitivities": self.sensitivities,
                "converged": self.converged, "criterion": self.criterion,
                "relative_force": None if last is None else last.relative_force,
                "iterations": None if last is None else last.iterations, "closest_distance": self.closest_distance,
                "solver": {name: st.to_json(histories) for name, st in self.stages.items()},
                "not_converged": self.not_converged, "geometry": self.geometry,
                "untouched_obstacles": list(self.untouched), "moved_beads": self.moved_beads,
                "timings": self.timings, "seconds": self.seconds, "error": self.error, "worker": self.worker,
                **self.identity}
        data.update({key: getattr(self, key) for key in _CASE_KEYS if getattr(self, key) is not None})
        return jsonable(data)

    @classmethod
    def from_json(cls, data):
        """The record :meth:`to_json` wrote (or an earlier version's record: the keys it
        lacks keep their defaults)."""
        status = data.get("status", "done")
        return cls(status=status, V_i=data.get("V_i"), V_free=data.get("V_free"), V_conf=data.get("V_conf"),
                   c=data.get("c"), mesh_error=data.get("mesh_error"), sensitivities=data.get("sensitivities"),
                   stages={name: StageResult.from_json(st) for name, st in (data.get("solver") or {}).items()},
                   timings=dict(data.get("timings") or {}), geometry=dict(data.get("geometry") or {}),
                   untouched=list(data.get("untouched_obstacles") or []),
                   moved_beads=dict(data.get("moved_beads") or {}), closest_distance=data.get("closest_distance"),
                   seconds=data.get("seconds"), error=data.get("error"),
                   failure=data.get("criterion") if status == "failed" else None, worker=data.get("worker"),
                   identity={key: data[key] for key in _IDENTITY_KEYS if key in data},
                   **{key: data.get(key) for key in _CASE_KEYS})
