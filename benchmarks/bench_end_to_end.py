"""The default ``hydrogel confine`` run end to end, every output written and ``--outputs
summary`` alone, against its solve time: where a run's wall time goes.

    python benchmarks/bench_end_to_end.py [--repeats N] [--quality draft|default|publication]

Each run is the command in a fresh process (its wall time measured around it, the start
and the interpreter's exit included); ``summary.json`` gives the stages' times.  The solve
is the free and the confined equilibria (with the continuation and the restarts when the
case has them); the mesh error's partner solve and the sensitivities are reported apart.
The output stage's share is of the whole wall time.
"""

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent

#: the stages of an answer's equilibria (the solve time the run is measured against)
SOLVE_STAGES = ("free", "continuation", "confined", "restarts")
#: the other stages, as summary.json names them
OTHER_STAGES = ("beads", "mesh", "analysis", "sensitivities", "mesh_error", "output")


def hydrogel_command(source=None):
    """The ``hydrogel`` entry point beside this interpreter, else (or with a source tree
    ``source``, see ``--source``) the module run by this interpreter."""
    script = Path(sys.executable).parent / "hydrogel"
    if script.exists() and source is None:
        return [str(script)]
    return [sys.executable, "-m", "shapeopt_hydrogel.cli"]


def run_once(extra, work, name, source=None):
    """One ``hydrogel confine`` run: ``(wall seconds, the summary's timings, files written)``."""
    out = work / name
    shutil.rmtree(out, ignore_errors=True)
    env = dict(os.environ)
    if source is not None:
        env["PYTHONPATH"] = os.pathsep.join([str(source), *filter(None, [env.get("PYTHONPATH")])])
    started = time.perf_counter()
    done = subprocess.run([*hydrogel_command(source), "confine", "--quiet", "--out", str(out), *extra],
                          capture_output=True, text=True, env=env)
    wall = time.perf_counter() - started
    if done.returncode != 0:
        raise SystemExit(f"hydrogel confine {' '.join(extra)}: exit {done.returncode}\n{done.stderr[-2000:]}")
    timings = json.loads((out / "summary.json").read_text())["timings"]
    return wall, timings, len(list(out.iterdir()))


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=1, help="runs of each setting (medians reported; default 1)")
    parser.add_argument("--quality", default=None, help="a --quality preset (default: the command's default mesh)")
    parser.add_argument("--source", default=None, metavar="DIR",
                        help="run the packages of this source tree (e.g. git worktree add DIR COMMIT) instead of "
                             "the installed ones")
    parser.add_argument("--no-summary-only", dest="summary_only", action="store_false",
                        help="leave out the --outputs summary run (a tree without the option)")
    args = parser.parse_args(argv)
    sys.path.insert(0, str(HERE))
    from _machine import machine_report

    print(machine_report())
    base = [] if args.quality is None else ["--quality", args.quality]
    settings = {"every output": base}
    if args.summary_only:
        settings["--outputs summary"] = [*base, "--outputs", "summary"]
    work = Path(tempfile.mkdtemp(prefix="bench_end_to_end_"))
    rows = []
    try:
        for label, extra in settings.items():
            runs = [run_once(extra, work, f"run{i}", args.source) for i in range(args.repeats)]
            wall = statistics.median(r[0] for r in runs)
            stage = {k: statistics.median(r[1].get(k, 0.0) for r in runs) for k in (*SOLVE_STAGES, *OTHER_STAGES)}
            solve = sum(stage[k] for k in SOLVE_STAGES)
            rows.append((label, wall, solve, stage, runs[0][2]))
    finally:
        shutil.rmtree(work, ignore_errors=True)
    print(f"\nhydrogel confine {' '.join(base)} (median of {args.repeats}; seconds)")
    print(f"{'outputs':18s} {'files':>5s} {'wall':>7s} {'solve':>7s} {'wall/solve':>10s} {'output':>7s} "
          f"{'share':>6s}  other stages")
    for label, wall, solve, stage, files in rows:
        others = "  ".join(f"{k} {stage[k]:.2f}" for k in OTHER_STAGES if k != "output" and stage[k])
        print(f"{label:18s} {files:5d} {wall:7.2f} {solve:7.2f} {wall / solve:10.2f} {stage['output']:7.2f} "
              f"{100 * stage['output'] / wall:5.1f}%  {others}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
