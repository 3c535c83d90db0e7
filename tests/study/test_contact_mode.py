"""The study's contact mode: beads holding the gel's whole surface, not only its vertices."""

import pytest

from shapeopt.errors import ParameterError
from shapeopt_hydrogel.study import ConfinementParameters, run_confinement

SMALL_BEADS = dict(beads=8, bead_radius=0.3, swelling_ratio=2.0, mesh_size=0.5, surface_mesh_size=0.5,
                   image_resolution=16, error_estimate="none", sensitivities=False)


def test_beads_smaller_than_the_faces_are_solved_when_the_whole_surface_is_held():
    # the case vertex contact must refuse (tests/study/test_trust.py): every bead slips between
    # the vertices of a surface of edge 0.5; held on the whole surface no face enters a bead
    res = run_confinement(ConfinementParameters(contact="surface", **SMALL_BEADS), progress=False,
                          outputs=("summary",))
    stage = res.stages["confined"]
    assert stage.converged and stage.relative_force < 1e-10
    report = res.geometry["confined"]
    assert report.ok and not report.centers_inside
    assert all(c.held == "surface" for c in report.obstacles)
    assert report.deepest_face <= 1e-6 * 0.3
    assert 0 < res.c < 100
    summary = res.summary()
    assert summary["parameters"]["contact"] == "surface" and summary["geometry"]["confined"]["held"] == "surface"


def test_the_contact_mode_is_checked_and_left_out_of_the_records_at_its_earlier_default():
    # the whole surface by default; the paper's vertices under its own protocol
    assert ConfinementParameters().contact == "surface"
    assert ConfinementParameters(protocol="paper").contact == "vertices"
    assert ConfinementParameters(protocol="paper", contact="surface").contact == "surface"
    # the records written before it existed held the vertices: theirs keep their names
    assert "contact" not in ConfinementParameters(contact="vertices").identity()
    assert ConfinementParameters().identity()["contact"] == "surface"
    # a summary's parameters are the whole case: built again, it is the same case
    held = ConfinementParameters(contact="vertices")
    assert held.as_dict()["contact"] == "vertices" and ConfinementParameters(**held.as_dict()) == held
    with pytest.raises(ParameterError, match="contact must be one of vertices, surface"):
        ConfinementParameters(contact="faces")


def test_tethered_beads_hold_the_whole_surface_where_they_move():
    res = run_confinement(ConfinementParameters(contact="surface", bead_stiffness=0.5, **SMALL_BEADS), progress=False,
                          outputs=("summary",))
    stage = res.stages["confined"]
    assert stage.converged and stage.relative_force < 1e-10
    report = res.geometry["confined"]
    assert report.ok and all(c.held == "surface" for c in report.obstacles)
    assert report.deepest_face <= 1e-6 * 0.3  # against the beads where they moved to
    moved = res.summary()["beads"]
    assert moved["stiffness"] == 0.5 and moved["mean_displacement"] > 1e-3


@pytest.mark.benchmark
def test_the_whole_surface_is_held_at_a_finer_mesh_where_the_active_set_used_to_crawl():
    # 12,898 tetrahedra: from a barrier's contacts at a thousandth of R_b the active set took
    # 446 iterations and stopped unconverged (each step tilting a face held at its contact
    # dug its released neighbour in); softened until they are within 1e-5 it converges
    res = run_confinement(ConfinementParameters(contact="surface", mesh_size=0.14, error_estimate="none", sensitivities=False), progress=False,
                          outputs=("summary",))
    stage = res.stages["confined"]
    assert stage.converged and stage.iterations < 120 and stage.relative_force < 1e-10
    assert res.geometry["confined"].ok and res.geometry["confined"].deepest_face <= 1e-6 * 0.7
    assert res.c == pytest.approx(77.372, abs=0.01)
