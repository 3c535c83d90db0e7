"""The study with tethered beads (--bead-stiffness) and ionic gels (--charge-fraction, --salt):
options parsed, parameters validated, outputs that report the beads' moves, and the physics
(soft tethers suppress less; an ionic gel still swells freely to exactly r_sw)."""

import json

import meshio
import numpy as np
import pytest

from shapeopt.errors import ParameterError
from shapeopt_hydrogel.cli import build_parser, parameters_from_args
from shapeopt_hydrogel.study import ConfinementParameters, run_confinement

DRAFT_C = 75.34  # the draft preset's fixed-bead c (QUALITY_PRESETS, docs/study.md)


def test_options_and_validation():
    args = build_parser().parse_args(["confine", "--bead-stiffness", "2.5", "--charge-fraction", "0.05",
                                      "--salt", "1e-3"])
    p = parameters_from_args(args)
    assert (p.bead_stiffness, p.charge_fraction, p.salt) == (2.5, 0.05, 1e-3)
    assert parameters_from_args(build_parser().parse_args(["confine"])).bead_stiffness is None
    for bad, message in ((dict(bead_stiffness=0.0), "bead_stiffness"), (dict(charge_fraction=1.0), "charge_fraction"),
                         (dict(salt=-1.0), "salt")):
        with pytest.raises(ParameterError, match=message):
            ConfinementParameters(**bad)


def test_tethered_beads_move_out_and_are_reported(tmp_path):
    params = ConfinementParameters.preset("draft", bead_stiffness=1.0)
    result = run_confinement(params, out_dir=tmp_path / "run", progress=False)
    assert result.stages["confined"].converged
    assert result.c < DRAFT_C - 5  # the gel pushes the beads out: less suppression than fixed beads
    moved = result.moved_beads
    displacement = np.asarray(moved["displacements"])
    assert displacement.shape == (20, 3) and np.all(np.linalg.norm(displacement, axis=1) > 0)
    np.testing.assert_allclose(result.bead_centers, np.asarray(moved["placed"]) + displacement)
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["beads"]["stiffness"] == 1.0 and len(summary["beads"]["pressures"]) == 20
    beads = meshio.read(tmp_path / "run" / "beads.vtu")
    np.testing.assert_allclose(beads.point_data["displacement"], displacement)
    np.testing.assert_allclose(beads.points, result.bead_centers)
    assert "moved beads" in result.table()


@pytest.mark.benchmark  # 17 s on 2 cores; tethered beads moving out are also tested above
def test_soft_tethers_converge_from_the_reference_state():
    """The beads touch the reference ball and rest on their tethers at the start: the barrier
    that finds the contacts must be as stiff as the gel's push, not as weak as the idle
    tethers' force (it was 1e-3 of it, and Newton ran into the beads until the line search cut
    every step: 500 iterations, force ~1 of its scale)."""
    result = run_confinement(ConfinementParameters.preset("draft", bead_stiffness=0.05, error_estimate="none"), progress=False,
                             outputs=("summary",))
    stage = result.stages["confined"]
    assert stage.converged, stage.message
    assert stage.iterations < 120  # measured 94 held on the whole surface (28 at the vertices)
    stiff = run_confinement(ConfinementParameters.preset("draft", bead_stiffness=1.0, error_estimate="none"), progress=False,
                            outputs=("summary",))
    assert result.c < stiff.c - 20  # softer tethers, far less suppression
    assert np.all(np.linalg.norm(result.moved_beads["displacements"], axis=1) > 0.1)


def test_an_ionic_gel_swells_freely_to_its_ratio():
    params = ConfinementParameters.preset("draft", beads=0, charge_fraction=0.05, salt=1e-3)
    result = run_confinement(params, progress=False, outputs=("summary",))
    assert result.V_free / result.V_i == pytest.approx(3.0, rel=1e-8)
    from shapeopt_hydrogel.thermodynamics import swelling_ratio
    from shapeopt_hydrogel.study.model import initial_phi

    neutral_phi0 = initial_phi(ConfinementParameters.preset("draft", beads=0))
    assert initial_phi(params) != pytest.approx(neutral_phi0, rel=1e-3)  # r_sw = 3 sets a different gel
    # the neutral gel's initial state with charges swells further than 3
    assert swelling_ratio(neutral_phi0, charge_fraction=0.05, salt=1e-3) > 3.0


@pytest.mark.benchmark
def test_stiff_tethers_give_the_fixed_beads_c():
    fixed = run_confinement(ConfinementParameters.preset("draft", error_estimate="none"), progress=False, outputs=("summary",))
    stiff = run_confinement(ConfinementParameters.preset("draft", bead_stiffness=1e3, error_estimate="none"), progress=False,
                            outputs=("summary",))
    assert abs(stiff.c - fixed.c) < 0.5
