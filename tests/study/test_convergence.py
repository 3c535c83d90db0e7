"""Mesh convergence: Richardson extrapolation recovers known limits and orders, refuses a
sequence outside its asymptotic range, and a nested run reports each level."""

import math

import numpy as np
import pytest

from shapeopt.errors import ParameterError
from shapeopt_hydrogel.cli import main
from shapeopt_hydrogel.study import ConfinementParameters, reference_ball
from shapeopt_hydrogel.study.convergence import richardson, run_convergence


@pytest.mark.parametrize("order", [1.0, 2.0, 2.7])
def test_richardson_recovers_the_limit_and_order_of_a_power_law(order):
    values = [3.0 + 0.8 * (0.5 ** k) ** order for k in range(4)]  # c(h) = c_inf + a h^p
    e = richardson(values)
    assert e.converging
    assert e.limit == pytest.approx(3.0, abs=1e-12)
    assert e.order == pytest.approx(order, abs=1e-10)
    assert e.error == pytest.approx(abs(values[-1] - 3.0), rel=1e-9)


def test_richardson_uses_the_last_three_values_and_other_ratios():
    values = [99.0] + [1.0 - 0.3 * (1 / 3) ** (2 * k) for k in range(3)]
    e = richardson(values, ratio=3.0)
    assert e.limit == pytest.approx(1.0, abs=1e-12) and e.order == pytest.approx(2.0)


def test_richardson_claims_no_limit_where_the_differences_do_not_shrink():
    oscillating = richardson([75.34, 75.90, 75.24])
    assert not oscillating.converging and oscillating.limit is None and oscillating.order is None
    assert oscillating.error == pytest.approx(0.66)  # the last difference: what is known of the error
    growing = richardson([1.0, 1.1, 1.3])
    assert not growing.converging
    exact = richardson([2.0, 2.0, 2.0])
    assert exact.converging and exact.limit == 2.0 and exact.error == 0.0 and math.isinf(exact.order)
    with pytest.raises(ParameterError, match="three values"):
        richardson([1.0, 2.0])


def test_a_low_observed_order_is_flagged_in_the_table():
    from shapeopt_hydrogel.study.convergence import ConvergenceResult

    rows = [dict(refinements=k, edge_length=0.4 / 2 ** k, tetrahedra=1390 * 8 ** k, c=c, seconds=1.0)
            for k, c in enumerate([35.1047, 33.8764, 32.8460])]
    result = ConvergenceResult(rows, richardson([r["c"] for r in rows]))
    assert result.extrapolation.converging and result.extrapolation.order == pytest.approx(0.254, abs=1e-3)
    assert "not yet in the asymptotic range" in result.table()


def test_refinements_give_the_nested_mesh_and_its_edge_length():
    coarse = ConfinementParameters(beads=4, bead_radius=1.0, mesh_size=0.6)
    fine = ConfinementParameters(beads=4, bead_radius=1.0, mesh_size=0.6, refinements=1)
    a, b = reference_ball(coarse), reference_ball(fine)
    assert b.count(3) == 8 * a.count(3)
    assert np.array_equal(b.vertices[: a.nv], a.vertices)
    assert fine.edge_length == pytest.approx(0.3)
    with pytest.raises(ParameterError, match="refinements"):
        ConfinementParameters(refinements=-1)


SMALL = dict(beads=4, bead_radius=1.2, mesh_size=0.8, surface_mesh_size=0.4, max_iterations=300, image_resolution=16)
#: the same case for a single run, its partner left out (the levels of a nested run are each other's)
SINGLE = dict(SMALL, error_estimate="none")


def test_a_nested_run_reports_every_level_and_claims_no_limit_from_two(tmp_path):
    params = ConfinementParameters(**SMALL)
    result = run_convergence(params, levels=2)
    assert [row["refinements"] for row in result.levels] == [0, 1]
    assert result.levels[1]["tetrahedra"] == 8 * result.levels[0]["tetrahedra"]
    assert all(row["converged"] for row in result.levels)
    for row, r in zip(result.levels, result.results):
        assert row["c"] == r.c and 0.0 < row["c"] < 100.0
    assert not result.extrapolation.converging
    table = result.table()
    assert "needs three levels" in table
    assert str(result.levels[1]["tetrahedra"]) in table
    with pytest.raises(ParameterError, match="levels"):
        run_convergence(params, levels=0)
    rows = (tmp_path / "convergence.csv")
    assert result.write_csv(tmp_path) == rows
    lines = rows.read_text().splitlines()
    assert lines[0].startswith("refinements,edge_length,tetrahedra,c") and len(lines) == 6


def test_the_converge_command_prints_the_levels_and_writes_the_table(tmp_path, capsys):
    argv = ["converge", "--levels", "2", "--quiet", "--out", str(tmp_path)]
    for key, value in SMALL.items():
        if key != "image_resolution":  # (converge writes no image: no such option)
            argv += ["--" + key.replace("_", "-"), str(value)]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "needs three levels" in out and (tmp_path / "convergence.csv").exists()


def test_a_later_run_of_the_same_gel_takes_the_kept_free_state():
    from shapeopt_hydrogel.study import clear_free_states, run_confinement

    clear_free_states()
    first = run_confinement(ConfinementParameters(**SINGLE), progress=False, outputs=("summary",))
    other = dict(SINGLE, beads=6)
    second = run_confinement(ConfinementParameters(**other), progress=False, outputs=("summary",))
    assert second.stages["free"] is first.stages["free"]  # not solved again
    assert np.array_equal(second.free.vertices, first.free.vertices) and second.free is not first.free
    assert "free" in second.geometry
    fresh = run_confinement(ConfinementParameters(**other), progress=False, outputs=("summary",), reuse_free=False)
    assert fresh.stages["free"] is not first.stages["free"]
    assert fresh.c == pytest.approx(second.c, abs=1e-9)
    # another gel is another free state
    third = run_confinement(ConfinementParameters(**dict(SINGLE, chi=0.45)), progress=False, outputs=("summary",))
    assert third.stages["free"] is not first.stages["free"]
    clear_free_states()


@pytest.mark.benchmark
def test_the_default_mesh_refined_once_keeps_c():
    """The independent check behind the publication preset: on its own nested family the
    default mesh's c moves by less than the +-0.4 points the separately generated meshes
    scatter by when every edge is halved (measured 75.77 -> 75.47 %, 38,664 tetrahedra,
    ~15 s, the gel's rotation held; 75.65 -> 75.41 % with it free), both solves converged
    and geometrically checked."""
    from shapeopt_hydrogel.study import run_confinement

    default = run_confinement(ConfinementParameters.preset("default", image_resolution=16), progress=False,
                              outputs=("summary",), reuse_free=False)
    fine = run_confinement(ConfinementParameters.preset("publication", image_resolution=16), progress=False,
                           outputs=("summary",), reuse_free=False)
    for r in (default, fine):
        assert r.converged and r.stages["confined"].relative_force < 1e-10 and r.geometry["confined"].ok
    assert fine.mesh_stats["tetrahedra"] == 8 * default.mesh_stats["tetrahedra"]
    assert abs(fine.c - default.c) < 0.4
