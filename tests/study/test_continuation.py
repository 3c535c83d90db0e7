"""Continuation in the swelling ratio: the schedule, the option, a run that takes it, and the
premise it stops at (a gel that starts nearly dry cannot be compressed)."""

import json

import numpy as np
import pytest

import shapeopt as so
from shapeopt.errors import ParameterError
from shapeopt_hydrogel.cli import build_parser, parameters_from_args
from shapeopt_hydrogel.study import ConfinementParameters, run_confinement
from shapeopt_hydrogel.study.continuation import (DIRECT_UP_TO, STEP_FACTOR, CompressedStart, check_start_in_domain,
                                                  max_swelling_ratio, swelling_schedule)
from shapeopt_hydrogel.study.model import gel_functional


def test_the_schedule_grows_from_the_direct_range_by_at_most_the_step_factor():
    assert swelling_schedule(DIRECT_UP_TO) == [] and swelling_schedule(2.0) == []
    for target in (3.2, 4.5, 9.9, 40.0):
        ratios = swelling_schedule(target) + [target]
        assert ratios[0] == DIRECT_UP_TO
        factors = np.diff(np.log(ratios))
        assert np.all(factors <= np.log(STEP_FACTOR) + 1e-12) and np.allclose(factors, factors[0])
        assert len(ratios) - 1 == int(np.ceil(np.log(target / DIRECT_UP_TO) / np.log(STEP_FACTOR) - 1e-12))


def test_the_option_its_validation_and_its_record():
    assert ConfinementParameters().continuation == "auto"
    assert "continuation" not in ConfinementParameters().identity()  # records before it keep their names
    assert ConfinementParameters(continuation="off").identity()["continuation"] == "off"
    with pytest.raises(ParameterError, match="continuation must be one of auto, off"):
        ConfinementParameters(continuation="always")
    args = build_parser().parse_args(["confine", "--swelling-ratio", "5", "--continuation", "off"])
    assert parameters_from_args(args).continuation == "off"


def test_a_large_swelling_is_reached_through_smaller_ones(tmp_path):
    params = ConfinementParameters.preset("draft", swelling_ratio=4.5, error_estimate="none", sensitivities=False)
    result = run_confinement(params, out_dir=tmp_path / "run", progress=False, outputs=("summary",))
    steps = result.continuation.steps
    assert [s.swelling_ratio for s in steps] == [3.0] and all(s.stage.converged for s in steps)
    assert result.stages["confined"].converged and result.V_free / result.V_i == pytest.approx(4.5)
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["continuation"]["swelling_ratio"] == pytest.approx(4.5)
    assert summary["continuation"]["steps"][0]["swelling_ratio"] == 3.0
    assert "continuation" in result.table() and "r_sw 3 -> 4.5" in result.table()
    # the same equilibrium as straight from the reference (here; contact problems may have
    # several, and then the path picks one)
    direct = run_confinement(ConfinementParameters.preset("draft", swelling_ratio=4.5, continuation="off", error_estimate="none", sensitivities=False),
                             progress=False, outputs=("summary",))
    assert direct.continuation is None and direct.stages["confined"].converged
    assert result.c == pytest.approx(direct.c, abs=0.01)
    # the paper's swelling ratio needs none
    from shapeopt_hydrogel.study.continuation import continuation_steps

    assert continuation_steps(ConfinementParameters.preset("draft", beads=4), reference=None) is None  # (none built)


def test_a_nearly_dry_gel_refuses_a_compressed_start():
    reference = so.meshgen.ball(radius=1.0, h=0.5)
    gel = gel_functional(reference, ConfinementParameters(swelling_ratio=9.9))
    assert gel.phi0 == pytest.approx(0.990, abs=1e-3)
    assert 9.99 < max_swelling_ratio(gel) < 10.01  # chi 0.499, phi_ref 0.0359465: a dry start swells 10x
    swollen = reference.with_vertices(1.5 * reference.vertices)
    check_start_in_domain(gel, reference, swollen, 6.65, 9.9)  # every element swollen: in the domain
    squeezed = reference.with_vertices(reference.vertices * [1.0, 1.0, 0.98])  # 2 % compressed
    with pytest.raises(CompressedStart) as error:
        check_start_in_domain(gel, reference, squeezed, 6.65, 9.9)
    message = str(error.value)
    assert "phi0 = 0.9902" in message and f"{reference.count(3)} element(s) down to J = 0.9800" in message
    assert "--swelling-ratio" in message


@pytest.mark.benchmark
def test_the_largest_swelling_converges_held_on_the_whole_surface():
    """r_sw 9.9 on the default mesh, the whole surface held (about 75 s): straight from the
    reference it stopped unconverged at 500 iterations.  Checked on its residual, its
    geometry (no face in a bead) and against another path, 3 -> 5 -> 7 -> 9.9, which gave
    91.68 % too."""
    result = run_confinement(ConfinementParameters(swelling_ratio=9.9, contact="surface", error_estimate="none", sensitivities=False), progress=False,
                             outputs=("summary",))
    stage = result.stages["confined"]
    assert stage.converged and stage.relative_force < 1e-10
    assert all(s.stage.iterations > 0 for s in result.continuation.steps)
    report = result.geometry["confined"]
    assert report.ok and report.deepest_face <= 1e-6 * 0.7
    assert result.c == pytest.approx(91.68, abs=0.05)
