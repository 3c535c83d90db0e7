"""Answers a user can trust: a bead smaller than the faces is refused, resolved small beads
hold, an unconverged run says so everywhere (exit status, table, summary, figures), and
an obstacle that never touches the gel is reported."""

import json
import re

import meshio
import numpy as np
import pytest

from shapeopt_hydrogel.analysis import GeometryError
from shapeopt_hydrogel.cli import EXIT_CODES, main
from shapeopt_hydrogel.study import ConfinementParameters, run_confinement
from shapeopt_hydrogel.study.pipeline import REFUSED_FILES

SMALL_BEADS = dict(beads=8, bead_radius=0.3, swelling_ratio=2.0, mesh_size=0.5, image_resolution=16,
                   error_estimate="none", sensitivities=False)


def test_a_bead_smaller_than_the_faces_is_refused_not_returned(tmp_path):
    # R_b = 0.3 < 2 h: on a surface of edge 0.5 every bead slips between the vertices (this
    # used to come back "converged" with c < 0, the gel covering the beads); held at its
    # vertices, the gel is kept from closing over them by the step filter, and its faces,
    # larger than the beads, cut into them or cannot resolve the contact.  Held on the whole
    # surface (the default) these beads are solved (tests/study/test_contact_mode.py)
    out = tmp_path / "never"
    with pytest.raises(GeometryError) as error:
        run_confinement(ConfinementParameters(surface_mesh_size=0.5, max_iterations=40, contact="vertices",
                                              **SMALL_BEADS), out_dir=out, progress=False)
    report = error.value.report
    assert not report.ok and any(c.unresolved or c.faces_beyond for c in report.obstacles)
    assert re.search(r"bead \d+ \(radius 0.3\)", str(error.value)) and "--surface-mesh-size" in str(error.value)
    # never a result: no summary, no c, no figures; only what was refused, kept for inspection,
    # and the free equilibrium (a valid answer of its own)
    assert error.value.kept == out and sorted(p.name for p in out.iterdir()) == sorted(REFUSED_FILES)
    refused = json.loads((out / "refused.json").read_text())
    assert "not a result" in refused["refused"] and refused["geometry"]["ok"] is False
    assert refused["geometry"]["problems"] == list(report.problems)
    assert set(refused["stages"]) == {"free", "confined"}
    state = meshio.read(out / "refused_confined.vtu")
    distance = state.point_data["obstacle_distance"]
    assert distance.shape == (state.points.shape[0],) and np.all(np.isfinite(distance))
    free = meshio.read(out / "free.vtu")
    assert free.points.shape == state.points.shape


def test_small_beads_hold_on_the_default_surface():
    # the default surface has two swollen edges per bead radius: the same beads stay out
    res = run_confinement(ConfinementParameters(**SMALL_BEADS), progress=False, outputs=("summary",))
    st = res.stages["confined"]
    assert st.converged and st.relative_force < 1e-10 and st.active_contacts > 0
    report = res.geometry["confined"]
    assert report.ok and not report.centers_inside and report.faces_beyond == 0
    # 6310 tetrahedra, held on the whole surface (at the vertices 25.341; rotation free 25.146)
    assert res.c == pytest.approx(28.014, abs=0.01)
    assert report.deepest_face <= 1e-6 * 0.3
    summary = res.summary()
    assert summary["converged"] is True and summary["geometry"]["confined"]["ok"]
    assert summary["solver"]["confined"]["relative_force"] < 1e-10


def test_an_unconverged_run_says_so_everywhere(tmp_path, capsys):
    out = tmp_path / "capped"
    status = main(["confine", "--beads", "5", "--max-iterations", "4", "--mesh-size", "0.5",
                   "--surface-mesh-size", "0.3", "--image-resolution", "16", "--out", str(out), "--quiet"])
    assert status == 3 and "NOT CONVERGED" in EXIT_CODES[3]
    captured = capsys.readouterr()
    assert "NOT CONVERGED (maxiter)" in captured.out and "raise --max-iterations" in captured.err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["converged"] is False and "maxiter" in summary["not_converged"]["confined"]
    assert summary["solver"]["confined"]["converged"] is False
    from matplotlib.image import imread

    stamp = imread(out / "render.png")[..., :3]
    reddish = (stamp[..., 0] > 0.8) & (stamp[..., 1] < 0.75) & (stamp[..., 2] < 0.75)
    assert reddish.mean() > 0.005  # the NOT CONVERGED stamp


def test_the_volume_only_energy_is_not_told_to_raise_its_iterations(tmp_path, capsys):
    status = main(["confine", "--beads", "5", "--network", "isotropic", "--max-iterations", "3", "--mesh-size", "0.5",
                   "--surface-mesh-size", "0.3", "--image-resolution", "16", "--out", str(tmp_path / "iso"), "--quiet"])
    err = capsys.readouterr().err
    assert status == 3 and "does not converge" in err and "--max-iterations" not in err


def test_a_failed_check_exits_4(tmp_path, capsys):
    # (40 iterations: held at its vertices the solve stalls on the step filter, and is refused
    # at its check the same way after 500; held on the whole surface it is solved)
    status = main(["confine", "--beads", "8", "--bead-radius", "0.3", "--swelling-ratio", "2", "--mesh-size", "0.5",
                   "--surface-mesh-size", "0.5", "--image-resolution", "16", "--max-iterations", "40",
                   "--contact", "vertices", "--out", str(tmp_path / "x"), "--quiet"])
    err = capsys.readouterr().err
    assert status == 4 and "geometric checks" in err
    # the CLI names what it kept for inspection; no result
    assert f"are in {tmp_path / 'x'}" in err and "refused_confined.vtu" in err
    assert (tmp_path / "x" / "refused.json").exists() and not (tmp_path / "x" / "summary.json").exists()
    # a refused run's directory is a run's: the next run may replace it (the check every run
    # makes of its --out before its first solve)
    from shapeopt_hydrogel.study.output_dir import check_output_directory

    check_output_directory(tmp_path / "x")


def test_a_refused_volume_only_gel_is_told_its_premise_not_to_refine(tmp_path, capsys):
    # the volume-only energy has no isolated confined minimum: its faces stretch past the beads
    # (held at the vertices, the paper's model; held on the whole surface the faces cannot
    # pass and the solve does not converge, which test_the_volume_only_energy_is_not_told_to_raise_its_iterations covers)
    status = main(["confine", "--quality", "draft", "--network", "isotropic", "--max-iterations", "100",
                   "--contact", "vertices", "--image-resolution", "16", "--out", str(tmp_path / "iso"), "--quiet"])
    err = capsys.readouterr().err
    assert status == 4 and "geometric checks" in err
    assert "no isolated minimum" in err and "use the default network" in err


def test_an_obstacle_that_never_touches_the_gel_is_reported(tmp_path):
    from shapeopt_hydrogel.scene import parse_scene, run_scene

    scene = parse_scene("""
name = "far sphere"
[gel]
mesh_size = 0.5
swelling_ratio = 2.0
[[sphere]]
center = [0, 0, 9]
radius = 1.0
[solver]
max_iterations = 200
[output]
write = ["summary"]
""")
    res = run_scene(scene, out_dir=tmp_path / "far", progress=False)
    assert res.converged and res.untouched == ["Sphere(center=[0.0, 0.0, 9.0], radius=1.0)"]
    assert "never touch" in res.table()
    summary = json.loads((tmp_path / "far" / "summary.json").read_text())
    assert summary["untouched_obstacles"] == res.untouched
