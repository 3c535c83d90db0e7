"""The study's self-contact option: the confined solve keeps the gel's surface from itself,
the state is checked for self-intersection, and the option is recorded."""

import json

import pytest

import shapeopt as so
from shapeopt_hydrogel.analysis import check_geometry
from shapeopt_hydrogel.cli import build_parser, parameters_from_args
from shapeopt_hydrogel.scene import SceneError, build_case, parse_scene
from shapeopt_hydrogel.study import ConfinementParameters, run_confinement


def test_a_run_with_self_contact_is_checked_and_says_so(tmp_path):
    plain = run_confinement(ConfinementParameters.preset("draft", beads=6, error_estimate="none"), progress=False, outputs=("summary",))
    params = ConfinementParameters.preset("draft", beads=6, self_contact=True, error_estimate="none")
    result = run_confinement(params, out_dir=tmp_path / "run", progress=False, outputs=("summary",))
    assert result.stages["confined"].converged
    # far from touching itself, the surface is where it is without the barrier
    assert result.c == pytest.approx(plain.c, abs=1e-6)
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["parameters"]["self_contact"] is True
    assert summary["geometry"]["confined"]["self_intersecting"] is False
    assert "no self-intersection" in result.table()
    assert "self_contact" not in ConfinementParameters().identity()  # records before it keep their names
    assert parameters_from_args(build_parser().parse_args(["confine", "--self-contact"])).self_contact is True


def test_a_self_intersecting_gel_fails_its_check():
    ball = so.meshgen.ball(radius=1.0, h=0.5)
    report = check_geometry(ball, [], self_intersecting=True)
    assert not report.ok and any("intersects itself" in p for p in report.problems)
    assert check_geometry(ball, [], self_intersecting=False).ok
    # the study's own test of a state: SelfContact.intersects, here on a ball pushed through itself
    folded = ball.vertices.copy()
    top = folded[:, 2] > 0.5
    folded[top, 2] -= 1.8  # the cap pushed down through the bottom of the ball
    assert so.constraints.SelfContact(ball).intersects(folded)
    assert not so.constraints.SelfContact(ball).intersects(ball.vertices)


def test_a_scene_may_keep_its_gel_from_itself():
    text = '[gel]\nradius = 1.0\nmesh_size = 0.5\n\n[[wall]]\nnormal = [0.0, 0.0, 1.0]\noffset = -1.0\n\n' \
           '[solver]\nself_contact = true\n'
    case, _ = build_case(parse_scene(text))
    assert case.self_contact is True
    with pytest.raises(SceneError, match="solver.self_contact: must be true or false"):
        parse_scene(text.replace("self_contact = true", "self_contact = 1"))
    assert build_case(parse_scene(text.replace("self_contact = true", "")))[0].self_contact is False
