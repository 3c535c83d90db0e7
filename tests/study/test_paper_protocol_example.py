"""examples/paper_protocol.py, run small: the paper's fixed-step protocol recorded through one
relax run per state, beside the default model's converged answer."""

import csv
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "examples"))

SMALL = ["--beads", "6", "--mesh-size", "0.5", "--surface-mesh-size", "0.3", "--quiet"]
STEPS = (50, 100, 300)


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    import paper_protocol

    out = tmp_path_factory.mktemp("paper_protocol")
    assert paper_protocol.main(["--out", str(out), "--steps", *map(str, STEPS), *SMALL]) == 0
    with (out / "paper_protocol.csv").open() as f:
        reader = csv.DictReader(f)
        rows = list(reader)
    return out, reader.fieldnames, rows


def test_writes_the_csv_and_the_figure(written):
    import paper_protocol

    out, columns, rows = written
    assert tuple(columns) == paper_protocol.COLUMNS
    assert [r["model"] for r in rows] == [paper_protocol.PAPER] * len(STEPS) + [paper_protocol.DEFAULT_MODEL]
    assert [int(r["steps"]) for r in rows[:-1]] == list(STEPS)
    assert (out / "paper_protocol.png").stat().st_size > 10_000
    assert sorted(p.name for p in out.iterdir()) == ["paper_protocol.csv", "paper_protocol.png"]


def test_the_free_gel_has_not_finished_swelling(written):
    _, _, rows = written
    paper = [{k: float(v) for k, v in r.items() if k not in ("model", "converged", "geometry_ok")} for r in rows[:-1]]
    V_free = np.array([r["V_free_over_V_i"] for r in paper])
    # after N fixed steps the free gel is below its exact free volume V_i r_sw = 3 V_i, and rising
    assert np.all(V_free < 3.0) and np.all(np.diff(V_free) > 0)
    for r in paper:
        # so c against the exact free volume exceeds c against the free gel after the same steps
        assert r["c_exact_free"] > r["c_same_step"] > 0
        assert 1.0 < r["V_conf_over_V_i"] < r["V_free_over_V_i"]
        # the core has swollen less in the confined gel than in the free one, and neither is at r_sw
        assert r["core_J_conf"] < r["core_J_free"] < 3.0
        assert 0 < r["core_I3"] < 1 and 0 < r["outer_I3"] < 1
    assert all(r["converged"] == "False" for r in rows[:-1])


def test_the_converged_answer_is_an_equilibrium(written):
    _, _, rows = written
    answer = rows[-1]
    assert answer["converged"] == "True" and answer["geometry_ok"] == "True"
    # its free state is the exact free volume, so its two suppressions agree
    assert float(answer["V_free_over_V_i"]) == pytest.approx(3.0, rel=1e-6)
    assert float(answer["c_same_step"]) == pytest.approx(float(answer["c_exact_free"]), abs=1e-3)
    assert float(answer["core_J_free"]) == pytest.approx(3.0, rel=1e-6)


def test_one_recorded_run_equals_one_run_per_step_count(written):
    """The state recorded after 100 steps of the long run is the state of a run of exactly
    100 steps (``run_confinement`` with ``protocol="paper"``)."""
    from shapeopt_hydrogel.study import ConfinementParameters, run_confinement

    _, _, rows = written
    params = ConfinementParameters(beads=6, mesh_size=0.5, surface_mesh_size=0.3, protocol="paper", steps=100)
    result = run_confinement(params, progress=False, outputs=())
    row = next(r for r in rows if r["steps"] == "100")
    assert float(row["c_same_step"]) == pytest.approx(result.c, rel=1e-5)
    assert float(row["c_exact_free"]) == pytest.approx(result.summary()["protocol"]["c_exact_free"], rel=1e-5)
