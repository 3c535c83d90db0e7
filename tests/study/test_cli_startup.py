"""The hydrogel command starts light: its parser, ``--help``, ``--version`` and bad input load
neither scipy nor (but for a scene file) numpy, checked in fresh interpreters; the static
lists it is built from equal what they stand for; each subcommand offers the options it uses
and parses its defaults.  (The times themselves: benchmarks/bench_startup.py.)"""

import json
import subprocess
import sys
import textwrap

import pytest

from shapeopt_hydrogel.cli import build_parser, parameters_from_args
from shapeopt_hydrogel.study import ConfinementParameters

#: modules a start that only reads options must not load
HEAVY = ("numpy", "scipy", "scipy.sparse", "scipy.optimize", "matplotlib", "pyvista", "meshio", "dask")


def _loaded_after(code, tmp_path):
    """The :data:`HEAVY` modules loaded after ``code`` ran in a fresh interpreter (in
    ``tmp_path``; SystemExit, as from ``--help``, is caught), and what it printed."""
    body = textwrap.indent(textwrap.dedent(code).strip("\n"), "    ")
    script = (f"import json, sys\ntry:\n{body}\nexcept SystemExit:\n    pass\n"
              f"print('LOADED=' + json.dumps([m for m in {HEAVY!r} if m in sys.modules]))\n")
    run = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert run.returncode == 0, run.stderr
    line = [x for x in run.stdout.splitlines() if x.startswith("LOADED=")][-1]
    return set(json.loads(line[len("LOADED="):])), run


def test_importing_the_command_and_building_its_parser_loads_no_numpy_or_scipy(tmp_path):
    loaded, _ = _loaded_after("""
        import shapeopt, shapeopt_hydrogel, shapeopt_hydrogel.cli as cli
        cli.build_parser()
    """, tmp_path)
    assert loaded == set()


def test_help_of_every_subcommand_and_version_load_no_numpy_or_scipy(tmp_path):
    loaded, run = _loaded_after("""
        from shapeopt_hydrogel.cli import main
        for argv in (["--help"], ["confine", "--help"], ["free", "--help"], ["sweep", "--help"],
                     ["converge", "--help"], ["kinetics", "--help"], ["run", "--help"], ["--version"]):
            try:
                main(argv)
            except SystemExit as stop:
                assert stop.code == 0, argv
    """, tmp_path)
    assert loaded == set()
    assert "--outputs" in run.stdout and "hydrogel (shapeopt) " in run.stdout


@pytest.mark.parametrize("argv, message", [
    (["confine", "--beads", "-3"], "parameter beads must be an integer >= 0, got -3"),
    (["confine", "--method", "nwton"], "parameter method must be one of relax, linesearch"),
    (["confine", "--outputs", "sumary"], "unknown output 'sumary' (did you mean 'summary'?)"),
    (["free", "--swelling-ratio", "0.5"], "parameter swelling_ratio must be a finite number > 1.0"),
    (["converge", "--chi", "nan"], "parameter chi must be a finite number"),
    (["sweep", "--bead-radius", "0"], "parameter bead_radius must be a finite number > 0.0"),
    (["kinetics", "--friction", "-1"], "--friction must be a positive finite number, got -1.0"),
    (["kinetics", "--beads", "-1"], "parameter beads must be an integer >= 0, got -1"),
])
def test_bad_input_fails_with_exit_2_before_the_solvers_load(tmp_path, argv, message):
    loaded, run = _loaded_after(f"""
        from shapeopt_hydrogel.cli import main
        print("STATUS=" + str(main({argv + ["--out", "out", "--quiet"]!r})))
    """, tmp_path)
    assert "STATUS=2" in run.stdout
    assert message in run.stderr
    assert loaded == set()
    assert not (tmp_path / "out").exists()


def test_a_scene_with_a_typo_fails_before_the_solvers_load(tmp_path):
    (tmp_path / "typo.toml").write_text("[gel]\nradus = 1.0\n")
    loaded, run = _loaded_after("""
        from shapeopt_hydrogel.cli import main
        print("STATUS=" + str(main(["run", "typo.toml", "--quiet"])))
    """, tmp_path)
    assert "STATUS=2" in run.stdout
    assert "gel.radus: unknown key (did you mean 'radius'?)" in run.stderr
    # a scene's expressions and obstacles are numpy's: numpy alone, no solver
    assert loaded <= {"numpy"}


def test_the_static_method_list_is_the_registry():
    from shapeopt.optimize import METHODS
    from shapeopt_hydrogel.study.parameters import METHOD_NAMES, method_names

    assert METHOD_NAMES == tuple(METHODS)
    assert method_names() == tuple(METHODS)


def test_a_method_registered_later_is_accepted():
    from dataclasses import replace

    from shapeopt.optimize import METHODS, register_method
    from shapeopt_hydrogel.study.parameters import check_method

    register_method(replace(METHODS["lbfgs"], name="lbfgs_again"))
    try:
        assert check_method("lbfgs_again+newton") is None
        assert ConfinementParameters(method="lbfgs_again").method == "lbfgs_again"
    finally:
        del METHODS["lbfgs_again"]
    assert "lbfgs_again" in check_method("lbfgs_again")


def test_the_written_out_paper_parameters_are_the_thermodynamics_ones():
    from shapeopt_hydrogel.study.parameters import PAPER_FLORY_REHNER
    from shapeopt_hydrogel.thermodynamics import PAPER_PARAMETERS

    assert PAPER_FLORY_REHNER == PAPER_PARAMETERS


def _options(command):
    sub = next(a for a in build_parser()._actions if a.dest == "command")
    parser = sub.choices[command]
    return {s for a in parser._actions for s in a.option_strings}, parser.format_help()


def test_free_offers_no_bead_option():
    free, help_text = _options("free")
    confine, _ = _options("confine")
    bead_options = {o for o in confine if "bead" in o or "contact" in o or o in (
        "--continuation", "--free-rotation", "--restarts", "--image-resolution", "--error-estimate",
        "--no-sensitivities")}
    assert "--beads" in bead_options and "--contact-mesh-size" in bead_options  # what is looked for
    assert not free & bead_options
    assert "bead" not in help_text.lower()
    assert {"--swelling-ratio", "--mesh-size", "--method", "--outputs", "--out"} <= free


def test_only_runs_that_write_images_or_name_records_by_it_take_the_image_resolution():
    assert "--image-resolution" in _options("confine")[0]
    # a sweep writes no image, but the resolution is part of its records' names
    options, help_text = _options("sweep")
    assert "--image-resolution" in options and "records' names" in help_text.replace("\n", " ")
    for command in ("free", "converge"):
        assert "--image-resolution" not in _options(command)[0], command


@pytest.mark.parametrize("command", ["confine", "free", "sweep", "converge", "kinetics"])
def test_every_subcommand_parses_its_defaults(command):
    args = build_parser().parse_args([command])
    assert parameters_from_args(args) == ConfinementParameters()
    assert args.out == f"results/{command}"


def test_run_parses_a_scene_and_its_options():
    args = build_parser().parse_args(["run", "scene.toml"])
    assert (args.scene, args.out, args.quiet, args.resume) == ("scene.toml", None, False, False)
