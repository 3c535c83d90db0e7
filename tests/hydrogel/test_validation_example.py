"""The free-swelling validation example runs on a tiny mesh and writes its two PNGs."""

import sys
from pathlib import Path

import shapeopt as so

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "examples"))


def test_validation_example_writes_plots(tmp_path):
    from free_swelling_validation import DEFAULT_OUT, make_plots

    assert DEFAULT_OUT.parts[0] == "results"  # untracked by default: docs/img only when asked

    mesh = so.meshgen.ball(1.0, h=0.6, surface_h=0.6)
    paths, curves = make_plots(mesh, tmp_path, relax_budget=1.0)
    assert [p.name for p in paths] == ["free_swelling_vs_iteration.png", "free_swelling_vs_time.png"]
    assert all(p.stat().st_size > 1000 for p in paths)
    errors, _ = curves["newton"]
    # Newton reaches the uniform free-swelling volume (to 1e-10 on this mesh)
    assert errors[-1] < 1e-10
    relax_errors, _ = curves["relax (stepsize 0.1)"]
    assert relax_errors[-1] < relax_errors[0]
