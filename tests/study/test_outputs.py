"""Outputs that open cleanly: every VTU file reads back with one kind of cell and no NaN, the
beads as vertices with their radii and as spheres, a bad output directory refused before any
work, a directory written whole (never half, never mixed with an old run's files), every
figure of an unconverged run stamped, and the command's version."""

import importlib.metadata
import json
import subprocess
import sys

import meshio
import numpy as np
import pytest

import shapeopt
import shapeopt_hydrogel
from shapeopt_hydrogel.cli import main
from shapeopt_hydrogel.study import ConfinementParameters, run_free
from shapeopt_hydrogel.study import outputs as outputs_module
from shapeopt_hydrogel.study.output_dir import OutputDirectoryError, check_output_directory

# a coarse ball whose surface still resolves beads of radius 0.7 (as in test_cli); the
# outputs' machinery, not the contact: held at the vertices, the faster model on this mesh
TINY = ["--error-estimate", "none", "--mesh-size", "0.5", "--surface-mesh-size", "0.3", "--image-resolution", "24", "--contact", "vertices",
        "--quiet"]
TINY_FREE = dict(mesh_size=0.6, surface_mesh_size=0.6)


@pytest.fixture(scope="module")
def confined_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("confine") / "res"
    assert main(["confine", "--beads", "5", "--max-iterations", "200", "--out", str(out), *TINY]) == 0
    return out


def _arrays(mesh):
    yield from mesh.point_data.items()
    for name, blocks in mesh.cell_data.items():
        for block in blocks:
            yield name, block


def test_every_vtu_reads_back_with_one_cell_type_and_no_nan(confined_run):
    kinds = {"free.vtu": "tetra", "confined.vtu": "tetra", "free_surface.vtu": "triangle",
             "confined_surface.vtu": "triangle", "beads.vtu": "vertex", "beads_surface.vtu": "triangle"}
    assert {p.name for p in confined_run.glob("*.vtu")} == set(kinds)
    for name, kind in kinds.items():
        mesh = meshio.read(confined_run / name)
        assert [block.type for block in mesh.cells] == [kind], name
        for array_name, values in _arrays(mesh):
            assert np.all(np.isfinite(np.asarray(values, dtype=float))), (name, array_name)
    volume = meshio.read(confined_run / "confined.vtu")
    assert {"phi", "I1", "I3", "element_energy"} <= set(volume.cell_data)
    assert "contact_force" in volume.point_data
    surface = meshio.read(confined_run / "confined_surface.vtu")
    assert {"phi", "I1", "I3", "element"} <= set(surface.cell_data)
    assert {"contact_force", "contact_pressure", "in_contact"} <= set(surface.point_data)
    # every surface point is a boundary vertex of the volume, at the same place
    ids = surface.point_data["vertex"]
    assert np.allclose(surface.points, volume.points[ids])
    assert surface.point_data["in_contact"].sum() > 0
    # the free state is the strain's reference: CG = 1 there
    free = meshio.read(confined_run / "free.vtu")
    assert np.allclose(free.cell_data["I1"][0], 3.0) and np.allclose(free.cell_data["I3"][0], 1.0)
    # and shapeopt reads the volume file back as the tetrahedral mesh it wrote
    mesh, _, cell_data = shapeopt.read(confined_run / "confined.vtu", return_data=True)
    assert mesh.max_grade == 3 and mesh.count(3) == len(volume.cells[0].data)
    assert cell_data["I1"].shape == (mesh.count(3),)


def test_the_beads_read_back_with_their_count_and_radii(confined_run):
    summary = json.loads((confined_run / "summary.json").read_text())
    centers = np.asarray(summary["beads"]["centers"])
    beads = meshio.read(confined_run / "beads.vtu")
    assert len(beads.points) == 5 and len(beads.cells[0].data) == 5
    assert np.allclose(beads.points, centers)
    assert np.allclose(beads.point_data["radius"], 0.7) and np.allclose(beads.point_data["diameter"], 1.4)
    spheres = meshio.read(confined_run / "beads_surface.vtu")
    which = spheres.cell_data["bead"][0]
    assert sorted(set(which.tolist())) == list(range(5))
    for b in range(5):
        corners = np.unique(spheres.cells[0].data[which == b])
        assert np.allclose(np.linalg.norm(spheres.points[corners] - centers[b], axis=1), 0.7)


def test_the_figures_say_what_they_show(confined_run):
    profiles = np.genfromtxt(confined_run / "profiles.csv", delimiter=",", names=True)
    # the innermost bin starts at the centre and has elements: the profile starts there
    assert np.all(profiles["count"] > 0) and profiles["r_normalized"][0] < 0.5
    assert np.all(np.isfinite(profiles["I1_mean"]))


def test_a_bad_out_fails_at_once_with_one_line(tmp_path):
    a_file = tmp_path / "a_file"
    a_file.write_text("not a directory")
    foreign = tmp_path / "notes"
    foreign.mkdir()
    (foreign / "thesis.tex").write_text("mine")
    for out, says in ((a_file, "is a file"), (a_file / "sub", "is a file"), (foreign, "thesis.tex")):
        run = subprocess.run([sys.executable, "-m", "shapeopt_hydrogel.cli", "confine", "--out", str(out)],
                             capture_output=True, text=True, timeout=120)
        assert run.returncode == 2, run.stderr
        assert "Traceback" not in run.stderr and run.stdout == ""
        lines = run.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("hydrogel confine: error: --out") and says in lines[0]
    assert (foreign / "thesis.tex").read_text() == "mine"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a_file", "notes"]


def test_the_output_check_accepts_new_empty_and_previous_run_directories(tmp_path, monkeypatch):
    assert check_output_directory(tmp_path / "new" / "deeper") == tmp_path / "new" / "deeper"
    assert not (tmp_path / "new").exists()  # checking makes nothing
    (tmp_path / "empty").mkdir()
    check_output_directory(tmp_path / "empty")
    old = tmp_path / "old"
    old.mkdir()
    for name in ("summary.json", "confined.vtu", "history_free.csv", "forces.png"):
        (old / name).write_text("")
    check_output_directory(old)
    (old / "sub").mkdir()
    with pytest.raises(OutputDirectoryError, match="'sub/'"):
        check_output_directory(old)
    monkeypatch.chdir(tmp_path / "empty")
    with pytest.raises(OutputDirectoryError, match="working directory"):
        check_output_directory(".")


class _Interrupt(KeyboardInterrupt):
    """A Ctrl-C raised by the test itself (told apart from a real one)."""


def _interrupt_after_the_volume_file(monkeypatch):
    real = outputs_module.write_volume

    def write_then_interrupt(path, *args, **kwargs):
        real(path, *args, **kwargs)
        raise _Interrupt()  # Ctrl-C with one file written

    monkeypatch.setattr(outputs_module, "write_volume", write_then_interrupt)


def test_an_interrupted_write_leaves_no_partial_folder(tmp_path, monkeypatch):
    out = tmp_path / "run"
    _interrupt_after_the_volume_file(monkeypatch)
    with pytest.raises(_Interrupt):
        run_free(ConfinementParameters(**TINY_FREE), out_dir=out, progress=False)
    assert list(tmp_path.iterdir()) == []  # neither the directory nor a temporary one


def test_an_old_run_is_kept_until_the_new_one_is_complete_then_replaced_whole(tmp_path, monkeypatch):
    out = tmp_path / "run"
    first = run_free(ConfinementParameters(**TINY_FREE), out_dir=out, progress=False)
    assert sorted(p.name for p in first.files) == sorted(p.name for p in out.iterdir())
    assert all(p.parent == out for p in first.files)
    (out / "profiles.csv").write_text("an older run's table\n")  # a file the free run does not write
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    with monkeypatch.context() as m:
        _interrupt_after_the_volume_file(m)
        with pytest.raises(_Interrupt):
            run_free(ConfinementParameters(**TINY_FREE), out_dir=out, progress=False)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before  # untouched
    assert [p.name for p in tmp_path.iterdir()] == ["run"]
    second = run_free(ConfinementParameters(**TINY_FREE), out_dir=out, progress=False)
    assert sorted(p.name for p in out.iterdir()) == sorted(p.name for p in second.files)
    assert not (out / "profiles.csv").exists()  # nothing of the old run is mixed in
    assert [p.name for p in tmp_path.iterdir()] == ["run"]


def _reddish(path):
    from matplotlib.image import imread

    image = imread(path)[..., :3]
    return ((image[..., 0] > 0.8) & (image[..., 1] < 0.75) & (image[..., 2] < 0.75)).mean()


def test_every_figure_of_an_unconverged_run_is_stamped(tmp_path, monkeypatch):
    stamped = []
    real = outputs_module.mark_not_converged

    def record(path, reasons, stamp="NOT CONVERGED"):
        stamped.append((path.name, stamp))
        return real(path, reasons, stamp)

    monkeypatch.setattr(outputs_module, "mark_not_converged", record)
    out = tmp_path / "capped"
    assert main(["confine", "--beads", "5", "--max-iterations", "4", "--out", str(out), *TINY]) == 3
    pngs = sorted(p.name for p in out.glob("*.png"))
    assert len(pngs) == 6 and sorted(name for name, _ in stamped) == pngs
    assert all(stamp == "NOT CONVERGED" for _, stamp in stamped)
    # the sweep's figure too
    from shapeopt_hydrogel.study import run_sweep

    stamped.clear()
    params = ConfinementParameters(mesh_size=0.5, surface_mesh_size=0.3, max_iterations=3)
    result = run_sweep([5], params, jobs=1, out_dir=tmp_path / "sweep", progress=False)
    assert not result.rows[0]["converged"]
    assert stamped == [("sweep.png", "NOT CONVERGED")] and _reddish(tmp_path / "sweep" / "sweep.png") > 0.001


def test_version(capsys):
    version = importlib.metadata.version("shapeopt")
    assert shapeopt.__version__ == shapeopt_hydrogel.__version__ == version
    with pytest.raises(SystemExit) as exit_:
        main(["--version"])
    assert exit_.value.code == 0
    assert capsys.readouterr().out.strip() == f"hydrogel (shapeopt) {version}"


def test_unknown_scene_names_suggest_the_closest(tmp_path):
    from shapeopt_hydrogel.scene import SceneError, parse_scene

    with pytest.raises(SceneError, match=r":2: gel.mesh_sise: unknown key \(did you mean 'mesh_size'\?\)"):
        parse_scene("[gel]\nmesh_sise = 0.5\n")
    with pytest.raises(SceneError, match=r"unknown output 'profile' \(did you mean 'profiles'\?\)"):
        parse_scene('[gel]\n[output]\nwrite = ["profile"]\n')
    with pytest.raises(SceneError) as far:
        parse_scene("[gel]\ncolour = 1\n")
    assert "did you mean" not in str(far.value) and "allowed here:" in str(far.value)


@pytest.mark.parametrize("text, says", [
    ("x.__class__", "attribute access is not allowed in 'x.__class__'"),
    ("__import__('os').system('true')", "calling something other than a function by its name"),
    ("sine(x)", "the function 'sine' is not allowed in 'sine(x)' (did you mean 'sin'?)"),
    ("q + 1", "the name 'q' is not allowed"),
    ("x // 2", "the operator '//' is not allowed"),
    ("x[0]", "indexing is not allowed"),
    ("'a'", "a string is not allowed"),
])
def test_expression_errors_say_what_is_allowed(text, says):
    from shapeopt_hydrogel.scene import Expression

    with pytest.raises(ValueError) as err:
        Expression(text)
    message = str(err.value)
    assert says in message and "an expression may use numbers, x, y, z, r" in message and "sqrt" in message
    assert "Attribute(" not in message and "Name(id" not in message  # no syntax tree


def test_radial_profile_merges_empty_bins_outwards():
    from shapeopt_hydrogel.analysis import radial_profile

    rng = np.random.default_rng(0)
    x = rng.normal(size=(400, 3))
    x = x[np.linalg.norm(x, axis=1) > 0.8]  # nothing near the centre
    plain = radial_profile(np.ones(len(x)), x, center=[0, 0, 0], bins=10)
    merged = radial_profile(np.ones(len(x)), x, center=[0, 0, 0], bins=10, merge_empty=True)
    assert plain.count[0] == 0 and np.isnan(plain.mean[0])
    assert merged.edges[0] == 0.0 and merged.edges[-1] == 1.0 and np.all(merged.count > 0)
    assert merged.count.sum() == plain.count.sum() and np.allclose(merged.mean, 1.0)
