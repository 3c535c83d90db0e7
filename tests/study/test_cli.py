"""The hydrogel command end to end on a tiny mesh."""

import json

from shapeopt_hydrogel.cli import main
from shapeopt_hydrogel.study import FIGURES

# a coarse ball whose surface still resolves beads of radius 0.7 (swollen edges about 0.43)
TINY = ["--mesh-size", "0.5", "--surface-mesh-size", "0.3", "--image-resolution", "24", "--quiet"]


def test_confine_writes_every_file(tmp_path, capsys):
    out = tmp_path / "res"
    assert main(["confine", "--beads", "5", "--max-iterations", "200", "--out", str(out), *TINY]) == 0
    names = {p.name for p in out.iterdir()}
    expected = {"summary.json", "free.vtu", "confined.vtu", "free_surface.vtu", "confined_surface.vtu", "beads.vtu",
                "beads_surface.vtu", "history_free.csv", "history_confined.csv", "profiles.csv", "contact_profile.csv",
                "image.csv", "slice_trCG.csv", "report.html", *FIGURES.values()}
    assert names == expected
    # the report embeds every figure and shows the summary's c
    page = (out / "report.html").read_text()
    assert page.count("data:image/png;base64,") >= len(FIGURES) and "<canvas" in page
    summary = json.loads((out / "summary.json").read_text())
    for key in ("parameters", "mesh", "V_i", "V_free", "V_conf", "c", "solver", "timings", "versions", "seed"):
        assert key in summary
    assert summary["beads"]["closest_distance"] > 0
    assert set(summary["solver"]) == {"free", "confined"}
    assert "c " in capsys.readouterr().out


def test_bad_option_value_is_a_clear_error(tmp_path, capsys):
    out = tmp_path / "never"
    assert main(["confine", "--bead-radius", "-1", "--out", str(out), "--quiet"]) == 2
    assert "bead_radius" in capsys.readouterr().err
    assert not out.exists()
