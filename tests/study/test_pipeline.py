"""The study's seams: one pipeline for parameter runs and scenes, one source of defaults, one
table of obstacle kinds, the framework's one optimizer entry."""

import warnings

import numpy as np
import pytest

import shapeopt as so
from shapeopt.errors import ParameterError, ShapeOptError, ShapeOptWarning
from shapeopt.optimize import METHODS
from shapeopt_hydrogel.cli import parameters_from_args as cli_parameters
from shapeopt_hydrogel.cli import build_parser
from shapeopt_hydrogel.obstacles import Beads, Ellipsoid, Plane, Sphere, Superellipsoid
from shapeopt_hydrogel.scene import OBSTACLE_KINDS, SCENE_KEYS, SceneError, build_case, parse_scene, run_scene
from shapeopt_hydrogel.study import (
    DEFAULT_MESH_SIZE,
    ConfinementParameters,
    gel_functional,
    reference_ball,
    run_confinement,
    solve_equilibrium,
)
from shapeopt_hydrogel.study import pipeline
from shapeopt_hydrogel.study.model import initial_phi
from shapeopt_hydrogel.study.parameters import QUALITY_PRESETS

TINY = dict(beads=5, mesh_size=0.5, max_iterations=15, error_estimate="none")


@pytest.fixture
def stages_run(monkeypatch):
    """The names of the stages the pipeline solves, in order, recorded as they start."""
    names = []
    confine = pipeline.confine

    def recording(*args, **kwargs):
        names.append(kwargs.get("name", "confined"))
        return confine(*args, **kwargs)

    monkeypatch.setattr(pipeline, "confine", recording)
    return names


def test_scene_and_parameters_give_identical_c_through_the_one_pipeline(tmp_path, stages_run):
    params = ConfinementParameters(**{**TINY, "error_estimate": "pair"})
    res = run_confinement(params, progress=False, outputs=())
    assert stages_run == ["free", "confined"] * 2  # the case, then its partner on the coarser mesh
    centers = ", ".join("[" + ", ".join(repr(float(v)) for v in c) + "]" for c in res.bead_centers)
    scene = parse_scene(f"""
[gel]
mesh_size = {params.mesh_size}

[beads]
centers = [{centers}]
radius = {params.bead_radius}

[solver]
max_iterations = {params.max_iterations}

[output]
free_reference = true
write = []
""")
    out = run_scene(scene, out_dir=tmp_path / "scene", progress=False)
    assert stages_run == ["free", "confined"] * 4
    assert np.array_equal(out.bead_centers, res.bead_centers)
    assert (out.V_i, out.V_free, out.V_conf) == (res.V_i, res.V_free, res.V_conf)
    assert out.c == res.c
    assert res.mesh_error.method == "coarser-mesh pair" and res.c_error > 0
    same = ("error", "c_coarse", "method", "coarse_tetrahedra")
    assert [getattr(out.mesh_error, k) for k in same] == [getattr(res.mesh_error, k) for k in same]
    assert out.stages["confined"].iterations == res.stages["confined"].iterations
    # (15 iterations: neither path has derivatives of c, and both say why)
    assert out.record.sensitivities == res.record.sensitivities
    assert "did not converge" in res.record.sensitivities["reason"]


def test_a_scene_without_a_free_state_solves_the_confined_stage_only(tmp_path, stages_run):
    scene = parse_scene("[gel]\nmesh_size = 0.5\n[solver]\nmax_iterations = 3\n[output]\nwrite = []\n")
    out = run_scene(scene, out_dir=tmp_path, progress=False)
    assert stages_run == ["confined"]
    assert out.free is None and out.c is None and set(out.stages) == {"confined"}


# -- one table of obstacle kinds -----------------------------------------------------------
SHAPES = """\
[gel]
mesh_size = 0.5

[beads]
centers = [[0.0, 0.0, 3.0], [0.0, 3.0, 0.0]]
radius = 0.5

[[wall]]
normal = [0, 0, 1]
offset = -2

[[sphere]]
center = [3.0, 0.0, 0.0]
radius = 0.5

[[ellipsoid]]
center = [-3.0, 0.0, 0.0]
radii = [0.5, 0.6, 0.7]

[[superellipsoid]]
center = [0.0, -3.0, 0.0]
radii = 0.5
"""


def test_the_obstacle_table_is_the_schema():
    assert set(OBSTACLE_KINDS) <= SCENE_KEYS[""]
    for table, kind in OBSTACLE_KINDS.items():
        assert SCENE_KEYS[table] == kind.key_names


def test_the_obstacle_table_validates_every_kind_naming_the_line():
    text = SHAPES.replace("radius = 0.5\n\n[[ellipsoid]]", "radius = 0.5\ncolour = 1\n\n[[ellipsoid]]")
    with pytest.raises(SceneError, match=r":15: sphere\[0\].colour: unknown key \(allowed here: center, radius\)"):
        parse_scene(text)
    with pytest.raises(SceneError, match=r"sphere\[0\]: a sphere needs radius"):
        parse_scene(SHAPES.replace("center = [3.0, 0.0, 0.0]\nradius = 0.5", "center = [3.0, 0.0, 0.0]"))
    with pytest.raises(SceneError, match=r":22: superellipsoid\[0\].radii: must be > 0"):
        parse_scene(SHAPES.replace("radii = 0.5", "radii = -0.5"))
    with pytest.raises(SceneError, match=r"wall\[0\].normal: must not be zero"):
        parse_scene(SHAPES.replace("normal = [0, 0, 1]", "normal = [0, 0, 0]"))
    with pytest.raises(SceneError, match=r"beads: give exactly one of count or centers"):
        parse_scene(SHAPES.replace("radius = 0.5\n\n[[wall]]", "radius = 0.5\ncount = 3\n\n[[wall]]"))


def test_the_obstacle_table_builds_every_kind_in_its_order():
    case, built = build_case(parse_scene(SHAPES), progress=False)
    assert [type(o) for o in case.obstacles] == [Beads, Plane, Sphere, Ellipsoid, Superellipsoid]
    assert list(OBSTACLE_KINDS) == ["beads", "wall", "sphere", "ellipsoid", "superellipsoid"]
    assert built["constraints"][0] == "Beads(2, radius=0.5)"
    assert built["constraints"][1:-1] == [repr(o) for o in case.obstacles[1:]]
    assert built["constraints"][-1].startswith("MeanRotation") and case.hold_rotation  # a generated ball
    assert np.array_equal(case.bead_centers, [[0.0, 0.0, 3.0], [0.0, 3.0, 0.0]]) and case.bead_radius == 0.5
    assert np.array_equal(case.obstacles[4].radii, [0.5, 0.5, 0.5]) and case.obstacles[4].n == 4


# -- one source of defaults ------------------------------------------------------------------
def test_cli_defaults_are_the_parameter_defaults():
    defaults = ConfinementParameters.defaults()
    parser = build_parser()
    # (restarts check one confined answer: an option of confine alone; the free gel has no
    # beads, so no patches facing them; convergence writes no image)
    for command, absent in (("confine", set()),
                            ("free", {"beads", "bead_radius", "bead_stiffness", "image_resolution", "hold_rotation", "contact",
                                      "continuation", "self_contact", "restarts", "error_estimate", "sensitivities",
                                      "contact_mesh_size", "contact_patch_radius"}),
                            ("sweep", {"beads", "restarts"}),
                            ("converge", {"restarts", "error_estimate", "sensitivities", "image_resolution"})):
        parsed = parser.parse_args([command])
        args = vars(parsed)
        assert set(defaults) - set(args) == absent
        resolved = cli_parameters(parsed)  # the mesh options are None until a --quality resolves them
        # (and the contact until the protocol does: the whole surface, the paper's vertices)
        plain = ConfinementParameters()
        for name in set(defaults) & set(args):
            assert getattr(resolved, name) == getattr(plain, name), (command, name)
    assert cli_parameters(parser.parse_args(["confine", "--protocol", "paper"])).contact == "vertices"


def test_a_quality_preset_sets_the_mesh_and_explicit_options_win():
    parser = build_parser()
    draft = cli_parameters(parser.parse_args(["confine", "--quality", "draft"]))
    q = QUALITY_PRESETS["draft"]
    assert (draft.mesh_size, draft.refinements, draft.surface_mesh_size) == (q.mesh_size, q.refinements, 0.24)
    # smaller beads: the surface follows the beads' rule, two swollen edges per bead radius
    small = cli_parameters(parser.parse_args(["confine", "--quality", "draft", "--bead-radius", "0.5"]))
    assert small.surface_mesh_size == pytest.approx(0.5 / (2 * 3 ** (1 / 3)))
    assert ConfinementParameters.preset("default").surface_mesh_size is None
    mine = cli_parameters(parser.parse_args(["confine", "--quality", "publication", "--refinements", "0",
                                             "--surface-mesh-size", "0.15"]))
    assert mine.refinements == 0 and mine.mesh_size == QUALITY_PRESETS["publication"].mesh_size
    assert mine.surface_mesh_size == 0.15
    assert QUALITY_PRESETS["publication"].refinements == 1
    assert ConfinementParameters.preset("default") == ConfinementParameters()
    with pytest.raises(ShapeOptError, match="quality must be one of draft, default, publication"):
        ConfinementParameters.preset("best")
    with pytest.raises(SystemExit):
        parser.parse_args(["confine", "--quality", "best"])


def test_cli_method_help_lists_the_registered_methods(capsys):
    with pytest.raises(SystemExit):
        build_parser().parse_args(["confine", "--help"])
    help_text = " ".join(capsys.readouterr().out.split())
    for name in METHODS:
        assert name in help_text


def test_a_scene_uses_the_study_defaults():
    case, built = build_case(parse_scene("[gel]\n"), progress=False)
    params = ConfinementParameters()
    assert DEFAULT_MESH_SIZE == params.mesh_size == 0.2
    assert np.array_equal(case.reference.vertices, reference_ball(params).vertices)
    assert built["phi0"] == initial_phi(params)
    assert built["network"] == params.network
    assert (case.solver.method, case.solver.max_iterations, case.solver.etol, case.solver.ctol) == (
        params.method, params.max_iterations, params.etol, params.ctol)
    assert case.image_resolution == params.image_resolution


def test_a_mesh_file_holds_the_rotation_when_its_surface_is_a_sphere(tmp_path):
    """The rotation is a symmetry only when the reference is a ball: the paper's mesh (its
    surface within 1.2 % of a sphere) has it held; the same mesh stretched into an ellipsoid
    leaves it free (a real degree of freedom there); the scene's own setting wins."""
    from pathlib import Path

    import shapeopt as so
    from shapeopt_hydrogel.scene.build import is_ball

    paper = Path(__file__).resolve().parents[2] / "examples" / "data" / "sphereweighted.mesh"
    ball = so.read(paper)
    ellipsoid = ball.with_vertices(ball.vertices * [1.0, 1.0, 1.3])
    so.write(tmp_path / "ellipsoid.vtu", ellipsoid)
    assert is_ball(ball) and not is_ball(ellipsoid)
    beads = "[beads]\ncenters = [[0.0, 0.0, 2.1]]\nradius = 0.7\n"
    for mesh, held in ((paper, True), (tmp_path / "ellipsoid.vtu", False)):
        case, built = build_case(parse_scene(f"[gel]\nmesh = '{mesh}'\n{beads}"), progress=False)
        assert case.hold_rotation is held
        assert any(c.startswith("MeanRotation") for c in built["constraints"]) is held
    case, _ = build_case(parse_scene(f"[gel]\nmesh = '{paper}'\n{beads}[solver]\nhold_rotation = false\n"),
                         progress=False)
    assert not case.hold_rotation
    case, _ = build_case(parse_scene(f"[gel]\nmesh = '{paper}'\n"), progress=False)
    assert not case.hold_rotation  # nothing to hold it against: no obstacles


def test_a_scene_quality_preset_gives_the_study_preset_mesh():
    scene = parse_scene("[gel]\nquality = 'draft'\n[beads]\ncenters = [[0.0, 0.0, 1.7]]\nradius = 0.7\n")
    case, _ = build_case(scene, progress=False)
    params = ConfinementParameters.preset("draft")
    assert np.array_equal(case.reference.vertices, reference_ball(params).vertices)
    refined = parse_scene("[gel]\nmesh_size = 0.8\nrefinements = 1\n")
    case, _ = build_case(refined, progress=False)
    assert case.reference.count(3) == 8 * reference_ball(ConfinementParameters(mesh_size=0.8)).count(3)
    with pytest.raises(SceneError, match="quality.*'draft', 'default', 'publication'"):
        parse_scene("[gel]\nquality = 'best'\n")
    with pytest.raises(SceneError, match="refinements"):
        parse_scene("[gel]\nrefinements = -1\n")


# -- the stage runner and the optimizer's one entry ----------------------------------------
def test_methods_are_validated_against_the_registry():
    for name in METHODS:
        assert ConfinementParameters(method=name).method == name
    ConfinementParameters(method="lbfgs+newton")
    with pytest.raises(ParameterError, match="newton"):
        ConfinementParameters(method="newton+teleport")
    with pytest.raises(SceneError, match=r"solver.method: must be one of .*lbfgs"):
        parse_scene("[gel]\n[solver]\nmethod = 'teleport'\n")


def test_stage_counts_the_optimizers_rejected_trials_and_lets_warnings_through(monkeypatch):
    params = ConfinementParameters(mesh_size=0.6, surface_mesh_size=0.6)
    mesh = reference_ball(params)
    gel = gel_functional(mesh.copy(), params)
    problem = so.OptimizationProblem(mesh)
    problem.add_energy(gel)
    results = []
    minimize = so.ShapeOptimizer.minimize

    def spy(self, method, n=1, callback=None, **options):
        warnings.warn("news for the user", ShapeOptWarning)
        results.append(minimize(self, method, n, callback, **options))
        return results[-1]

    monkeypatch.setattr(so.ShapeOptimizer, "minimize", spy)
    with pytest.warns(ShapeOptWarning, match="news for the user"):
        stage = solve_equilibrium(problem, mesh, "free", method="relax+newton", max_iterations=5, progress=False)
    assert [r.method for r in results] == ["relax", "newton"]
    assert stage.method == "relax+newton"
    assert stage.rejected_trials == sum(r.rejected_trials for r in results)
    assert stage.iterations == sum(r.iterations for r in results)
    with pytest.raises(ParameterError, match="method"):
        solve_equilibrium(problem, mesh, "free", method="teleport", progress=False)


# -- the imports go one way ----------------------------------------------------------------
def _study_imports():
    """``{module: modules of the package it imports}`` for every module of the study, its
    imports inside functions included."""
    import ast
    from pathlib import Path

    import shapeopt_hydrogel.study as study

    imports = {}
    for path in Path(study.__file__).parent.glob("*.py"):
        name = path.stem
        found = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom):
                target = "." * node.level + (node.module or "")
                found |= {f"{target}.{a.name}" if target == "." else target for a in node.names}
            elif isinstance(node, ast.Import):
                found |= {a.name for a in node.names}
        imports[name] = found
    return imports


def test_the_study_never_imports_the_scenes_and_its_modules_import_one_way():
    imports = _study_imports()
    scenes = {m: sorted(i for i in found if "scene" in i) for m, found in imports.items()}
    assert not any(scenes.values()), scenes
    local = {m: {i.lstrip(".").split(".")[0] for i in found if i.startswith(".") and not i.startswith("..")}
             for m, found in imports.items() if m != "__init__"}
    done, visiting = set(), []

    def visit(module):  # a depth-first walk: meeting a module on the current path is a circle
        assert module not in visiting, f"import circle: {' -> '.join(visiting + [module])}"
        if module in done or module not in local:
            return
        visiting.append(module)
        for other in local[module]:
            visit(other)
        visiting.pop()
        done.add(module)

    for module in local:
        visit(module)
