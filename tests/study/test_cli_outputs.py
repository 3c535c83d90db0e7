"""``--outputs``: a run computes and writes what it names and nothing else (``summary`` alone
renders nothing and loads no plotting library), unknown names fail with exit 2 and the
closest name, and the one table of outputs is what the analysis, the writers and the scene
schema read."""

import json
import subprocess
import sys

import pytest

from shapeopt_hydrogel.cli import main
from shapeopt_hydrogel.study import ConfinementParameters, run_confinement
from shapeopt_hydrogel.study.output_kinds import (
    ANALYSES,
    FIGURES,
    FREE_DEFAULT_OUTPUTS,
    FREE_OUTPUTS,
    OUTPUT_KINDS,
    OUTPUTS,
    needed_analyses,
    select_outputs,
)

# the tiny confined case of test_outputs (the outputs' machinery, not the contact), without
# the error estimate and the sensitivities: a few seconds
TINY = ["--beads", "5", "--max-iterations", "200", "--error-estimate", "none", "--no-sensitivities",
        "--mesh-size", "0.5", "--surface-mesh-size", "0.3", "--image-resolution", "24", "--contact", "vertices",
        "--quiet"]
TINY_PARAMS = dict(beads=5, max_iterations=200, error_estimate="none", sensitivities=False, mesh_size=0.5,
                   surface_mesh_size=0.3, image_resolution=24, contact="vertices")


def test_summary_alone_writes_the_summary_and_loads_no_plotting_library(tmp_path):
    script = ("import json, sys\nfrom shapeopt_hydrogel.cli import main\n"
              f"status = main(['confine', *{TINY!r}, '--outputs', 'summary', '--out', 'res'])\n"
              "print('RESULT=' + json.dumps([status, [m for m in ('matplotlib', 'pyvista', 'vtkmodules') "
              "if m in sys.modules]]))\n")
    run = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, cwd=tmp_path, timeout=300)
    assert run.returncode == 0, run.stderr
    status, loaded = json.loads(run.stdout.split("RESULT=")[-1])
    assert status == 0
    assert loaded == []
    assert {p.name for p in (tmp_path / "res").iterdir()} == {"summary.json"}
    summary = json.loads((tmp_path / "res" / "summary.json").read_text())
    # what the summary reports is computed: c, the strain's extremes, the contact forces
    assert summary["c"] > 0
    assert summary["strain"]["I1_max"] > 0
    assert summary["contact"]["contact_vertices"] > 0
    assert "output" in summary["timings"]


def test_a_figure_writes_its_own_files_only(tmp_path, capsys):
    out = tmp_path / "res"
    assert main(["confine", *TINY, "--outputs", "slice,summary,slice", "--out", str(out)]) == 0
    assert {p.name for p in out.iterdir()} == {"summary.json", "slice_trCG.png", "slice_trCG.csv"}
    assert "wrote 3 files" in capsys.readouterr().out


def test_the_analyses_follow_the_outputs():
    params = ConfinementParameters(**TINY_PARAMS)
    summary = run_confinement(params, progress=False, outputs=("summary",)).analysis
    assert summary.I1 is not None and summary.forces is not None and summary.pressure is not None
    # what only a figure shows is not computed
    assert summary.image is None and summary.strain_slice is None and summary.profiles is None
    image = run_confinement(params, progress=False, outputs=("image",)).analysis
    assert image.image is not None
    assert image.I1 is None and image.forces is None and image.contact_profile is None


def test_free_writes_what_it_is_asked_for(tmp_path):
    out = tmp_path / "free"
    assert main(["free", "--mesh-size", "0.6", "--surface-mesh-size", "0.6", "--quiet", "--outputs", "meshes,history",
                 "--out", str(out)]) == 0
    assert {p.name for p in out.iterdir()} == {"free.vtu", "free_surface.vtu", "history_free.csv"}


@pytest.mark.parametrize("argv, message", [
    (["confine", "--outputs", "sumary"], "unknown output 'sumary' (did you mean 'summary'?)"),
    (["confine", "--outputs", "summary,renders"], "unknown output 'renders' (did you mean 'render'?)"),
    (["free", "--outputs", "contact"], "unknown output 'contact' (not written by this command)"),
    (["confine", "--outputs", ","], "give at least one output"),
])
def test_unknown_outputs_are_exit_2_with_the_closest_name(tmp_path, capsys, argv, message):
    out = tmp_path / "never"
    assert main([*argv, "--out", str(out), "--quiet"]) == 2
    assert message in capsys.readouterr().err
    assert not out.exists()


def test_select_outputs_keeps_the_order_given_once_each():
    assert select_outputs("render, summary,render") == ("render", "summary")
    assert select_outputs(["meshes"], FREE_OUTPUTS) == ("meshes",)


def test_the_one_table_of_outputs():
    from shapeopt_hydrogel.scene import schema
    from shapeopt_hydrogel.study import outputs

    assert OUTPUTS == tuple(OUTPUT_KINDS) and outputs.OUTPUTS is OUTPUTS and schema.OUTPUTS is OUTPUTS
    assert outputs.FIGURES is FIGURES
    assert set(FIGURES) == {"render", "image", "slice", "profiles", "forces", "contact"}
    assert all(FIGURES[name] in OUTPUT_KINDS[name].files for name in FIGURES)
    assert all(set(k.needs) <= set(ANALYSES) for k in OUTPUT_KINDS.values())
    assert set(FREE_DEFAULT_OUTPUTS) <= set(FREE_OUTPUTS) <= set(OUTPUTS)
    assert needed_analyses(OUTPUTS) == set(ANALYSES)
    # the summary reports no figure's analysis; the data outputs need none
    assert needed_analyses(["summary"]) == {"strain", "forces", "contact_profile"}
    assert needed_analyses(["beads", "history", "render"]) == set()


# a tiny scene (as in test_scene): a gel on a wall, writing its summary and meshes
SCENE = """\
name = "tiny"

[gel]
radius = 1.0
mesh_size = 0.5
swelling_ratio = 3.0

[[wall]]
normal = [0.0, 0.0, 1.0]
offset = -1.0

[solver]
max_iterations = 60

[output]
write = ["summary", "meshes"]
"""


def test_run_outputs_replace_the_scenes_list(tmp_path, capsys):
    scene = tmp_path / "tiny.toml"
    scene.write_text(SCENE)
    out = tmp_path / "out"
    assert main(["run", str(scene), "--outputs", "summary", "--out", str(out), "--quiet"]) == 0
    assert {p.name for p in out.iterdir()} == {"summary.json"}
    # a scene without beads has no contact profile: refused before any work
    never = tmp_path / "never"
    assert main(["run", str(scene), "--outputs", "summary,contact", "--out", str(never), "--quiet"]) == 2
    assert "the contact output needs beads" in capsys.readouterr().err
    assert not never.exists()
