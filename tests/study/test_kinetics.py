"""The swelling kinetics study (shapeopt_hydrogel.study.kinetics) and ``hydrogel kinetics``:
the files and their columns, c(t) from zero, the free gel's end at r_sw V_i, energies that
never rise, the beads' first loads consistent with their forces, the command's exit codes.

The cases are draft meshes (h = 0.4, 1,390 tetrahedra) with a few beads and a mild swelling
(r_sw = 1.5) run for a fraction of tau: each flow step is a Newton solve of the whole
problem, and every new contact shortens the steps.  The one flow to near equilibrium, whose c
at the end is compared with the static solve's, takes steps of rtol 0.2 (34 s)."""

import csv
import json
from dataclasses import replace

import numpy as np
import pytest

from shapeopt_hydrogel.cli import KINETICS_DEFAULTS, main
from shapeopt_hydrogel.study import ConfinementParameters
from shapeopt_hydrogel.study.kinetics import (DEFAULT_DT, DEFAULT_FRAMES, DEFAULT_RTOL, DEFAULT_T_END, half_time,
                                              overshoot, run_kinetics)

#: a small confined case: 4 beads on the draft mesh, swelling by 1.5
SMALL = dict(beads=4, swelling_ratio=1.5, error_estimate="none", sensitivities=False)


def small_parameters(**overrides):
    return ConfinementParameters.preset("draft", **{**SMALL, **overrides})


def _rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def confined_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("kinetics") / "run"
    return run_kinetics(small_parameters(beads=3), out_dir=out, t_end=0.05, dt=1e-3, frames=3, progress=False), out


def test_the_files_and_their_columns(confined_run):
    result, out = confined_run
    names = {p.name for p in out.iterdir()}
    assert {"kinetics.csv", "kinetics_beads.csv", "kinetics_free.csv", "kinetics.json", "kinetics.png",
            "kinetics.pvd", "kinetics.gif", "kinetics"} <= names
    rows = _rows(out / "kinetics.csv")
    assert len(rows) == result.confined.steps + 1
    for column in ("t", "t_over_tau", "volume", "energy", "residual", "iterations", "retries", "c", "free_volume",
                   "free_exact", "contact_force", "contact_area"):
        assert column in rows[0], column
    beads = _rows(out / "kinetics_beads.csv")
    assert {f"bead_{k}_force" for k in range(3)} | {f"bead_{k}_area" for k in range(3)} <= set(beads[0])
    assert "c" not in _rows(out / "kinetics_free.csv")[0]
    data = json.loads((out / "kinetics.json").read_text())
    assert data["tau"] == pytest.approx(result.tau)
    assert set(data["half_time_over_tau"]) == {"confined", "free"}
    assert data["parameters"]["beads"] == 3 and data["friction"] == 1.0
    assert len(data["series"]["confined"]["t"]) == len(rows)
    assert [entry["bead"] for entry in data["load_order"]] == [k for k, _ in result.load_order()]
    # the ParaView series: t = 0 and the 3 output times, each a gel and the (fixed) beads
    pvd = (out / "kinetics.pvd").read_text()
    assert pvd.count('part="0"') == 4 and pvd.count('part="1"') == 4
    assert sorted(p.name for p in (out / "kinetics").iterdir()) == ["beads.vtu"] + [f"step_{k:04d}.vtu"
                                                                                    for k in range(4)]
    from PIL import Image

    with Image.open(out / "kinetics.gif") as gif:
        assert gif.n_frames == 4


def test_both_flows_land_on_the_output_times_and_c_rises_from_zero(confined_run):
    result, _ = confined_run
    confined, free = result.confined, result.free
    # the free flow lands on every time the confined flow stepped to: c from two computed volumes there
    assert np.all(np.isin(confined.t, free.t)) and np.all(confined.free_exact)
    assert np.isnan(confined.c[0])  # neither gel has swollen at t = 0
    c = confined.c[1:]
    before = confined.t[1:] < np.nanmin(confined.first_contact())
    assert np.all(np.abs(c[before]) < 1e-3)  # the same steps until the first contact: the same gel
    assert abs(c[0]) < 0.05
    assert c[-1] > 0.1 and c[-1] > 5 * abs(c[0])  # the beads hold the gel back
    assert result.c_end == pytest.approx(c[-1])


def test_the_energy_of_each_flow_never_rises_and_every_step_is_reported(confined_run):
    result, _ = confined_run
    for series in result.flows:
        assert series.monotone and series.converged
        assert np.all(np.diff(series.energy) <= 1e-12 * np.maximum(np.abs(series.energy[:-1]), 1.0))
        assert np.all(series.iterations[1:] >= 1)
        assert series.retries.sum() == sum(1 for _ in series.failures)
        assert np.all(np.isfinite(series.residual))  # each step's residual, reported


def test_first_contacts_are_ordered_consistently_with_the_forces(confined_run):
    result, _ = confined_run
    confined = result.confined
    first = confined.first_contact()
    order = result.load_order()
    assert [t for _, t in order] == sorted(t for _, t in order)
    for bead, t_first in order:
        force = confined.bead_force[:, bead]
        at = confined.t / result.tau
        assert np.all(force[at < t_first * (1 - 1e-12)] == 0)  # no load before the first contact
        assert force[np.argmin(np.abs(at - t_first))] > 0
        assert first[bead] == pytest.approx(t_first * result.tau)
    # the bead loaded first carries at least as much as the one loaded last at the end
    if len(order) > 1:
        assert confined.bead_force[-1, order[0][0]] >= 0.5 * confined.bead_force[-1, order[-1][0]]
    # the total load is the sum of the beads' loads
    assert np.allclose(confined.contact_force, confined.bead_force.sum(axis=1))


def test_the_free_flow_ends_at_r_sw_times_the_reference_volume():
    params = small_parameters(beads=0)
    result = run_kinetics(params, t_end=40.0, dt=1e-3, progress=False)
    assert result.confined is None
    free = result.free
    change = result.V_free_eq - result.V_i
    assert abs(free.volume[-1] - result.V_free_eq) <= 1e-6 * change
    assert overshoot(free.volume) < 1e-6  # a free gel swells monotonically to its equilibrium
    # the half-time in tau is near the linear theory's, whatever the nonlinearity of r_sw = 1.5 does
    assert half_time(free.t, free.volume) / result.tau == pytest.approx(result.linear_half_time / result.tau, rel=0.5)


def test_half_time_and_overshoot_of_simple_series():
    t = np.array([0.0, 1.0, 2.0, 3.0])
    assert half_time(t, [0.0, 0.25, 0.75, 1.0]) == pytest.approx(1.5)
    assert overshoot([0.0, 1.2, 1.0]) == pytest.approx(0.2)
    assert overshoot([0.0, 0.5, 1.0]) == 0.0


def test_the_command_line_defaults_are_the_study_s():
    assert KINETICS_DEFAULTS == {"friction": 1.0, "t_end": DEFAULT_T_END, "dt": DEFAULT_DT, "frames": DEFAULT_FRAMES,
                                 "rtol": DEFAULT_RTOL}


def _cli(tmp_path, *extra):
    out = tmp_path / "out"
    status = main(["kinetics", "--quality", "draft", "--beads", "2", "--swelling-ratio", "1.5", "--t-end", "0.02",
                   "--dt", "0.002", "--frames", "2", "--out", str(out), "--quiet", *extra])
    return status, out


def test_the_command_writes_its_files_and_exits_0(tmp_path, capsys):
    status, out = _cli(tmp_path, "--outputs", "csv,json,paraview")
    assert status == 0
    printed = capsys.readouterr().out
    assert "c at the end" in printed and "half-time" in printed and "retries" in printed
    assert {p.name for p in out.iterdir()} == {"kinetics.csv", "kinetics_beads.csv", "kinetics_free.csv",
                                               "kinetics.json", "kinetics.pvd", "kinetics"}
    # run again into the same directory: a previous run's folder is replaced whole
    assert _cli(tmp_path, "--outputs", "csv")[0] == 0
    assert {p.name for p in out.iterdir()} == {"kinetics.csv", "kinetics_beads.csv", "kinetics_free.csv"}


def test_the_free_gel_alone_writes_no_bead_columns(tmp_path):
    status, out = _cli(tmp_path, "--free", "--outputs", "csv,json")
    assert status == 0
    assert {p.name for p in out.iterdir()} == {"kinetics.csv", "kinetics.json"}
    header = _rows(out / "kinetics.csv")[0]
    assert not {"c", "contact_force", "free_volume"} & set(header)
    assert not any("bead" in name for name in header)
    data = json.loads((out / "kinetics.json").read_text())
    assert "load_order" not in data and set(data["series"]) == {"free"}


@pytest.mark.parametrize("extra, message", [
    (["--friction", "-1"], "--friction must be a positive finite number, got -1.0"),
    (["--t-end", "0"], "--t-end must be a positive finite number, got 0.0"),
    (["--rtol", "0"], "--rtol must be a positive finite number, got 0.0"),
    (["--dt", "0.5"], "--dt (0.5 tau) must be shorter than --t-end (0.02 tau)"),
    (["--frames", "0"], "--frames must be at least 1"),
    (["--outputs", "cvs"], "unknown output 'cvs' (did you mean 'csv'?)"),
])
def test_bad_input_exits_2_naming_the_option(tmp_path, capsys, extra, message):
    status, out = _cli(tmp_path, *extra)
    assert status == 2
    assert message in capsys.readouterr().err
    assert not out.exists()


def test_the_paper_s_fixed_steps_are_no_option_of_a_flow_in_time(tmp_path, capsys):
    with pytest.raises(SystemExit) as exit:
        _cli(tmp_path, "--protocol", "paper")
    assert exit.value.code == 2
    assert "unrecognized arguments: --protocol paper" in capsys.readouterr().err


def test_bad_input_of_the_api_names_the_parameter():
    from shapeopt.errors import ParameterError

    with pytest.raises(ParameterError, match="friction must be a positive"):
        run_kinetics(small_parameters(), friction=-1.0, progress=False)
    with pytest.raises(ParameterError, match=r"t_end \(in units of tau\) must be a positive"):
        run_kinetics(small_parameters(), t_end=0.0, progress=False)


def test_c_at_the_end_of_the_flow_is_the_static_c():
    """Near equilibrium (the default t_end, 10 slowest times of the free gel) the confined
    flow's c is the static solve's on the same mesh and beads: measured 16.738 against
    16.755 % at rtol 0.2 (and 16.74 at rtol 0.05: what remains is the approach, e^-10, not
    the steps' error), held to 0.05 points."""
    from shapeopt_hydrogel.study.protocol import run_confinement

    params = small_parameters()
    static = run_confinement(params, progress=False, outputs=())
    result = run_kinetics(params, progress=False, outputs=(), rtol=0.2)
    assert result.converged
    assert abs(result.c_end - static.c) < 0.05
