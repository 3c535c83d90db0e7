"""Checkpointed runs: interrupted (or killed outright) and resumed, they end where an
uninterrupted run ends, to 1e-10."""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from shapeopt_hydrogel.cli import main
from shapeopt_hydrogel.study import ConfinementParameters, run_confinement
from shapeopt_hydrogel.study import checkpoint as checkpoint_module
from shapeopt_hydrogel.study.checkpoint import (
    CheckpointError,
    CheckpointPolicy,
    checkpoint_path,
    load_checkpoint,
    run_confinement_checkpointed,
)

TINY = dict(beads=5, mesh_size=0.5, surface_mesh_size=0.3, image_resolution=16)
TINY_ARGS = ["--beads", "5", "--mesh-size", "0.5", "--surface-mesh-size", "0.3", "--image-resolution", "16",
             "--quiet"]


class Interrupted(Exception):
    """Stands in for a crash at a chosen iteration."""


@pytest.fixture(scope="module")
def uninterrupted():
    return run_confinement(ConfinementParameters(**TINY), progress=False, outputs=(), reuse_free=False)


def _interrupt_at(monkeypatch, iteration):
    real = checkpoint_module.Checkpointer.iteration

    def crashing(self, stage, state, carry=None):
        real(self, stage, state, carry)
        if stage == "confined" and self._count >= iteration:
            raise Interrupted()

    monkeypatch.setattr(checkpoint_module.Checkpointer, "iteration", crashing)


def test_the_policy_reads_iterations_or_seconds():
    assert CheckpointPolicy.parse("10") == CheckpointPolicy(iterations=10)
    assert CheckpointPolicy.parse("30s") == CheckpointPolicy(seconds=30.0)
    for bad in ("0", "ten", "-5s"):
        with pytest.raises(CheckpointError, match="--checkpoint-every"):
            CheckpointPolicy.parse(bad)


@pytest.mark.parametrize("phase", ["barrier", "active set"])
def test_a_run_interrupted_and_resumed_ends_where_the_uninterrupted_run_ends(tmp_path, monkeypatch, uninterrupted,
                                                                             phase):
    params = ConfinementParameters(**TINY)
    total = uninterrupted.stages["confined"].iterations
    # the barrier phases find the contacts; the last iterations are the active set's
    stop = 10 if phase == "barrier" else total - 1
    out = tmp_path / "run"
    _interrupt_at(monkeypatch, stop)
    with pytest.raises(Interrupted):
        run_confinement_checkpointed(params, out, "1", outputs=("summary",), progress=False)
    monkeypatch.undo()
    assert not out.exists()  # nothing written, only the checkpoint beside it
    saved = load_checkpoint(checkpoint_path(out), params.as_dict())
    assert (saved.stage, saved.iteration, saved.meta["phase"]) == ("confined", stop, phase)
    assert "free" in saved.finished and saved.x.shape == (uninterrupted.confined.vertices.size,)
    result, resumed = run_confinement_checkpointed(params, out, "1", resume=True, outputs=("summary",),
                                                   progress=False)
    assert resumed.iteration == stop and not checkpoint_path(out).exists()
    stage = result.stages["confined"]
    assert stage.converged
    # a checkpoint with its contacts on their bounds continues with the active set (a
    # couple of steps); one of a barrier phase finds its contacts again
    if phase == "active set":
        assert stage.method == "newton" and stage.iterations <= total - stop + 1
    else:
        assert "barrier" in stage.method
    assert abs(result.c - uninterrupted.c) < 1e-10
    assert np.abs(result.confined.vertices - uninterrupted.confined.vertices).max() < 1e-10
    assert result.free.vertices.tobytes() == uninterrupted.free.vertices.tobytes()
    assert json.loads((out / "summary.json").read_text())["c"] == pytest.approx(result.c, abs=0)


def test_another_runs_checkpoint_is_refused(tmp_path, monkeypatch):
    out = tmp_path / "run"
    _interrupt_at(monkeypatch, 5)
    with pytest.raises(Interrupted):
        run_confinement_checkpointed(ConfinementParameters(**TINY), out, "2", outputs=(), progress=False)
    monkeypatch.undo()
    with pytest.raises(CheckpointError, match="other parameters"):
        run_confinement_checkpointed(ConfinementParameters(**{**TINY, "beads": 6}), out, "2", resume=True,
                                     outputs=(), progress=False)


def test_hydrogel_confine_killed_outright_resumes_to_the_uninterrupted_answer(tmp_path, uninterrupted, capsys):
    out = tmp_path / "run"
    path = checkpoint_path(out)
    command = [sys.executable, "-m", "shapeopt_hydrogel.cli", "confine", *TINY_ARGS, "--checkpoint-every", "1",
               "--out", str(out)]
    process = subprocess.Popen(command, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    stage = None
    try:
        deadline = time.monotonic() + 60
        while process.poll() is None and time.monotonic() < deadline:
            if path.exists():
                try:
                    stage = load_checkpoint(path, ConfinementParameters(**TINY).as_dict())
                except CheckpointError:  # np.load of a file replaced while it reads
                    stage = None
                # (past the barrier phase's first ten iterations, a resume from which could
                # end in another equilibrium, see shapeopt_hydrogel.study.checkpoint, and
                # before the run's end at 21)
                if stage is not None and stage.stage == "confined" and stage.iteration >= 12:
                    break
            time.sleep(0.02)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
        process.wait()
    assert stage is not None and stage.stage == "confined", "the run finished before it could be killed"
    assert not out.exists()
    capsys.readouterr()
    assert main(["confine", *TINY_ARGS, "--checkpoint-every", "1", "--resume", "--out", str(out)]) == 0
    assert "resumed from the checkpoint of the confined stage" in capsys.readouterr().err
    summary = json.loads((out / "summary.json").read_text())
    assert abs(summary["c"] - uninterrupted.c) < 1e-10
    assert not path.exists()
