"""Checkpointed runs: a long solve saved every N iterations or S seconds, and resumed.

While a :class:`Checkpointer` is active (:func:`checkpointing`), every stage solved by
:func:`~.solver.solve_equilibrium` reports its accepted iterations to it, and it writes the
checkpoint file (one ``.npz``, atomically: a temporary file in the same directory, then
``os.replace``) when ``every`` iterations or seconds have passed since the last one: the
current unknowns, the active contacts, the optimizer's state (method, phase, energy, force,
step), the iteration and, once the free stage has finished, the free equilibrium and its
report.  The file sits beside the output directory (``.NAME.checkpoint.npz``, outside it,
since the directory is written whole at the end) and is removed when the run completes.

A resumed run (:func:`run_confinement_checkpointed`, :func:`run_scene_checkpointed`, or
``hydrogel confine|run --resume``) takes the finished free stage from the checkpoint and
starts the confined solve from the checkpointed vertices.  Warm starts are idempotent (a
start at an answer stays there), and the solve from the checkpoint converges to the same
equilibrium as the uninterrupted run: a checkpoint of the active-set phase (contacts on
their bounds) continues with the active set (``BarrierContact.resumes``), one of a barrier
phase finds its contacts again from the checkpointed state.  The Newton preconditioner is
not saved: the resumed solve factorizes again at its first step, so it takes other steps
than the interrupted solve would have.  Late in the solve that changes little (a 5-bead,
739-tetrahedron case resumed from each of its iterations 11-35 ended at the uninterrupted
c to 4e-12, from 29-32 to 8e-9: the equilibrium again, to the force test's precision);
from the barrier phase's first ten iterations the same case ended in other equilibria of
the contact problem (c -0.32 to +0.40 percentage points away, each converged and
geometrically checked): the path there decides which contacts the gel settles on.  (Those
figures were measured with the gel's rotation free; held, the default, the same case resumed
from iterations 5, 10 and 20 of its 21 ends at the uninterrupted c to 1e-10, which the tests
check.)
"""

import json
import time
from contextlib import contextmanager
from contextvars import ContextVar
from dataclasses import dataclass, fields
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from shapeopt.errors import ParameterError

from .output_dir import write_atomically
from .records import parameter_hash

__all__ = ["CheckpointError", "CheckpointPolicy", "Checkpointer", "Checkpoint", "checkpointing", "active_checkpointer",
           "checkpoint_path", "load_checkpoint", "run_confinement_checkpointed", "run_scene_checkpointed"]

_ACTIVE = ContextVar("shapeopt_hydrogel_checkpointer", default=None)

_HISTORIES = ("history", "force_history", "violation_history", "active_history")


class CheckpointError(ParameterError):
    """A checkpoint that cannot be used (another run's, or unreadable); the message says what to do."""


@dataclass(frozen=True)
class CheckpointPolicy:
    """When to write a checkpoint: every ``iterations`` accepted iterations and/or every
    ``seconds`` of wall time (whichever comes first)."""

    iterations: int = None
    seconds: float = None

    @classmethod
    def parse(cls, text, option="--checkpoint-every"):
        """``"N"`` (iterations) or ``"Ss"`` (seconds, e.g. ``"30s"``)."""
        text = str(text).strip()
        try:
            if text.endswith("s"):
                value = float(text[:-1])
                policy = cls(seconds=value)
            else:
                value = int(text)
                policy = cls(iterations=value)
        except ValueError:
            raise CheckpointError(f"{option} takes a number of iterations (e.g. 10) or of seconds (e.g. 30s), "
                                  f"got {text!r}") from None
        if not value > 0:
            raise CheckpointError(f"{option} must be positive, got {text!r}")
        return policy


def checkpoint_path(out_dir):
    """Where the checkpoint of a run writing ``out_dir`` lives: ``.NAME.checkpoint.npz``
    beside it (the output directory itself is written whole at the end)."""
    out = Path(out_dir).expanduser().resolve()
    return out.parent / f".{out.name}.checkpoint.npz"


def active_checkpointer():
    """The :class:`Checkpointer` of the run in this context, or None."""
    return _ACTIVE.get()


@contextmanager
def checkpointing(checkpointer):
    """Make ``checkpointer`` see every stage solved inside the block."""
    token = _ACTIVE.set(checkpointer)
    try:
        yield checkpointer
    finally:
        _ACTIVE.reset(token)


def _save_npz(path, arrays):
    """``arrays`` as ``path`` (npz), whole or not at all."""
    write_atomically(path, lambda f: np.savez(f, **arrays))


class Checkpointer:
    """Writes a run's checkpoint (see the module docstring).

    Parameters
    ----------
    path : str or Path
        The checkpoint file (:func:`checkpoint_path`).
    identity : dict
        What the run is (its resolved parameters, or its scene): a checkpoint is resumed
        only by the run with the same identity (its hash is stored).
    policy : CheckpointPolicy
    finished : dict, optional
        ``{stage name: (vertices, StageResult)}`` finished before (a resumed run's).
    offset : int
        Iterations done before the solve being checkpointed started (a resumed run's).
    resumed : Checkpoint, optional
        The checkpoint a resumed run started from: its stage gets the saved Newton state.
    """

    def __init__(self, path, identity, policy, finished=None, offset=0, resumed=None):
        self.path = Path(path)
        self.hash = parameter_hash(identity)
        self.policy = policy
        self.finished = dict(finished or {})
        self.offset = int(offset)
        self.written = 0
        self.resumed = resumed
        self._carry = None
        self._seeded = None
        # accepted iterations of the stage being solved (counted here: the methods of a
        # chain like lbfgs+newton each number their own from 0)
        self._count = 0
        self._last_iteration = 0
        self._last_time = time.perf_counter()

    def prepare(self, stage, optimizer):
        """Before ``stage`` is solved by ``optimizer``: the stage a resumed run was
        interrupted in gets the Newton state saved with its checkpoint (``optimizer.carry``:
        the first residual its forcing terms are relative to and its shift; the
        preconditioner is factorized again), so the resumed solve takes the steps the
        interrupted one would have taken instead of starting a new solve at a near answer."""
        resumed, self.resumed = self.resumed, None
        if resumed is None or resumed.stage != stage or not resumed.meta.get("newton"):
            return
        saved = resumed.meta["newton"]
        # the carry is valid for one target object: the key names this run's
        optimizer.carry["newton"] = {"key": (id(optimizer.target), *saved["key"]), "rhs0": saved["rhs0"],
                                     "rel_shift": saved["rel_shift"], "exact_was_convex": saved["exact_was_convex"],
                                     "preconditioner": None}
        self._seeded = stage

    def iteration(self, stage, state, carry=None):
        """An accepted iteration of ``stage`` (an ``OptimizeState``; ``carry``: the
        optimizer's, for its Newton state): saved when due."""
        self._count += 1
        if self._seeded == stage and state.active == 0 and carry is not None:
            # the start did not keep its contacts, so the solve went back to the barrier
            # phases: their final active-set phase starts afresh, not with the saved state
            carry.pop("newton", None)
        self._seeded = None
        newton = (carry or {}).get("newton") or {}
        self._carry = None if "key" not in newton else {
            "key": list(newton["key"][1:]), "rhs0": None if newton["rhs0"] is None else float(newton["rhs0"]),
            "rel_shift": float(newton["rel_shift"]), "exact_was_convex": bool(newton["exact_was_convex"])}
        now = time.perf_counter()
        policy = self.policy
        due = ((policy.iterations is not None and self._count - self._last_iteration >= policy.iterations)
               or (policy.seconds is not None and now - self._last_time >= policy.seconds))
        if due:
            self._last_iteration, self._last_time = self._count, now
            self.save(stage, state)

    def stage_finished(self, stage, mesh, result):
        """A finished stage: kept (the free equilibrium a resumed run reuses) and saved."""
        self.finished[stage] = (mesh.vertices.copy(), result)
        self._count = self._last_iteration = 0
        self._carry = None
        self._last_time = time.perf_counter()
        self.offset = 0
        self.save(stage, None)

    def save(self, stage, state):
        """Write the checkpoint now."""
        meta = {"format": 1, "hash": self.hash, "stage": stage,
                "saved": datetime.now(timezone.utc).isoformat(timespec="seconds"), "finished": {}}
        arrays = {}
        if state is not None:
            meta.update(iteration=self.offset + self._count, method=state.method, energy=float(state.energy),
                        force_norm=float(state.force_norm), step=float(state.step), active=int(state.active),
                        # the barrier phases replace the contacts by barrier energies: no row is active
                        phase="active set" if state.active > 0 else "barrier",
                        constraint_violation=float(state.constraint_violation), elapsed=float(state.time),
                        newton=self._carry)
            arrays["x"] = np.asarray(state.x, dtype=float).copy()
        for name, (vertices, result) in self.finished.items():
            scalars = {f.name: getattr(result, f.name) for f in fields(result) if f.name not in _HISTORIES}
            meta["finished"][name] = _plain(scalars)
            arrays[f"{name}.vertices"] = vertices
            for h in _HISTORIES:
                arrays[f"{name}.{h}"] = np.asarray(getattr(result, h))
        arrays["meta"] = np.array(json.dumps(meta))
        _save_npz(self.path, arrays)
        self.written += 1

    def remove(self):
        """The run is complete: its checkpoint goes."""
        self.path.unlink(missing_ok=True)


def _plain(d):
    return {k: (v.item() if isinstance(v, np.generic) else v) for k, v in d.items()}


@dataclass
class Checkpoint:
    """A checkpoint read back (:func:`load_checkpoint`).

    ``stage`` is the stage it was taken in, ``iteration`` its accepted iterations, ``x`` the
    unknowns then (None when it was taken at the end of a stage), ``finished``
    ``{stage: (vertices, StageResult)}``, ``meta`` everything else it recorded.
    """

    stage: str
    iteration: int
    x: np.ndarray
    finished: dict
    meta: dict


def load_checkpoint(path, identity):
    """Read the checkpoint at ``path`` for the run ``identity`` (see :class:`Checkpointer`).
    Returns None if there is none; raises :class:`CheckpointError` for another run's or an
    unreadable one."""
    from .results import StageResult

    path = Path(path)
    if not path.is_file():
        return None
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
        meta = json.loads(str(arrays["meta"]))
    except (OSError, ValueError, KeyError) as err:
        raise CheckpointError(f"the checkpoint {path} cannot be read ({err}): delete it and run without "
                              f"--resume") from None
    if meta.get("hash") != parameter_hash(identity):
        raise CheckpointError(f"the checkpoint {path} is of a run with other parameters (or another version): "
                              f"resume with that run's options, or delete it to start afresh")
    finished = {}
    for name, scalars in meta["finished"].items():
        histories = {h: arrays[f"{name}.{h}"] for h in _HISTORIES}
        finished[name] = (arrays[f"{name}.vertices"], StageResult(**scalars, **histories))
    return Checkpoint(meta["stage"], int(meta.get("iteration", 0)), arrays.get("x"), finished, meta)


def _confined_start(checkpoint, shape, stage="confined"):
    """The vertex positions the resumed ``stage`` starts from (None: from the reference)."""
    if checkpoint is None or checkpoint.stage != stage or checkpoint.x is None:
        return None
    if checkpoint.x.size != int(np.prod(shape)):
        raise CheckpointError("the checkpoint holds unknowns besides the gel's vertices (movable beads?), which "
                              "a resumed run cannot restore yet: run without --resume")
    return checkpoint.x.reshape(shape)


def run_confinement_checkpointed(params, out_dir, every, resume=False, progress=True, **options):
    """:func:`~.protocol.run_confinement` with a checkpoint every ``every`` (a
    :class:`CheckpointPolicy` or its text: ``"10"`` iterations, ``"30s"``), resumed from the
    checkpoint of an interrupted run of the same ``params`` when ``resume`` is true (a run
    without one starts afresh).  Returns ``(result, checkpoint or None)``: the checkpoint it
    resumed from."""
    from .model import reference_ball
    from .protocol import run_confinement

    policy = every if isinstance(every, CheckpointPolicy) else CheckpointPolicy.parse(every or "10")
    path = checkpoint_path(out_dir)
    identity = params.as_dict()
    checkpoint = load_checkpoint(path, identity) if resume else None
    kwargs = {}
    if checkpoint is not None and "free" in checkpoint.finished:
        # the seeded generator gives the reference again; the free equilibrium comes from the checkpoint
        reference = reference_ball(params)
        vertices, stage = checkpoint.finished["free"]
        if vertices.shape != reference.vertices.shape:
            raise CheckpointError(f"the checkpoint {path} does not fit this mesh: delete it and run without --resume")
        kwargs["free"] = (reference, reference.with_vertices(vertices), stage)
        start = _confined_start(checkpoint, reference.vertices.shape)
        if start is not None:
            kwargs["start"] = start
    finished = {} if checkpoint is None else {k: v for k, v in checkpoint.finished.items()}
    offset = checkpoint.iteration if "start" in kwargs else 0
    checkpointer = Checkpointer(path, identity, policy, finished, offset, resumed=checkpoint if offset else None)
    with checkpointing(checkpointer):
        result = run_confinement(params, out_dir=out_dir, progress=progress, reuse_free=False, **kwargs, **options)
    checkpointer.remove()
    return result, checkpoint


def run_scene_checkpointed(scene, every, resume=False, out_dir=None, progress=True):
    """:func:`~shapeopt_hydrogel.scene.run_scene` with checkpoints (see
    :func:`run_confinement_checkpointed`).  Returns ``(result, checkpoint or None)``."""
    from dataclasses import replace

    from ..progress import StageProgress
    from ..scene.build import build_case
    from ..scene.run import output_directory
    from ..study.output_dir import check_output_directory
    from .analyze import swelling_suppression
    from .pipeline import run_case
    from .results import SceneResult

    started = time.perf_counter()
    policy = every if isinstance(every, CheckpointPolicy) else CheckpointPolicy.parse(every or "10")
    out = output_directory(scene, out_dir)
    check_output_directory(out, "output directory")
    path = checkpoint_path(out)
    identity = {"scene": scene.data}
    checkpoint = load_checkpoint(path, identity) if resume else None
    timings = {}
    with StageProgress("build", None, progress) as bar:
        case, built = build_case(scene, progress)
    timings["build"] = bar.seconds
    offset = 0
    if checkpoint is not None:
        if "free" in checkpoint.finished and case.free:
            vertices, stage = checkpoint.finished["free"]
            case = replace(case, free_state=(case.reference.with_vertices(vertices), stage))
        start = _confined_start(checkpoint, case.reference.vertices.shape)
        if start is not None:
            case = replace(case, confined_start=start)
            offset = checkpoint.iteration

    def result(run):
        c = (swelling_suppression(run.V_i, run.V_free, run.V_conf)
             if run.free is not None and run.V_free > run.V_i else None)
        return SceneResult(scene, out, case.reference, run.free, run.confined, case.bead_centers, run.V_i,
                           run.V_free, run.V_conf, c, run.stages, run.analysis, run.timings, built=built,
                           geometry=run.geometry, untouched=run.untouched)

    finished = {} if checkpoint is None else dict(checkpoint.finished)
    checkpointer = Checkpointer(path, identity, policy, finished, offset, resumed=checkpoint if offset else None)
    with checkpointing(checkpointer):
        res = run_case(case, result, out, progress, timings, started)
    checkpointer.remove()
    return res, checkpoint
