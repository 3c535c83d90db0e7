"""Checkpointed runs: a long solve saved every N iterations or S seconds, and resumed.

A run given :class:`CheckpointOptions` (``run_case(..., checkpoint=...)``; ``checkpoint_every``
and ``resume`` of :func:`~.protocol.run_confinement` and of a scene file's run; ``hydrogel
confine|run --checkpoint-every N --resume``) hands a :class:`Checkpointer` to every stage it solves
(:func:`~.solver.solve_equilibrium`), which reports its accepted iterations to it; the
checkpointer writes the checkpoint file (one ``.npz``, atomically: a temporary file in the
same directory, then ``os.replace``) when ``every`` iterations or seconds have passed since
the last one: the current unknowns, the active contacts, the optimizer's state (method,
phase, energy, force, step), the iteration and, once the free stage has finished, the free
equilibrium and its report (a :class:`~.record.RunRecord` of the finished stages, with
their histories).  The file sits beside the output directory (``.NAME.checkpoint.npz``,
outside it, since the directory is written whole at the end) and is removed when the run
completes.

A resumed run (:meth:`CheckpointOptions.start`, for any case) takes the finished free stage
from the checkpoint and starts the confined solve from the checkpointed vertices.  Warm
starts are idempotent (a start at an answer stays there), and the solve from the checkpoint
converges to the same equilibrium as the uninterrupted run: a checkpoint of the active-set
phase (contacts on their bounds) whose force is already small against the gradient its
contacts balance (``BarrierContact.RESUME_FORCE``) continues with the active set
(``BarrierContact.resumes``) and the saved Newton state; one taken earlier in that phase, or
in a barrier phase, finds its contacts again from the checkpointed state by the barrier.  The Newton preconditioner is not saved: the resumed solve factorizes
again at its first step, so it takes other steps than the interrupted solve would have.
Late in the solve that changes little; from the barrier phase's first iterations a resumed
run may end in another equilibrium of the contact problem (converged and geometrically
checked): the path there decides which contacts the gel settles on.
"""

import json
import time
from dataclasses import dataclass, replace
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from shapeopt.errors import ParameterError

from .output_dir import write_atomically
from .record import RunRecord
from .records import parameter_hash

__all__ = ["CheckpointError", "CheckpointPolicy", "CheckpointOptions", "Checkpointer", "Checkpoint", "checkpoint_path",
           "load_checkpoint"]

# the layout of the checkpoint file; another one is refused
_FORMAT = 2


class CheckpointError(ParameterError):
    """A checkpoint that cannot be used (another run's, or unreadable); the message says what to do."""


@dataclass(frozen=True)
class CheckpointPolicy:
    """When to write a checkpoint: every ``iterations`` accepted iterations and/or every
    ``seconds`` of wall time (whichever comes first)."""

    iterations: int | None = None
    seconds: float | None = None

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


@dataclass(frozen=True)
class CheckpointOptions:
    """How a run is checkpointed: where (``path``), for which run (``identity``: its
    resolved parameters or its scene; a checkpoint is resumed only by the run with the same
    identity), when (``policy``), and whether it resumes from the checkpoint an interrupted
    run left there (``resume``; a run without one starts afresh)."""

    path: Path
    identity: dict
    policy: CheckpointPolicy
    resume: bool = False

    @classmethod
    def of(cls, out_dir, identity, every=None, resume=False):
        """The options of a run writing ``out_dir`` that checkpoints ``every`` (a
        :class:`CheckpointPolicy` or its text: ``"10"`` iterations, ``"30s"``; default 10
        iterations when only ``resume`` is asked), or None when neither is asked."""
        if every is None and not resume:
            return None
        if out_dir is None:
            raise CheckpointError("a checkpoint is written beside the output directory: give the run an out_dir, "
                                  "or leave checkpoint_every and resume out")
        policy = every if isinstance(every, CheckpointPolicy) else CheckpointPolicy.parse(every or "10")
        return cls(checkpoint_path(out_dir), identity, policy, bool(resume))

    def start(self, case):
        """Begin the run of ``case``: with ``resume`` and a checkpoint of this run, the case
        takes its finished free stage (``free_state``) and starts the confined solve from
        its vertices (``confined_start``).  Returns ``(case, Checkpointer, Checkpoint or
        None)``: the case to run, what checkpoints it, and the checkpoint resumed from."""
        checkpoint = load_checkpoint(self.path, self.identity) if self.resume else None
        offset = 0
        if checkpoint is not None:
            changes = {}
            if "free" in checkpoint.finished and case.free:
                vertices, stage = checkpoint.finished["free"]
                if vertices.shape != case.reference.vertices.shape:
                    raise CheckpointError(f"the checkpoint {self.path} does not fit this mesh: delete it and run "
                                          f"without --resume")
                # checked again by the run: a state is reported only with its geometric check
                changes.update(free_state=(case.reference.with_vertices(vertices), stage), free_geometry=None)
            start = _confined_start(checkpoint, case.reference.vertices.shape)
            if start is not None:
                changes["confined_start"] = start
                offset = checkpoint.iteration
            case = replace(case, **changes)
        finished = {} if checkpoint is None else dict(checkpoint.finished)
        checkpointer = Checkpointer(self.path, self.identity, self.policy, finished, offset,
                                    resumed=checkpoint if offset else None)
        return case, checkpointer, checkpoint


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

    def keep(self, stage, mesh, result):
        """A stage this run did not solve (a free equilibrium this process kept, or a sweep's
        shared one): saved with the finished stages, so a resumed run need not solve it."""
        self.finished.setdefault(stage, (mesh.vertices.copy(), result))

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
        meta = {"format": _FORMAT, "hash": self.hash, "stage": stage,
                "saved": datetime.now(timezone.utc).isoformat(timespec="seconds")}
        arrays = {}
        if state is not None:
            meta.update(iteration=self.offset + self._count, method=state.method, energy=float(state.energy),
                        force_norm=float(state.force_norm), step=float(state.step), active=int(state.active),
                        # the barrier phases replace the contacts by barrier energies: no row is active
                        phase="active set" if state.active > 0 else "barrier",
                        constraint_violation=float(state.constraint_violation), elapsed=float(state.time),
                        newton=self._carry)
            arrays["x"] = np.asarray(state.x, dtype=float).copy()
        stages = {name: result for name, (_, result) in self.finished.items()}
        meta["record"] = RunRecord(status="running", stages=stages).to_json(histories=True)
        for name, (vertices, _) in self.finished.items():
            arrays[f"{name}.vertices"] = vertices
        arrays["meta"] = np.array(json.dumps(meta))
        _save_npz(self.path, arrays)
        self.written += 1

    def remove(self):
        """The run is complete: its checkpoint goes."""
        self.path.unlink(missing_ok=True)


@dataclass
class Checkpoint:
    """A checkpoint read back (:func:`load_checkpoint`).

    ``stage`` is the stage it was taken in, ``iteration`` its accepted iterations, ``x`` the
    unknowns then (None when it was taken at the end of a stage), ``finished``
    ``{stage: (vertices, StageResult)}``, ``meta`` everything else it recorded.
    """

    stage: str
    iteration: int
    x: np.ndarray | None
    finished: dict
    meta: dict


def load_checkpoint(path, identity):
    """Read the checkpoint at ``path`` for the run ``identity`` (see :class:`Checkpointer`).
    Returns None if there is none; raises :class:`CheckpointError` for another run's or an
    unreadable one."""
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
    if meta.get("format") != _FORMAT:
        raise CheckpointError(f"the checkpoint {path} was written by another version of the program: delete it and "
                              f"run without --resume")
    if meta.get("hash") != parameter_hash(identity):
        raise CheckpointError(f"the checkpoint {path} is of a run with other parameters (or another version): "
                              f"resume with that run's options, or delete it to start afresh")
    stages = RunRecord.from_json(meta["record"]).stages
    finished = {name: (arrays[f"{name}.vertices"], stage) for name, stage in stages.items()}
    return Checkpoint(meta["stage"], int(meta.get("iteration", 0)), arrays.get("x"), finished, meta)


def _confined_start(checkpoint, shape, stage="confined"):
    """The vertex positions the resumed ``stage`` starts from (None: from the reference)."""
    if checkpoint is None or checkpoint.stage != stage or checkpoint.x is None:
        return None
    if checkpoint.x.size != int(np.prod(shape)):
        raise CheckpointError("the checkpoint holds unknowns besides the gel's vertices (movable beads?), which "
                              "a resumed run cannot restore yet: run without --resume")
    return checkpoint.x.reshape(shape)
