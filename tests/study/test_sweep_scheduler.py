"""The same sweep through ``--scheduler``, on a ``dask scheduler`` + ``dask worker`` pair
started here on 127.0.0.1 (free ports) and stopped after."""

import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from shapeopt_hydrogel.cli import main
from shapeopt_hydrogel.study.records import read_records

# the sweep's machinery, not the contact: held at the vertices, the faster model on this coarse mesh
TINY_ARGS = ["--error-estimate", "none", "--mesh-size", "0.5", "--surface-mesh-size", "0.3", "--image-resolution", "16", "--contact", "vertices",
             "--quiet"]


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _dask_command():
    dask = Path(sys.executable).parent / "dask"
    return [str(dask)] if dask.exists() else [sys.executable, "-m", "dask"]


def _stop(process):
    if process.poll() is None:
        process.terminate()
        try:
            process.wait(timeout=20)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()


@pytest.fixture
def scheduler(tmp_path):
    # (dask and distributed are dependencies: their command is always there to start)
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    logs = tmp_path / "logs"
    logs.mkdir()
    started = []
    try:
        started.append(subprocess.Popen(
            [*_dask_command(), "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
            stdout=subprocess.DEVNULL, stderr=open(logs / "scheduler.log", "w"), cwd=tmp_path))
        deadline = time.monotonic() + 30
        while True:  # wait for the scheduler to listen
            try:
                socket.create_connection(("127.0.0.1", port), timeout=1).close()
                break
            except OSError:
                assert time.monotonic() < deadline and started[0].poll() is None, (logs / "scheduler.log").read_text()
                time.sleep(0.2)
        started.append(subprocess.Popen(
            [*_dask_command(), "worker", address, "--nworkers", "1", "--nthreads", "1", "--no-dashboard",
             "--host", "127.0.0.1"],
            stdout=subprocess.DEVNULL, stderr=open(logs / "worker.log", "w"), cwd=tmp_path))
        yield address
    finally:
        for process in reversed(started):  # the worker first, then its scheduler
            _stop(process)


def test_the_same_sweep_runs_on_an_existing_cluster(tmp_path, scheduler, capsys):
    out = tmp_path / "sweep"
    assert main(["sweep", "--bead-counts", "4,5", *TINY_ARGS, "--scheduler", scheduler, "--out", str(out)]) == 0
    records = read_records(out)
    assert len(records) == 2 and all(r.status == "done" for r in records.values())
    assert "2 run now" in capsys.readouterr().out
    # the records are the same whichever cluster ran them: a local rerun has nothing to do
    assert main(["sweep", "--bead-counts", "4,5", *TINY_ARGS, "--jobs", "1", "--out", str(out)]) == 0
    assert "0 run now, 2 finished before" in capsys.readouterr().out


def test_an_unreachable_scheduler_is_one_line_and_exit_2(tmp_path, capsys):
    address = f"tcp://127.0.0.1:{_free_port()}"
    assert main(["sweep", "--bead-counts", "4", *TINY_ARGS, "--scheduler", address, "--out",
                 str(tmp_path / "sweep")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "cannot reach a dask scheduler" in err
