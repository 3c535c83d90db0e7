"""The table of bad inputs a newcomer tried: each exits with status 2 and a message that names
what to fix, prints no traceback and writes nothing."""

import pytest

from shapeopt_hydrogel.cli import main

#: (arguments, what the message must say)
BAD_INPUTS = [
    (["confine", "--beads", "-3"], "parameter beads must be an integer >= 0, got -3"),
    (["confine", "--beads", "1.5"], "argument --beads: invalid int value: '1.5'"),
    (["confine", "--bead-radius", "0"], "parameter bead_radius must be a finite number > 0.0, got 0.0"),
    (["confine", "--bead-radius", "nan"], "parameter bead_radius must be a finite number > 0.0, got nan"),
    (["confine", "--swelling-ratio", "0.5"], "parameter swelling_ratio must be a finite number > 1.0, got 0.5"),
    (["confine", "--swelling-ratio", "inf"], "parameter swelling_ratio must be a finite number > 1.0, got inf"),
    (["confine", "--chi", "nan"], "parameter chi must be a finite number, got nan"),
    (["confine", "--phi-ref", "1.5"], "no initial fraction phi_initial in (0, 1) swells freely by r_sw = 3.0"),
    (["confine", "--elastic", "-1"], "parameter elastic must be a finite number > 0.0, got -1.0"),
    (["confine", "--gel-radius", "0"], "parameter gel_radius must be a finite number > 0.0, got 0.0"),
    (["confine", "--method", "nwton"], "parameter method must be one of relax, linesearch"),
    (["confine", "--quality", "fast"], "argument --quality: invalid choice: 'fast'"),
    (["confine", "--mesh-size", "0"], "parameter mesh_size must be a finite number > 0.0, got 0.0"),
    (["confine", "--mesh-size", "-0.1"], "parameter mesh_size must be a finite number > 0.0, got -0.1"),
    (["confine", "--max-iterations", "0"], "parameter max_iterations must be an integer >= 1, got 0"),
    (["confine", "--gtol", "-1"], "parameter gtol must be a finite number > 0.0, got -1.0"),
    (["confine", "--outputs", "sumary"], "unknown output 'sumary' (did you mean 'summary'?)"),
    (["confine", "--outputs", ","], "--outputs: give at least one output"),
    (["confine", "--contact", "surfce"], "argument --contact: invalid choice: 'surfce'"),
    (["confine", "--protocol", "magic"], "argument --protocol: invalid choice: 'magic'"),
    (["confine", "--steps", "-1"], "parameter steps must be an integer >= 1, got -1"),
    (["confine", "--image-resolution", "0"], "parameter image_resolution must be an integer >= 8, got 0"),
    (["confine", "--bead-stiffness", "-1"], "parameter bead_stiffness must be a finite number > 0.0, got -1.0"),
    (["confine", "--refinements", "-1"], "parameter refinements must be an integer >= 0, got -1"),
    (["confine", "--charge-fraction", "1.5"], "parameter charge_fraction must be below 1"),
    (["confine", "--salt", "-1"], "parameter salt must be a finite number >= 0.0, got -1.0"),
    (["confine", "--beads", "1000000"], "placing 1,000,000 beads (cut-off pairs) needs about"),
    (["free", "--beads", "3"], "unrecognized arguments: --beads 3"),
    (["sweep", "--bead-counts", "3,x"], "--bead-counts must be comma-separated integers or a range"),
    (["run", "missing.toml"], "cannot read the scene file missing.toml"),
    (["run", "typo.toml"], "typo.toml:4: gel.colour: unknown key"),
    (["confine", "--out", "afile"], "--out afile is a file, not a directory"),
]


@pytest.mark.parametrize("argv, message", BAD_INPUTS, ids=[" ".join(a) for a, _ in BAD_INPUTS])
def test_a_bad_input_exits_2_with_what_to_fix(argv, message, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "afile").write_text("not a directory")
    (tmp_path / "typo.toml").write_text('name = "t"\n[gel]\nradius = 1.0\ncolour = 2\n')
    args = argv + ([] if "--out" in argv else ["--out", "out"]) + ["--quiet"]
    try:
        status = main(args)
    except SystemExit as stop:  # argparse's own errors
        status = stop.code
    err = capsys.readouterr().err
    assert status == 2, err
    assert message in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()
    assert (tmp_path / "afile").read_text() == "not a directory"
