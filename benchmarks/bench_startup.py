"""How long the ``hydrogel`` command takes to start: ``--help`` of the command and of each
subcommand, ``--version``, and bad input (an option out of range, an unknown output name, a
scene file with a typo), each the median wall time of several runs in fresh processes.

    python benchmarks/bench_startup.py [--runs N]

Two settings of Python's bytecode cache: ``cached`` (the compiled modules kept in a
temporary ``PYTHONPYCACHEPREFIX``, after one warm-up run: a usual install from its second
start on) and ``uncached`` (``PYTHONDONTWRITEBYTECODE=1`` and no prefix: the project's own
modules compiled at every start, as in an editable install that may not write its
``__pycache__``; installed packages keep theirs).  ``python -c pass`` is the floor.  Each
start also reports whether it loaded numpy or scipy (``-X importtime``): none of these
should load scipy.
"""

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def hydrogel_command(source=None):
    """The ``hydrogel`` entry point beside this interpreter (what a user runs), else the
    module run by this interpreter; with ``source`` (a source tree, see ``--source``) the
    module, found there first."""
    script = Path(sys.executable).parent / "hydrogel"
    if script.exists() and source is None:
        return [str(script)]
    return [sys.executable, "-m", "shapeopt_hydrogel.cli"]


def invocations(scene):
    """``name -> (arguments, expected exit status)`` of the starts measured."""
    runs = {"--help": (["--help"], 0), "--version": (["--version"], 0)}
    for command in ("confine", "free", "sweep", "converge", "run"):
        runs[f"{command} --help"] = ([command, "--help"], 0)
    runs["confine --beads -3"] = (["confine", "--beads", "-3", "--out", "never"], 2)
    runs["confine --outputs sumary"] = (["confine", "--outputs", "sumary", "--out", "never"], 2)
    runs["run SCENE (typo)"] = (["run", str(scene)], 2)
    return runs


def environment(cached, prefix, source=None):
    env = dict(os.environ)
    if source is not None:
        env["PYTHONPATH"] = os.pathsep.join([str(source), *filter(None, [env.get("PYTHONPATH")])])
    env.pop("PYTHONPYCACHEPREFIX", None)
    if cached:
        env.pop("PYTHONDONTWRITEBYTECODE", None)
        env["PYTHONPYCACHEPREFIX"] = prefix
    else:
        env["PYTHONDONTWRITEBYTECODE"] = "1"
    return env


def time_runs(argv, env, runs, cwd, status=None):
    """The median wall seconds of ``runs`` runs of ``argv`` (each checked for ``status``)."""
    times = []
    for _ in range(runs):
        started = time.perf_counter()
        out = subprocess.run(argv, env=env, cwd=cwd, capture_output=True, text=True)
        times.append(time.perf_counter() - started)
        if status is not None and out.returncode != status:
            raise SystemExit(f"{' '.join(argv)}: exit {out.returncode}, expected {status}:\n{out.stderr[-1000:]}")
    return statistics.median(times)


def heavy_modules(argv, env, cwd):
    """Which of numpy, scipy the start loads (from ``-X importtime``)."""
    env = {**env, "PYTHONPROFILEIMPORTTIME": "1"}
    err = subprocess.run(argv, env=env, cwd=cwd, capture_output=True, text=True).stderr
    names = {line.rsplit("|", 1)[-1].strip() for line in err.splitlines() if line.startswith("import time:")}
    return [m for m in ("numpy", "scipy") if m in names]


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=7, help="runs per start (the median is reported; default 7)")
    parser.add_argument("--source", default=None, metavar="DIR",
                        help="measure the packages of this source tree (e.g. a checkout of an earlier commit: "
                             "git worktree add DIR COMMIT) instead of the installed ones")
    args = parser.parse_args(argv)
    sys.path.insert(0, str(HERE))
    from _machine import machine_report

    print(machine_report())
    work = Path(tempfile.mkdtemp(prefix="bench_startup_"))
    prefix = str(work / "pycache")
    scene = work / "typo.toml"
    scene.write_text("[gel]\nradus = 1.0\n")
    try:
        command = hydrogel_command(args.source)
        starts = invocations(scene)
        floor = {c: time_runs([sys.executable, "-c", "pass"], environment(c, prefix, args.source), args.runs, work)
                 for c in (True, False)}
        for name, (arguments, status) in starts.items():  # the warm-up: fills the prefix's cache
            time_runs(command + arguments, environment(True, prefix, args.source), 1, work, status)
        print(f"\nmedian of {args.runs} starts in fresh processes (seconds)")
        print(f"{'start':34s} {'cached':>8s} {'uncached':>9s}  loads")
        print(f"{'python -c pass':34s} {floor[True]:8.3f} {floor[False]:9.3f}")
        for name, (arguments, status) in starts.items():
            cached = time_runs(command + arguments, environment(True, prefix, args.source), args.runs, work, status)
            uncached = time_runs(command + arguments, environment(False, prefix, args.source), args.runs, work, status)
            loads = heavy_modules(command + arguments, environment(True, prefix, args.source), work)
            print(f"{'hydrogel ' + name:34s} {cached:8.3f} {uncached:9.3f}  {', '.join(loads) or '-'}")
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
