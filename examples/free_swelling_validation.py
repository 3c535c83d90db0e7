"""Validation plots of free swelling: the relative volume error |V / (V_i r_sw) - 1| of the
paper's fixed-step relax (stepsize 0.1) and of Newton, against iteration and against wall
time, on the paper's mesh (sphereweighted.mesh, phi0 = 0.6).  Writes two PNGs into
OUTPUT_DIR (default results/free_swelling_validation); docs/hydrogel.md shows the ones made
by ``python examples/free_swelling_validation.py docs/img``.

    python examples/free_swelling_validation.py [OUTPUT_DIR] [--budget SECONDS]
"""

import argparse
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "benchmarks"))

#: Where the plots go when no directory is given (untracked: results/ holds run outputs).
DEFAULT_OUT = Path("results") / "free_swelling_validation"


def make_plots(mesh=None, output_dir=None, relax_budget=60.0, relax_tolerance=1e-4, newton_tolerance=1e-13):
    """Run relax and Newton on ``mesh`` (default: the paper's mesh) and save
    ``free_swelling_vs_iteration.png`` and ``free_swelling_vs_time.png`` in ``output_dir``
    (default :data:`DEFAULT_OUT`).  Returns the two paths and the (errors, times) of each method."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    import shapeopt as so
    from bench_free_swelling import MESH, run

    ref = so.read(str(MESH)) if mesh is None else mesh
    out = Path(output_dir) if output_dir is not None else DEFAULT_OUT
    out.mkdir(parents=True, exist_ok=True)
    curves = {
        "relax (stepsize 0.1)": run(ref, "relax", relax_tolerance, relax_budget)[3:],
        "newton": run(ref, "newton", newton_tolerance, relax_budget)[3:],
    }
    paths = []
    for axis, name, label in (("iteration", "free_swelling_vs_iteration.png", "iteration"),
                              ("time", "free_swelling_vs_time.png", "wall time (s)")):
        fig, ax = plt.subplots(figsize=(5.5, 3.6))
        for method, (errors, times) in curves.items():
            x = range(len(errors)) if axis == "iteration" else times
            ax.semilogy(x, [max(e, 1e-16) for e in errors], marker="." if method == "newton" else None, label=method)
        if axis == "time":
            ax.set_xscale("symlog", linthresh=0.1)
        ax.axhline(1e-4, color="0.6", lw=0.8, ls="--")
        ax.set_xlabel(label)
        ax.set_ylabel("|V / (V_i r_sw) - 1|")
        ax.set_title(f"free swelling, {ref.count(3)} tetrahedra, phi0 = 0.6")
        ax.legend()
        fig.tight_layout()
        path = out / name
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    return paths, curves


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("output_dir", nargs="?", default=None, help=f"where to write the PNGs (default {DEFAULT_OUT})")
    parser.add_argument("--budget", type=float, default=60.0, help="time budget of relax in seconds (default 60)")
    args = parser.parse_args(argv)
    paths, curves = make_plots(output_dir=args.output_dir, relax_budget=args.budget)
    for method, (errors, times) in curves.items():
        print(f"{method}: {len(errors) - 1} iterations, {times[-1]:.2f} s, error {errors[-1]:.2e}")
    for path in paths:
        print("wrote", path)


if __name__ == "__main__":
    main()
