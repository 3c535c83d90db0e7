"""Stability at the extremes of the parameters: every run converges, or stops with an error
that names its cause; none returns NaN or an inverted element.

The cases are the corners of chi in {0, 0.45, 0.499, 0.5, 0.55} x r_sw in {1.1, 2, 6, 9.9}
(free swelling, where the answer is known: V_free = r_sw V_i) on the coarsest mesh and its
hardest corner on fine meshes, confined runs at the extremes of N_b and R_b on the ``draft``
mesh, and the default confined case from h = 0.5 to the finest mesh that runs in minutes.  Slow ones are benchmarks
(``pytest -m benchmark tests/study/test_extremes.py``).  Each case adds a row to the table of
docs/speed-accuracy.md ("Stability at the extremes"); with ``SHAPEOPT_EXTREMES_TABLE=FILE``
the last test writes it there.
"""

import math
import os

import numpy as np
import pytest

from shapeopt.errors import ShapeOptError
from shapeopt_hydrogel.study import ConfinementParameters, run_confinement, run_free

ROWS = []

CHI = [0.0, 0.45, 0.499, 0.5, 0.55]
SWELLING = [1.1, 2.0, 6.0, 9.9]


def _record(case, outcome, detail):
    ROWS.append((case, outcome, detail))


def shorten(text, limit=230):
    """``text`` cut after its last whole clause that fits in ``limit`` characters."""
    if len(text) <= limit:
        return text
    cut = text[:limit]
    end = max(cut.rfind("; "), cut.rfind(", "))
    return (cut[:end] if end > 0 else cut) + " ..."


def _mesh_is_sound(result_mesh, reference):
    assert np.all(np.isfinite(result_mesh.vertices))
    assert not result_mesh.inverted(reference).any()


# the corners on the coarsest mesh, and the hardest converging corner (the largest swelling
# at the theta point) on the finest meshes that run in under a minute (h = 0.1: 11 s, 0.07: 37 s)
FREE = [pytest.param(chi, swelling_ratio, 0.5, id=f"chi {chi:g}, r_sw {swelling_ratio:g}, h 0.5")
        for swelling_ratio in SWELLING for chi in CHI]
FREE += [pytest.param(0.5, 9.9, h, id=f"chi 0.5, r_sw 9.9, h {h:g}", marks=pytest.mark.benchmark) for h in (0.1, 0.07)]


@pytest.mark.parametrize(("chi", "swelling_ratio", "mesh_size"), FREE)
def test_free_swelling_reaches_its_ratio_or_says_why_not(chi, swelling_ratio, mesh_size):
    case = f"free, chi {chi:g}, r_sw {swelling_ratio:g}, h {mesh_size:g}"
    try:
        params = ConfinementParameters(beads=0, chi=chi, swelling_ratio=swelling_ratio, mesh_size=mesh_size)
        result = run_free(params, progress=False)
    except ShapeOptError as err:
        # only one cause is expected here: no phi0 swells this gel that far
        assert "largest reachable ratio" in str(err)
        _record(case, f"error: {type(err).__name__}", str(err).split(";")[-1].strip())
        return
    assert result.stage.converged
    _mesh_is_sound(result.free, result.reference)
    assert result.V_free / result.V_i == pytest.approx(swelling_ratio, rel=1e-8)
    _record(case, "converged", f"V/V_i = {result.V_free / result.V_i:.10g}, {result.stage.iterations} it")


CONFINED = [
    pytest.param(dict(beads=1, bead_radius=1.5), id="one large bead"),
    pytest.param(dict(beads=8, bead_radius=1.5), id="8 large beads"),
    pytest.param(dict(beads=20, bead_radius=0.7, swelling_ratio=1.1), id="r_sw 1.1"),
    pytest.param(dict(beads=20, bead_radius=0.7, chi=0.55), id="chi 0.55"),
    pytest.param(dict(beads=20, bead_radius=0.7, chi=0.0), id="chi 0"),
    pytest.param(dict(beads=20, bead_radius=0.7, swelling_ratio=9.9), id="r_sw 9.9", marks=pytest.mark.benchmark),
    pytest.param(dict(beads=60, bead_radius=0.3), id="60 beads", marks=pytest.mark.benchmark),
    pytest.param(dict(beads=20, bead_radius=0.2), id="R_b 0.2", marks=pytest.mark.benchmark),
    # the default case from the coarsest mesh to the finest that runs in minutes (not the draft
    # mesh: these set h, and the surface follows the beads' rule)
    pytest.param(dict(beads=20, bead_radius=0.7, mesh_size=0.5), id="h 0.5"),
    pytest.param(dict(beads=20, bead_radius=0.7, mesh_size=0.1), id="h 0.1", marks=pytest.mark.benchmark),
    pytest.param(dict(beads=20, bead_radius=0.7, mesh_size=0.07), id="h 0.07", marks=pytest.mark.benchmark),
]


@pytest.mark.parametrize("setting", CONFINED)
def test_a_confined_extreme_converges_or_says_why_not(setting):
    if "mesh_size" in setting:
        params = ConfinementParameters(image_resolution=16, error_estimate="none", **setting)
        case = "confined, " + ", ".join(f"{k} {v:g}" for k, v in setting.items())
    else:
        params = ConfinementParameters.preset("draft", image_resolution=16, **setting)
        case = "confined, " + ", ".join(f"{k} {v:g}" for k, v in setting.items()) + f", draft ({params.mesh_size:g})"
    try:
        result = run_confinement(params, progress=False, outputs=("summary",))
    except ShapeOptError as err:
        text = str(err)
        # the message names the cause and what to change
        assert any(word in text for word in ("refine", "raise", "smaller", "larger", "reachable")), text
        # the first line, and the first problem a multi-line report lists
        lines = [line.strip(" -:") for line in text.splitlines() if line.strip()]
        _record(case, f"error: {type(err).__name__}", shorten(": ".join(lines[:2])))
        return
    stage = result.stages["confined"]
    assert stage.converged, stage.message
    assert math.isfinite(result.c) and -1e-6 <= result.c <= 100.0
    _mesh_is_sound(result.confined, result.reference)
    _record(case, "converged", f"c = {result.c:.2f} %, {stage.iterations} it, {stage.seconds:.1f} s")


def extremes_table(rows):
    """The cases as a Markdown table."""
    lines = ["| case | outcome | detail |", "|---|---|---|"]
    lines += [f"| {case} | {outcome} | {detail} |" for case, outcome, detail in rows]
    return "\n".join(lines) + "\n"


def test_the_table_lists_every_case_run(tmp_path):
    assert ROWS, "run with the cases above"
    text = extremes_table(ROWS)
    assert text.count("\n") == len(ROWS) + 2
    assert "nan" not in text.lower()
    (tmp_path / "extremes.md").write_text(text)
    target = os.environ.get("SHAPEOPT_EXTREMES_TABLE")
    if target:
        with open(target, "w") as fh:
            fh.write(text)
