"""Every benchmark in one command, its output kept.

    python benchmarks/run_all.py [--out benchmarks/results] [--quick]

Runs each ``bench_*.py`` of this folder in turn (one after the other, so their timings are
not disturbed by each other), with ``--out``/``--csv`` where the benchmark writes files, and
keeps what each prints in ``OUT/<name>.txt``; ``OUT/machine.json`` records the CPU, cores and
package versions.  ``--quick`` passes the benchmarks' own quick settings (smaller sizes).
"""

import argparse
import json
import os
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))

#: per benchmark: the arguments of a full run and of a quick one
RUNS = {
    "bench_hydrogel": ([], ["--sizes", "1e4", "1e5"]),
    "bench_functionals": ([], ["--sizes", "1e4", "1e5"]),
    "bench_geometry": ([], []),
    "bench_optimizers": ([], []),
    "bench_meshers": ([], ["--h", "0.2"]),
    "bench_linear_solvers": (["--presets", "draft", "default", "publication", "--sizes", "1e4", "3e4", "1e5",
                              "--repeats", "2", "--timeout", "900", "--csv", "{out}/linear_solvers.csv"],
                             ["--presets", "draft", "--sizes", "1e4", "3e4", "--csv", "{out}/linear_solvers.csv"]),
    "bench_speed_accuracy": (["--out", "{out}"], ["--out", "{out}", "--quick"]),
    "bench_adaptive": (["--out", "{out}"], ["--out", "{out}", "--quick"]),
    "bench_mesh_error": (["--out", "{out}"], ["--out", "{out}", "--scenes", "six", "--levels", "2"]),
    "bench_sensitivities": (["--finite"], ["--presets", "draft,default"]),
    "bench_quadratic": ([], ["--presets", "draft"]),
    "bench_free_swelling": (["--budget", "120"], ["--budget", "20"]),
    "bench_morpho_methods": (["--csv", "{out}/morpho_methods.csv"],
                             ["--budget", "30", "--sizes", "1e4", "1e5", "--csv", "{out}/morpho_methods.csv"]),
    "bench_startup": ([], ["--runs", "3"]),
    "bench_end_to_end": ([], ["--quality", "draft"]),
    "bench_kinetics": ([], ["--part", "verify"]),
}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=os.path.join(HERE, "results"))
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--only", nargs="+", choices=list(RUNS), help="run these alone")
    args = parser.parse_args(argv)
    sys.path.insert(0, HERE)
    from _machine import machine_info

    os.makedirs(args.out, exist_ok=True)
    with open(os.path.join(args.out, "machine.json"), "w") as fh:
        json.dump(machine_info(), fh, indent=2)
    failed = []
    for name, (full, quick) in RUNS.items():
        if args.only and name not in args.only:
            continue
        extra = [a.format(out=args.out) for a in (quick if args.quick else full)]
        t = time.perf_counter()
        print(f"== {name} {' '.join(extra)}", flush=True)
        out = subprocess.run([sys.executable, os.path.join(HERE, name + ".py"), *extra], capture_output=True, text=True)
        with open(os.path.join(args.out, name + ".txt"), "w") as fh:
            fh.write(out.stdout + out.stderr)
        print(out.stdout, end="", flush=True)
        status = "ok" if out.returncode == 0 else f"failed ({out.returncode})"
        print(f"== {name}: {status} in {time.perf_counter() - t:.0f} s", flush=True)
        if out.returncode:
            failed.append(name)
            print(out.stderr[-2000:], file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
