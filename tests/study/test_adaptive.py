"""Meshes graded towards the contacts (contact_mesh_size): fine where the beads press, coarse
inside; the study's option, its command-line flag and scene key, and a confined run on such
a mesh against the ungraded one."""

import numpy as np
import pytest

from shapeopt.errors import ParameterError
from shapeopt_hydrogel.beads import place_beads
from shapeopt_hydrogel.cli import build_parser, parameters_from_args
from shapeopt_hydrogel.scene import SceneError, build_case, parse_scene
from shapeopt_hydrogel.study import ConfinementParameters, reference_ball, run_confinement, run_sweep
from shapeopt_hydrogel.study.model import contact_patch_radius

# 6 beads: c falls monotonically as the mesh is refined (the 20-bead case has several nearby
# equilibria); a coarse ball whose surface still resolves beads of radius 0.7
SMALL = dict(beads=6, bead_radius=0.7, mesh_size=0.5, surface_mesh_size=0.3, image_resolution=16,
             error_estimate="none", sensitivities=False)
CONTACT_H = 0.2


def _edges(mesh):
    X = mesh.vertices[mesh.cells(1)]
    return np.linalg.norm(X[:, 1] - X[:, 0], axis=1), X.mean(axis=1)


def test_graded_reference_is_fine_on_the_patches_facing_the_beads():
    params = ConfinementParameters(**SMALL, contact_mesh_size=CONTACT_H)
    mesh = reference_ball(params)
    centers = place_beads(params.beads, params.bead_radius, params.gel_radius, seed=params.seed)
    facing = centers / np.linalg.norm(centers, axis=1, keepdims=True)
    lengths, mid = _edges(mesh)
    to_patch = np.linalg.norm(mid[:, None, :] - facing[None], axis=2).min(axis=1)
    near = to_patch < 0.5 * contact_patch_radius(params)
    core = np.linalg.norm(mid, axis=1) < 0.4
    assert near.sum() > 200 and core.sum() > 10
    assert 0.7 * CONTACT_H < np.median(lengths[near]) < 1.4 * CONTACT_H
    # the patches (radius 0.49) and the grading (0.3) reach the centre: 0.2 + 0.3 * 0.51 there
    assert np.median(lengths[core]) > 1.3 * np.median(lengths[near])
    assert mesh.count(3) > 2 * reference_ball(ConfinementParameters(**SMALL)).count(3)
    assert (mesh.signed_measures() > 0).all()


@pytest.fixture(scope="module")
def runs():
    outputs = ("summary", "profiles")  # the profiles need the Cauchy-Green maps
    # held at the vertices: held on the whole surface the coarse uniform mesh's faces stand off
    # the beads by their chord error (43.02 against 38.09 % graded; docs/speed-accuracy.md),
    # which is the chord, not the grading, this test is about
    uniform = run_confinement(ConfinementParameters(**SMALL, contact="vertices"), progress=False, outputs=outputs)
    graded = run_confinement(ConfinementParameters(**SMALL, contact_mesh_size=CONTACT_H, contact="vertices"),
                             progress=False, outputs=outputs)
    return uniform, graded


def test_graded_run_converges_to_the_uniform_answer(runs):
    uniform, graded = runs
    assert uniform.converged and graded.converged
    assert graded.reference.count(3) > 2 * uniform.reference.count(3)
    # measured: 34.82 % (739 tetrahedra) and 34.60 % (2,731); meshes of this resolution scatter
    # by a few tenths, and the nested uniform family of the draft mesh moves 1.2 points per
    # halving (35.10 -> 33.88 %): a graded mesh that changed the physics would miss by more
    assert abs(graded.c - uniform.c) < 1.0
    assert not graded.untouched  # every bead touches the gel


def test_cauchy_green_maps_on_the_graded_mesh(runs):
    _, graded = runs
    I1, I3 = graded.analysis.I1, graded.analysis.I3
    assert I1.shape == I3.shape == (graded.reference.count(3),)
    assert np.all(np.isfinite(I1)) and np.all(I3 > 0)
    # tr C / 3 >= det(C)^(1/3) for every element (AM-GM on the eigenvalues of C)
    assert np.all(I1 / 3.0 >= np.cbrt(I3) * (1 - 1e-9))
    # the confined gel is compressed relative to the free one
    assert np.median(I3) < 1.0


def test_command_line_and_presets_take_the_option():
    args = build_parser().parse_args(["confine", "--contact-mesh-size", "0.1", "--contact-patch-radius", "0.3"])
    params = parameters_from_args(args)
    assert params.contact_mesh_size == 0.1 and params.contact_patch_radius == 0.3
    draft = parameters_from_args(build_parser().parse_args(["confine", "--quality", "draft",
                                                            "--contact-mesh-size", "0.12"]))
    assert draft.contact_mesh_size == 0.12 and draft.mesh_size == 0.4
    plain = parameters_from_args(build_parser().parse_args(["confine"]))
    assert plain.contact_mesh_size is None and plain.contact_patch_radius is None
    assert ConfinementParameters().contact_patch_radius is None
    assert contact_patch_radius(ConfinementParameters()) == pytest.approx(0.7 / 3 ** (1 / 3))


def test_bad_uses_name_what_to_change():
    with pytest.raises(ParameterError, match="beads = 0"):
        ConfinementParameters(beads=0, contact_mesh_size=0.1)
    with pytest.raises(ParameterError, match="contact_mesh_size"):
        ConfinementParameters(contact_mesh_size=-0.1)
    with pytest.raises(ParameterError, match="not finer than the ball's surface edge"):
        reference_ball(ConfinementParameters(**SMALL, contact_mesh_size=0.35))
    with pytest.raises(ParameterError, match="run confine per bead count"):
        run_sweep([5, 10], ConfinementParameters(**SMALL, contact_mesh_size=CONTACT_H), progress=False)


SCENE = """
[gel]
mesh_size = 0.5
surface_mesh_size = 0.3
{extra}

[beads]
count = 6
radius = 0.7
"""


def test_scene_key_grades_the_mesh():
    graded, _ = build_case(parse_scene(SCENE.format(extra=f"contact_mesh_size = {CONTACT_H}")), progress=False)
    plain, _ = build_case(parse_scene(SCENE.format(extra="")), progress=False)
    assert graded.reference.count(3) > 2 * plain.reference.count(3)
    # the same mesh as the study's for the same case
    study = reference_ball(ConfinementParameters(**SMALL, contact_mesh_size=CONTACT_H))
    assert graded.reference.count(3) == study.count(3)
    assert np.allclose(graded.reference.vertices, study.vertices)


def test_scene_key_errors():
    with pytest.raises(SceneError, match=r"gel.contact_mesh_size: .*needs a \[beads\] table"):
        parse_scene("[gel]\ncontact_mesh_size = 0.1\n")
    with pytest.raises(SceneError, match=r"gel.contact_patch_radius: .*give that too"):
        parse_scene(SCENE.format(extra="contact_patch_radius = 0.3"))
    with pytest.raises(SceneError, match=r"gel.contact_mesh_size"):
        parse_scene(SCENE.format(extra="contact_mesh_size = -1"))
