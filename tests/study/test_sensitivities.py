"""The derivatives of c a run reports (shapeopt_hydrogel.study.sensitivities) against finite
differences of re-solved runs, and where they are reported or why a run has none."""

import json
from dataclasses import replace

import numpy as np
import pytest

from shapeopt_hydrogel.obstacles import Beads
from shapeopt_hydrogel.study import ConfinementParameters, run_confinement
from shapeopt_hydrogel.study.pipeline import run_case
from shapeopt_hydrogel.study.protocol import confinement_case

SMALL = dict(beads=4, bead_radius=1.2, mesh_size=1.0, surface_mesh_size=0.5, image_resolution=16,
             error_estimate="none")


@pytest.fixture(scope="module")
def solved():
    params = ConfinementParameters(**SMALL)
    case, centers = confinement_case(params, outputs=(), progress=False)
    return params, case, centers, run_case(case, progress=False)


def _c(case, start):
    run = run_case(replace(case, sensitivities=False, confined_start=start), progress=False)
    assert all(stage.converged for stage in run.stages.values())
    return run.record().c


@pytest.mark.parametrize("name", ["chi", "elastic", "swelling_ratio"])
def test_the_gels_parameters_move_c_as_re_solved_runs_say(solved, name):
    params, case, centers, run = solved
    p, h = getattr(params, name), 1e-3 * abs(getattr(params, name))
    c = [_c(confinement_case(replace(params, **{name: p + s * h}), outputs=(), progress=False, bead_centers=centers)[0],
            run.confined.vertices) for s in (1, -1)]
    assert run.sensitivities.values[name] == pytest.approx((c[0] - c[1]) / (2 * h), rel=1e-5)


def test_the_beads_radius_and_centres_move_c_as_re_solved_runs_say(solved):
    params, case, centers, run = solved
    S = run.sensitivities
    h = 1e-4
    R = params.bead_radius

    def c_with(C, radius):
        return _c(replace(case, obstacles=[Beads(C, radius)], bead_centers=C, bead_radius=radius), run.confined.vertices)

    assert S.values["bead_radius"] == pytest.approx((c_with(centers, R + h) - c_with(centers, R - h)) / (2 * h), rel=1e-5)
    for bead, axis in ((0, 2), (3, 0)):
        moved = [centers.copy(), centers.copy()]
        moved[0][bead, axis] += h
        moved[1][bead, axis] -= h
        fd = (c_with(moved[0], R) - c_with(moved[1], R)) / (2 * h)
        assert S.bead_centers[bead, axis] == pytest.approx(fd, rel=1e-5)


def test_tethered_beads_stiffness_and_anchors_move_c_as_re_solved_runs_say():
    from shapeopt_hydrogel.movable_beads import TetheredBeads

    params = ConfinementParameters(**SMALL, bead_stiffness=0.05)
    case, centers = confinement_case(params, outputs=(), progress=False)
    run = run_case(case, progress=False)
    S = run.sensitivities
    K, R = params.bead_stiffness, params.bead_radius

    def c_with(C, stiffness):
        return _c(replace(case, obstacles=[TetheredBeads(C, R, stiffness)], bead_centers=C), run.confined.vertices)

    h = 1e-5
    assert S.values["bead_stiffness"] == pytest.approx((c_with(centers, K + h) - c_with(centers, K - h)) / (2 * h),
                                                       rel=1e-5)
    h = 1e-4
    moved = [centers.copy(), centers.copy()]
    moved[0][2, 1] += h
    moved[1][2, 1] -= h
    assert S.bead_centers[2, 1] == pytest.approx((c_with(moved[0], K) - c_with(moved[1], K)) / (2 * h), rel=1e-5)
    # stiffer tethers hold the beads nearer their anchors: the gel is squeezed more
    assert S.values["bead_stiffness"] > 0


def test_the_adjoint_solves_are_accurate_and_every_contact_pushes(solved):
    S = solved[3].sensitivities
    assert S.adjoint_residual < 1e-8
    assert S.weakest_multiplier > 0
    # a bead pushed inwards presses the gel harder: c rises
    assert np.all(S.radial() < 0)
    assert S.values["bead_radius"] > 0


def test_summary_and_table_carry_them_with_the_pairs_error_bars(tmp_path):
    from shapeopt_hydrogel.study.mesh_error import pair_estimate

    params = ConfinementParameters(**{**SMALL, "mesh_size": 0.8, "surface_mesh_size": 0.4, "error_estimate": "pair"})
    result = run_confinement(params, out_dir=tmp_path / "run", progress=False, outputs=("summary",))
    data = json.loads((tmp_path / "run" / "summary.json").read_text())["sensitivities"]
    assert data["method"] == "adjoint"
    assert set(data["dc_dp"]) == {"chi", "elastic", "swelling_ratio", "bead_radius"}
    assert np.shape(data["bead_centers"]) == (4, 3)
    assert data["p_dc_dp"]["bead_radius"] == pytest.approx(data["dc_dp"]["bead_radius"] * SMALL["bead_radius"])
    # the partner mesh of c's error bar computes its own derivatives: theirs against ours is their error bar
    for name, value in data["dc_dp"].items():
        assert data["dc_dp_error"][name] == pytest.approx(pair_estimate(value, data["dc_dp_coarse"][name])[0])
    assert data["dc_dp_coarse"]["bead_radius"] != data["dc_dp"]["bead_radius"]
    table = result.table()
    assert "p dc/dp" in table and "most sensitive bead" in table and "bead_radius +" in table and " +- " in table


def test_a_scene_has_the_same_derivatives_as_its_parameters(solved, tmp_path):
    from shapeopt_hydrogel.scene import parse_scene, run_scene

    params, _, centers, run = solved
    rows = ", ".join("[" + ", ".join(repr(float(v)) for v in c) + "]" for c in centers)
    scene = parse_scene(f"""
[gel]
mesh_size = {params.mesh_size}
surface_mesh_size = {params.surface_mesh_size}

[beads]
centers = [{rows}]
radius = {params.bead_radius}

[output]
free_reference = true
write = []
error_estimate = "none"
""")
    out = run_scene(scene, out_dir=tmp_path / "scene", progress=False)
    assert out.c == pytest.approx(run.record().c, abs=1e-9)
    theirs, ours = out.record.sensitivities, run.record().sensitivities
    for name, value in ours["dc_dp"].items():
        assert theirs["dc_dp"][name] == pytest.approx(value, rel=1e-6), name
    assert np.allclose(theirs["bead_centers"], ours["bead_centers"], rtol=1e-6)


def test_beads_at_the_vertices_move_c_as_re_solved_runs_say():
    params = ConfinementParameters(**SMALL, contact="vertices")
    case, centers = confinement_case(params, outputs=(), progress=False)
    run = run_case(case, progress=False)
    S, R, h = run.sensitivities, params.bead_radius, 1e-4

    def c_with(C, radius):
        return _c(replace(case, obstacles=[Beads(C, radius)], bead_radius=radius), run.confined.vertices)

    assert S.values["bead_radius"] == pytest.approx((c_with(centers, R + h) - c_with(centers, R - h)) / (2 * h), rel=1e-5)
    moved = [centers.copy(), centers.copy()]
    moved[0][2, 1] += h
    moved[1][2, 1] -= h
    assert S.bead_centers[2, 1] == pytest.approx((c_with(moved[0], R) - c_with(moved[1], R)) / (2 * h), rel=1e-5)


def test_a_run_that_cannot_have_them_says_why():
    capped = run_confinement(ConfinementParameters(**SMALL, max_iterations=3), progress=False, outputs=())
    assert "did not converge" in capped.record.sensitivities["reason"]
    assert "sensitivities" in capped.table()
    off = run_confinement(ConfinementParameters(**SMALL, sensitivities=False), progress=False, outputs=())
    assert off.record.sensitivities is None
    assert "timings" in off.summary() and "sensitivities" not in off.timings


def test_they_are_a_reporting_parameter():
    on, off = ConfinementParameters(**SMALL), ConfinementParameters(**SMALL, sensitivities=False)
    assert on.identity() == off.identity()
    with pytest.raises(Exception, match="sensitivities must be True or False"):
        ConfinementParameters(**SMALL, sensitivities="yes")
