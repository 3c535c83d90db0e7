"""Scene files: validation with key and line, restricted expressions, nothing written on error."""

import json
from pathlib import Path

import numpy as np
import pytest

from shapeopt_hydrogel.cli import main
from shapeopt_hydrogel.scene import Expression, SceneError, load_scene, parse_scene

GOOD = """\
name = "tiny"

[gel]
radius = 1.0
mesh_size = 0.5
swelling_ratio = 3.0

[[gel.region]]
where = "z > 0.2"
elastic = "1 + 0.5 * z"

[[wall]]
normal = [0.0, 0.0, 1.0]
offset = -1.0

[[energy]]
functional = "SurfaceTension"
parameters = { sigma = 0.01 }

[solver]
max_iterations = 60

[output]
write = ["summary", "meshes"]
"""


@pytest.mark.parametrize("text", ["__import__('os').system('true')", "x.__class__", "open('f')", "[1, 2]",
                                  "lambda: 1", "q + 1", "'a'", "x[0]"])
def test_expression_rejects_anything_but_arithmetic(text):
    with pytest.raises(ValueError):
        Expression(text)


def test_expression_evaluates_on_points():
    P = np.array([[0.0, 0.0, 1.0], [3.0, 4.0, 0.0]])
    assert np.allclose(Expression("r + 2 * z")(P), [3.0, 5.0])
    assert np.array_equal(Expression("z > 0.5 and x < 1")(P), [1.0, 0.0])
    assert np.allclose(Expression("sqrt(x**2 + y**2) + pi")(P), [np.pi, 5 + np.pi])


def test_unknown_key_names_key_and_line():
    text = GOOD.replace("swelling_ratio = 3.0", "swelling_ratio = 3.0\ncolour = 1")
    with pytest.raises(SceneError, match=r":7: gel.colour: unknown key"):
        parse_scene(text)


def test_bad_value_and_bad_expression_name_their_key():
    with pytest.raises(SceneError, match=r":10: gel.region\[0\].elastic: bad expression"):
        parse_scene(GOOD.replace('"1 + 0.5 * z"', '"__import__(1)"'))
    with pytest.raises(SceneError, match=r":14: wall\[0\].offset"):
        parse_scene(GOOD.replace("offset = -1.0", 'offset = "low"'))
    with pytest.raises(SceneError, match=r"energy\[0\].functional: unknown functional"):
        parse_scene(GOOD.replace('"SurfaceTension"', '"NoSuchThing"'))


def test_bad_scene_leaves_the_output_directory_untouched(tmp_path, capsys):
    scene = tmp_path / "bad.toml"
    scene.write_text(GOOD.replace("[solver]", "[solver]\nmethod = 'teleport'"))
    out = tmp_path / "out"
    assert main(["run", str(scene), "--out", str(out), "--quiet"]) == 2
    assert "solver.method" in capsys.readouterr().err
    assert not out.exists()
    # an error found while building (a wall cutting into the gel) also writes nothing
    scene.write_text(GOOD.replace("offset = -1.0", "offset = 0.0"))
    assert main(["run", str(scene), "--out", str(out), "--quiet"]) == 2
    assert not out.exists()


def test_good_scene_runs_and_builds_only_what_it_names(tmp_path):
    scene = tmp_path / "tiny.toml"
    scene.write_text(GOOD)
    out = tmp_path / "out"
    assert main(["run", str(scene), "--out", str(out), "--quiet"]) == 0
    assert {p.name for p in out.iterdir()} == {"summary.json", "confined.vtu", "confined_surface.vtu"}
    loaded = load_scene(scene)
    assert loaded.name == "tiny"


def test_a_scene_may_hold_the_gels_whole_surface(tmp_path):
    from shapeopt_hydrogel.scene import build_case

    held = GOOD.replace("max_iterations = 60", 'max_iterations = 60\ncontact = "surface"')
    case, _ = build_case(parse_scene(held))
    assert case.contact == "surface" and build_case(parse_scene(GOOD))[0].contact == "surface"  # the default
    at_vertices = GOOD.replace("max_iterations = 60", 'max_iterations = 60\ncontact = "vertices"')
    assert build_case(parse_scene(at_vertices))[0].contact == "vertices"
    scene = tmp_path / "held.toml"
    scene.write_text(held)
    out = tmp_path / "out"
    assert main(["run", str(scene), "--out", str(out), "--quiet"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["geometry"]["confined"]["ok"]
    with pytest.raises(SceneError, match=r"solver.contact: must be one of 'vertices', 'surface', got 'surfce' "
                                         r"\(did you mean 'surface'\?\)"):
        parse_scene(GOOD.replace("max_iterations = 60", 'max_iterations = 60\ncontact = "surfce"'))
    tethered = held + "\n[beads]\ncount = 4\nradius = 0.5\nstiffness = 1.0\n"
    case, _ = build_case(parse_scene(tethered))  # tethered beads hold the whole surface where they move
    assert case.contact == "surface" and any(getattr(o, "stiffness", None) == 1.0 for o in case.obstacles)


def test_a_scene_reaches_a_large_swelling_through_smaller_ones(tmp_path):
    from shapeopt_hydrogel.scene import build_case

    far = GOOD.replace("swelling_ratio = 3.0", "swelling_ratio = 4.5")
    case, _ = build_case(parse_scene(far))
    assert case.continuation.ratios == [3.0]
    gel, energies = case.continuation.gel_at(3.0)
    from shapeopt_hydrogel import phi0_for_swelling_ratio

    assert gel.phi0 == pytest.approx(phi0_for_swelling_ratio(3.0)) and len(energies) == len(case.energies)
    assert case.continuation.target == 4.5
    assert build_case(parse_scene(GOOD))[0].continuation is None  # r_sw 3: none needed
    off = far.replace("max_iterations = 60", 'max_iterations = 60\ncontinuation = "off"')
    assert build_case(parse_scene(off))[0].continuation is None
    with pytest.raises(SceneError, match="solver.continuation: must be one of 'auto', 'off'"):
        parse_scene(far.replace("max_iterations = 60", 'max_iterations = 60\ncontinuation = "on"'))
    scene = tmp_path / "far.toml"
    scene.write_text(far)
    out = tmp_path / "out"
    assert main(["run", str(scene), "--out", str(out), "--quiet"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert [s["swelling_ratio"] for s in summary["continuation"]["steps"]] == [3.0]
    assert summary["continuation"]["steps"][0]["converged"]


EXAMPLE_SCENES = sorted((Path(__file__).resolve().parents[2] / "examples" / "scenes").glob("*.toml"))
#: scenes whose solve is a slow study: held on the whole surface, the default, the
#: supersphere-and-wall scene takes 88 iterations and about 90 s, the path samples of its
#: barrier against the superellipsoid most of it (docs/speed-accuracy.md); run with -m benchmark
SLOW_SCENES = {"supersphere_wall", "random_packing", "fig3_nb30"}  # 13 s and more on 2 cores
#: the example scene whose run also solves its partner for the error bar (the others leave it out)
ESTIMATED_SCENE = "fig3_nb10"


@pytest.mark.parametrize("path", [pytest.param(p, marks=pytest.mark.benchmark) if p.stem in SLOW_SCENES else p
                                  for p in EXAMPLE_SCENES], ids=[p.stem for p in EXAMPLE_SCENES])
def test_every_example_scene_confines_what_it_names(path, tmp_path):
    from shapeopt_hydrogel.scene import load_scene, run_scene

    scene = load_scene(path)
    output = scene.data.setdefault("output", {})
    output["write"] = ["summary"]  # the solve and its checks, no figures
    if path.stem != ESTIMATED_SCENE:
        output["error_estimate"] = "none"  # (the partner's solve is measured on one scene)
    res = run_scene(scene, out_dir=tmp_path, progress=False)
    assert res.converged and all(r.ok for r in res.geometry.values())
    if path.stem == ESTIMATED_SCENE:
        error = res.mesh_error
        assert error.method == "coarser-mesh pair" and error.coarse_converged and error.c_coarse > res.c > 0
        assert json.loads((tmp_path / "summary.json").read_text())["c_error"] == error.error
    assert res.untouched == []  # every obstacle it names touches the gel
    free_volume = 3.0 * res.V_i  # every example swells threefold when free
    assert res.V_conf < 0.95 * free_volume


def test_a_scenes_gravity_is_the_gels_weight_fixed_by_its_reference():
    """Gravity in a scene gets the gel's reference (a mass per reference volume), and
    ``buoyant_density`` makes it the polymer's weight in its solvent."""
    import shapeopt as so
    from shapeopt_hydrogel.scene import build_case

    def gravity(parameters):
        case, _ = build_case(parse_scene(GOOD + f'\n[[energy]]\nfunctional = "Gravity"\nparameters = {parameters}\n'))
        (weight,) = [f for f, _ in case.energies if isinstance(f, so.Gravity)]
        return case, weight

    case, weight = gravity("{ density = 0.5, g = 2.0 }")
    assert weight.reference is case.reference
    assert weight.mass == pytest.approx(0.5 * so.Volume().total(case.reference))
    case, weight = gravity("{ buoyant_density = 0.5, g = 2.0 }")
    phi0 = case.gel.phi0 if isinstance(case.gel.phi0, float) else case.gel.phi0.values
    assert weight.mass == pytest.approx(0.5 * float(np.sum(phi0 * case.reference.measures(3))))
    _, current = gravity('{ density = 0.5, per = "current" }')
    assert current.reference is None
    with pytest.raises(SceneError, match="either buoyant_density .* or density"):
        gravity("{ buoyant_density = 0.5, density = 1.0 }")
    with pytest.raises(SceneError, match="does not take these parameters"):
        gravity("{ buoyant_density = 0.5, sigma = 1.0 }")
    with pytest.raises(SceneError, match="an option name, got 'z [+] 1'"):  # never an expression
        gravity('{ density = "z + 1" }')
