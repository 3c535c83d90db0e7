"""Checkpointed runs: interrupted (or killed outright) and resumed, they end where an
uninterrupted run ends, to 1e-10; parameter runs and scenes alike, checkpointed or not, give
the same result."""

import json
import os
import signal
import subprocess
import sys
import time

import meshio
import numpy as np
import pytest

from shapeopt_hydrogel.cli import main
from shapeopt_hydrogel.scene import parse_scene, run_scene
from shapeopt_hydrogel.study import ConfinementParameters, run_confinement
from shapeopt_hydrogel.study import checkpoint as checkpoint_module
from shapeopt_hydrogel.study.checkpoint import CheckpointError, CheckpointPolicy, checkpoint_path, load_checkpoint

TINY = dict(beads=5, mesh_size=0.5, surface_mesh_size=0.3, image_resolution=16, error_estimate="none", sensitivities=False)
TINY_ARGS = ["--error-estimate", "none", "--no-sensitivities", "--beads", "5", "--mesh-size", "0.5", "--surface-mesh-size", "0.3", "--image-resolution", "16",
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
        run_confinement(params, out_dir=out, checkpoint_every="1", outputs=("summary",), progress=False)
    monkeypatch.undo()
    assert not out.exists()  # nothing written, only the checkpoint beside it
    saved = load_checkpoint(checkpoint_path(out), params.identity())
    assert (saved.stage, saved.iteration, saved.meta["phase"]) == ("confined", stop, phase)
    assert "free" in saved.finished and saved.x.shape == (uninterrupted.confined.vertices.size,)
    result = run_confinement(params, out_dir=out, checkpoint_every="1", resume=True, outputs=("summary",),
                             progress=False)
    resumed = result.resumed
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
        run_confinement(ConfinementParameters(**TINY), out_dir=out, checkpoint_every="2", outputs=(), progress=False)
    monkeypatch.undo()
    with pytest.raises(CheckpointError, match="other parameters"):
        run_confinement(ConfinementParameters(**{**TINY, "beads": 6}), out_dir=out, checkpoint_every="2",
                        resume=True, outputs=(), progress=False)


@pytest.mark.benchmark  # 22 s on 2 cores; an interrupted run resuming to the same answer is also tested above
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
                    stage = load_checkpoint(path, ConfinementParameters(**TINY).identity())
                except CheckpointError:  # np.load of a file replaced while it reads
                    stage = None
                # (past the barrier phase's first ten iterations, a resume from which could
                # end in another equilibrium of the contact problem, and before the run's end
                # at 21)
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


SCENE = """name = "tiny"
[gel]
mesh_size = 0.5
surface_mesh_size = 0.3
[beads]
count = {count}
radius = 0.7
{tether}
[output]
free_reference = true
write = ["summary", "beads"]
error_estimate = "none"
sensitivities = false
"""


def _run_bookkeeping_aside(summary):
    """A summary without what differs between two runs of the same case: wall times."""
    if isinstance(summary, dict):
        return {k: _run_bookkeeping_aside(v) for k, v in summary.items() if k not in ("timings", "seconds")}
    return summary


def test_a_checkpointed_scene_with_tethered_beads_reports_the_moved_beads(tmp_path):
    scene = parse_scene(SCENE.format(count=4, tether="stiffness = 2.0"))
    plain = run_scene(scene, out_dir=tmp_path / "plain", progress=False)
    checkpointed = run_scene(scene, out_dir=tmp_path / "checkpointed", progress=False, checkpoint_every="3")
    assert checkpointed.resumed is None and not checkpoint_path(tmp_path / "checkpointed").exists()
    plain_summary, summary = (json.loads((tmp_path / name / "summary.json").read_text())
                              for name in ("plain", "checkpointed"))
    assert _run_bookkeeping_aside(summary) == _run_bookkeeping_aside(plain_summary)
    # the beads are where the solve moved them, in the result, the summary and beads.vtu
    placed = np.asarray(checkpointed.moved_beads["placed"])
    moved = placed + np.asarray(checkpointed.moved_beads["displacements"])
    assert np.linalg.norm(moved - placed, axis=1).min() > 1e-3
    np.testing.assert_array_equal(checkpointed.bead_centers, plain.bead_centers)
    np.testing.assert_allclose(checkpointed.bead_centers, moved, atol=1e-14)
    np.testing.assert_allclose(summary["beads"]["centers"], moved, atol=1e-14)
    np.testing.assert_allclose(meshio.read(tmp_path / "checkpointed" / "beads.vtu").points, moved, atol=1e-14)


@pytest.mark.benchmark  # 19 s on 2 cores; a run interrupted and resumed is also tested above, for both phases
def test_a_scene_interrupted_and_resumed_ends_where_the_uninterrupted_scene_ends(tmp_path, monkeypatch):
    scene = parse_scene(SCENE.format(count=5, tether=""))
    whole = run_scene(scene, out_dir=tmp_path / "whole", progress=False)
    stop = whole.stages["confined"].iterations - 2  # in the active-set phase
    out = tmp_path / "run"
    _interrupt_at(monkeypatch, stop)
    with pytest.raises(Interrupted):
        run_scene(scene, out_dir=out, progress=False, checkpoint_every="1")
    monkeypatch.undo()
    result = run_scene(scene, out_dir=out, progress=False, checkpoint_every="1", resume=True)
    assert (result.resumed.stage, result.resumed.iteration) == ("confined", stop)
    assert not checkpoint_path(out).exists()
    assert abs(result.c - whole.c) < 1e-10
    assert np.abs(result.confined.vertices - whole.confined.vertices).max() < 1e-10
    assert result.free.vertices.tobytes() == whole.free.vertices.tobytes()
    assert set(result.record.geometry) == {"free", "confined"}
    # tethered beads are unknowns of their own, which a checkpoint cannot give back yet
    tethered = parse_scene(SCENE.format(count=4, tether="stiffness = 2.0"))
    _interrupt_at(monkeypatch, 3)
    with pytest.raises(Interrupted):
        run_scene(tethered, out_dir=tmp_path / "tethered", progress=False, checkpoint_every="1")
    monkeypatch.undo()
    with pytest.raises(CheckpointError, match="movable beads"):
        run_scene(tethered, out_dir=tmp_path / "tethered", progress=False, resume=True)
