"""Sweeps over a grid on dask.distributed: records, resume after SIGKILL, failed cases."""

import csv
import json
import os
import signal
import subprocess
import sys
import time

import pytest

from shapeopt.errors import ParameterError
from shapeopt_hydrogel.cli import main
from shapeopt_hydrogel.study import ConfinementParameters, run_sweep
from shapeopt_hydrogel.study import grid as grid_module
from shapeopt_hydrogel.study.output_dir import OutputDirectoryError
from shapeopt_hydrogel.study.grid import grid_cases, parse_values
from shapeopt_hydrogel.study.record import RunRecord
from shapeopt_hydrogel.study.records import check_sweep_directory, parameter_hash, read_records, write_record

TINY = dict(mesh_size=0.5, surface_mesh_size=0.3, image_resolution=16, contact="vertices", error_estimate="none", sensitivities=False)
# the sweep's machinery, not the contact: held at the vertices, the faster model on this coarse mesh
TINY_ARGS = ["--error-estimate", "none", "--no-sensitivities", "--mesh-size", "0.5", "--surface-mesh-size", "0.3", "--image-resolution", "16", "--contact", "vertices",
             "--quiet"]
# 6 cases: 3 bead counts x 2 seeds (two meshes, so two free equilibria; six packings)
GRID_ARGS = ["--bead-counts", "4:6:1", "--seeds", "0,1"]


def _rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_values_ranges_and_the_grid():
    assert parse_values("5:40:5", int, "--bead-counts") == [5, 10, 15, 20, 25, 30, 35, 40]
    assert parse_values("0.3:0.5:0.1", float, "--bead-radii") == [0.3, 0.4, 0.5]
    assert parse_values("5,10, 20", int, "--bead-counts") == [5, 10, 20]
    with pytest.raises(ParameterError, match="--seeds"):
        parse_values("a,b", int, "--seeds")
    cases = grid_cases(ConfinementParameters(**TINY), beads=[4, 5], seed="0:2:1")
    assert [c.grid for c in cases][:3] == [{"beads": 4, "seed": 0}, {"beads": 4, "seed": 1}, {"beads": 4, "seed": 2}]
    assert len({c.hash for c in cases}) == 6
    # the hash is of every resolved parameter (and the version): the same case, the same name
    again = grid_cases(ConfinementParameters(**TINY), beads=[4], seed=[0])[0]
    assert again.hash == cases[0].hash == parameter_hash(cases[0].parameters.identity())
    assert parameter_hash(cases[0].parameters.identity(), version="0.0.0") != cases[0].hash
    with pytest.raises(ParameterError, match="--networks"):
        grid_cases(ConfinementParameters(**TINY), network=["rubber"])


def test_records_are_whole_and_a_sweep_directory_accumulates(tmp_path):
    out = tmp_path / "sweep"
    write_record(out, RunRecord(hash="abc", c=1.5))
    (out / "records" / ".abc.json.1234.tmp").write_text('{"hash": "ab')  # a write a kill cut short
    (out / "records" / "def.json").write_text("{not json")                 # edited by hand
    assert read_records(out) == {"abc": RunRecord(hash="abc", c=1.5)}
    assert sorted(p.name for p in (out / "records").iterdir()) == ["abc.json", "def.json"]
    assert check_sweep_directory(out) == out
    (out / "notes.txt").write_text("mine")
    with pytest.raises(OutputDirectoryError, match="notes.txt"):
        check_sweep_directory(out)


def test_a_foreign_directory_is_one_line_and_exit_2(tmp_path, capsys):
    (tmp_path / "mine.txt").write_text("x")
    assert main(["sweep", *GRID_ARGS, *TINY_ARGS, "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "mine.txt" in err and "no sweep writes" in err


@pytest.mark.benchmark  # 28 s on 2 cores; a sweep on a cluster is also test_sweep_scheduler.py's
def test_six_cases_on_a_local_cluster_give_six_records_and_the_table(tmp_path, capsys):
    out = tmp_path / "sweep"
    assert main(["sweep", *GRID_ARGS, *TINY_ARGS, "--jobs", "2", "--out", str(out)]) == 0
    records = read_records(out)
    assert len(records) == 6 and all(r.status == "done" and r.converged for r in records.values())
    rows = _rows(out / "sweep.csv")
    assert len(rows) == 6 and {(r["beads"], r["seed"]) for r in rows} == {(n, s) for n in "456" for s in "01"}
    assert {"sweep.csv", "sweep.png", "summary.json", "records"} <= {p.name for p in out.iterdir()}
    record = json.loads(next((out / "records").iterdir()).read_text())
    assert {"parameters", "c", "V_i", "V_free", "V_conf", "solver", "timings", "version"} <= set(record)
    assert record["parameters"]["mesh_size"] == 0.5 and record["solver"]["confined"]["converged"]
    # the same c as one confine run of the case
    from shapeopt_hydrogel.study import run_confinement

    case = next(r for r in records.values() if r.grid == {"beads": 5, "seed": 0})
    alone = run_confinement(ConfinementParameters(**case.identity["parameters"]), progress=False, outputs=())
    assert case.c == pytest.approx(alone.c, abs=1e-10)
    # again: nothing runs, nothing is rewritten
    stamps = {p.name: p.stat().st_mtime_ns for p in (out / "records").iterdir()}
    capsys.readouterr()
    assert main(["sweep", *GRID_ARGS, *TINY_ARGS, "--jobs", "2", "--out", str(out)]) == 0
    assert "0 run now, 6 finished before" in capsys.readouterr().out
    assert stamps == {p.name: p.stat().st_mtime_ns for p in (out / "records").iterdir()}


def test_a_case_that_raises_is_recorded_and_the_others_go_on(tmp_path, monkeypatch, capsys):
    real = grid_module.parameter_case

    def flaky(params, **shared):
        if params.beads == 5:
            raise RuntimeError("the solver exploded for N_b = 5")
        return real(params, **shared)

    monkeypatch.setattr(grid_module, "parameter_case", flaky)
    out = tmp_path / "sweep"
    result = run_sweep([4, 5, 6], ConfinementParameters(**TINY), jobs=1, out_dir=out, progress=False)
    by_beads = {r["beads"]: r for r in result.rows}
    assert by_beads[5]["status"] == "failed" and "the solver exploded for N_b = 5" in by_beads[5]["error"]
    assert by_beads[4]["status"] == by_beads[6]["status"] == "done" and by_beads[6]["c"] > by_beads[4]["c"] > 0
    assert [r["status"] for r in _rows(out / "sweep.csv")] == ["done", "failed", "done"]
    # a rerun leaves the failed case alone; --retry-failed runs it (and only it) again
    again = run_sweep([4, 5, 6], ConfinementParameters(**TINY), jobs=1, out_dir=out, progress=False)
    assert (again.ran, again.skipped) == (0, 3)
    monkeypatch.setattr(grid_module, "parameter_case", real)
    assert main(["sweep", "--bead-counts", "4,5,6", *TINY_ARGS, "--jobs", "1", "--retry-failed",
                 "--out", str(out)]) == 0
    assert "1 run now, 2 finished before" in capsys.readouterr().out
    records = read_records(out)
    retried = next(r for r in records.values() if r.grid == {"beads": 5})
    assert retried.status == "done" and retried.attempts == 2


@pytest.mark.benchmark  # 33 s on 2 cores; resuming is also test_sweep_checkpoint.py's
def test_a_sweep_killed_outright_resumes_without_rerunning_a_finished_case(tmp_path, capsys):
    out = tmp_path / "sweep"
    command = [sys.executable, "-m", "shapeopt_hydrogel.cli", "sweep", *GRID_ARGS, *TINY_ARGS, "--jobs", "2",
               "--out", str(out)]
    # its own session, so the SIGKILL reaches the local cluster's worker processes too
    process = subprocess.Popen(command, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 120
        while len(list((out / "records").glob("*.json"))) < 2 and process.poll() is None:
            assert time.monotonic() < deadline, "no records after two minutes"
            time.sleep(0.05)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
        process.wait()
        process.stderr.close()
    before = {p.name: p.read_text() for p in (out / "records").glob("*.json")}
    assert 2 <= len(before) < 6, "the sweep finished before it could be killed"
    assert all(json.loads(text)["status"] == "done" for text in before.values())  # whole, never half-written
    capsys.readouterr()
    # (resumed in this process: what it finds finished does not depend on where it runs)
    assert main(["sweep", *GRID_ARGS, *TINY_ARGS, "--jobs", "1", "--out", str(out)]) == 0
    assert f"{6 - len(before)} run now, {len(before)} finished before" in capsys.readouterr().out
    after = {p.name: p.read_text() for p in (out / "records").iterdir()}
    assert len(after) == 6 and all(after[name] == text for name, text in before.items())  # none run again
    assert all(json.loads(text)["attempts"] == 1 for text in after.values())
    assert len(_rows(out / "sweep.csv")) == 6
    assert not [p for p in out.rglob(".*") if p.name != "records"]  # no temporary file left


def test_a_sweep_over_the_tethers_stiffness_draws_c_against_K(tmp_path):
    out = tmp_path / "k"
    result = run_sweep([4], ConfinementParameters(**TINY), jobs=1, out_dir=out, progress=False,
                       bead_stiffnesses=[10.0, 0.1])
    c = {r["bead_stiffness"]: r["c"] for r in result.rows}
    assert set(c) == {10.0, 0.1} and c[0.1] < c[10.0]  # softer tethers, less suppression
    assert (out / "sweep_bead_stiffness.png").stat().st_size > 5_000
