"""The error bar of c: the pair estimate's arithmetic, the partner mesh each kind of run gets,
what a run reports, and the estimate's effectivity against a finer reference."""

import json

import pytest

from shapeopt.errors import ParameterError, ShapeOptWarning
from shapeopt_hydrogel.cli import main
from shapeopt_hydrogel.study import ConfinementParameters, run_confinement
from shapeopt_hydrogel.study.convergence import richardson
from shapeopt_hydrogel.study.mesh_error import (MESH_ERROR_ORDER, MeshError, coarser_parameters, estimate,
                                                pair_estimate)
from shapeopt_hydrogel.study.model import surface_mesh_size


@pytest.mark.parametrize("order", [1.0, 1.3, 2.0])
def test_the_pair_estimate_is_exact_for_a_power_law_of_its_order(order):
    def c(h):
        return 30.0 + 4.0 * h ** order

    error, limit = pair_estimate(c(0.25), c(0.5), order=order)
    assert error == pytest.approx(c(0.25) - 30.0, rel=1e-12)
    assert limit == pytest.approx(30.0, abs=1e-12)
    # the sign comes from the pair: a c that rises with refinement extrapolates upwards
    error, limit = pair_estimate(60.0 - 4.0 * 0.25 ** order, 60.0 - 4.0 * 0.5 ** order, order=order)
    assert limit == pytest.approx(60.0, abs=1e-12) and error > 0


def test_the_partner_of_a_refined_mesh_is_the_mesh_it_refines():
    params = ConfinementParameters(beads=6, mesh_size=0.4, surface_mesh_size=0.24, refinements=2, restarts=1)
    coarse, method = coarser_parameters(params)
    assert method == "nested pair"
    assert (coarse.mesh_size, coarse.surface_mesh_size, coarse.refinements) == (0.4, 0.24, 1)
    assert coarse.edge_length == pytest.approx(2 * params.edge_length)
    assert coarse.error_estimate == "none" and coarse.restarts == 1  # its own estimate: none


def test_the_partner_of_a_generated_mesh_has_twice_its_every_edge_length():
    params = ConfinementParameters(mesh_size=0.2, contact_mesh_size=0.05, restarts=2)
    coarse, method = coarser_parameters(params)
    assert method == "coarser-mesh pair"
    assert coarse.mesh_size == pytest.approx(0.4)
    assert coarse.surface_mesh_size == pytest.approx(2 * surface_mesh_size(params))  # the study's rule, doubled
    assert coarse.contact_mesh_size == pytest.approx(0.1)
    assert coarse.error_estimate == "none"
    # everything else is the same case
    same = {k: v for k, v in params.as_dict().items()
            if k not in ("mesh_size", "surface_mesh_size", "contact_mesh_size", "error_estimate")}
    assert {k: coarse.as_dict()[k] for k in same} == same


def test_a_partner_that_fails_leaves_the_answer_without_an_error_bar_and_says_so():
    def failing():
        raise ParameterError("too coarse to mesh")

    with pytest.warns(ShapeOptWarning, match="no error bar.*refine the mesh"):
        result = estimate(40.0, failing, "coarser-mesh pair", 1.0)
    assert result.error is None and result.extrapolated is None and "too coarse to mesh" in result.reason
    assert "no mesh error estimate" in result.text()
    with pytest.warns(ShapeOptWarning, match="did not converge"):
        rough = estimate(40.0, lambda: (45.0, 100, False), "nested pair", 0.8)
    assert rough.error == pytest.approx(5.0 / (2 ** MESH_ERROR_ORDER - 1)) and rough.coarse_converged is False
    assert MeshError.from_dict(40.0, rough.as_dict()) == rough


def test_the_error_estimate_is_checked():
    with pytest.raises(ParameterError, match="error_estimate must be one of pair, none"):
        ConfinementParameters(error_estimate="richardson")


def test_the_estimate_names_no_case_it_only_reports():
    with_bar, without = ConfinementParameters(), ConfinementParameters(error_estimate="none", sensitivities=False)
    assert with_bar.identity() == without.identity()
    assert "error_estimate" in with_bar.as_dict()


SMALL = dict(beads=4, bead_radius=1.2, mesh_size=0.8, surface_mesh_size=0.4, image_resolution=16)


def test_a_confined_run_reports_c_with_its_error_bar_everywhere(tmp_path, capsys):
    argv = ["confine", "--quiet", "--out", str(tmp_path)]
    for key, value in SMALL.items():
        argv += ["--" + key.replace("_", "-"), str(value)]
    assert main(argv) == 0
    last = capsys.readouterr().out.strip().splitlines()[-1]
    summary = json.loads((tmp_path / "summary.json").read_text())
    error = summary["mesh_error"]
    assert summary["c_error"] == error["c_error"] > 0
    assert error["method"] == "coarser-mesh pair" and error["coarse_converged"]
    assert error["coarse_edge_length"] == pytest.approx(1.6)
    assert error["c_extrapolated"] == pytest.approx(summary["c"] + (summary["c"] - error["c_coarse"])
                                                    / (2 ** MESH_ERROR_ORDER - 1))
    assert summary["solver_residual"] == summary["solver"]["confined"]["relative_force"] < 1e-10
    assert last.startswith(f"c = {summary['c']:.2f} % +- {summary['c_error']:.2f} (mesh error, coarser-mesh pair")
    assert f"force {summary['solver_residual']:.1e} of its scale" in last


def test_the_estimate_of_a_nested_level_holds_its_true_error_within_a_factor_two():
    """The effectivity (estimate over true error) on a small case: the nested pair of level 1
    of a family against the family's limit, Richardson-extrapolated over levels 0-2 (level 2
    has eight times level 1's elements).  Measured: c 41.97 / 32.57 / 28.50 %, c_inf 25.41 %
    (observed order 1.21), estimate 6.43 against a true error of 7.15: effectivity 0.90."""
    family = dict(beads=4, bead_radius=1.2, mesh_size=1.0, surface_mesh_size=0.5, image_resolution=16)
    level = run_confinement(ConfinementParameters(**family, refinements=1), progress=False, outputs=())
    finest = run_confinement(ConfinementParameters(**family, refinements=2, error_estimate="none", sensitivities=False), progress=False,
                             outputs=())
    assert level.converged and finest.converged and level.mesh_error.coarse_converged
    assert level.mesh_error.method == "nested pair" and finest.mesh_error is None
    reference = richardson([level.mesh_error.c_coarse, level.c, finest.c])
    assert reference.converging
    true_error = abs(level.c - reference.limit)
    effectivity = level.c_error / true_error
    assert 0.5 <= effectivity <= 2.0, (effectivity, reference)
    # held on the whole surface c falls with refinement: the extrapolation goes the same way
    assert reference.limit < finest.c < level.c < level.mesh_error.c_coarse
    assert level.mesh_error.extrapolated == pytest.approx(level.c - level.c_error)


def test_a_sweep_records_each_case_with_its_error_bar(tmp_path):
    import csv

    from shapeopt_hydrogel.study import run_sweep

    out = tmp_path / "sweep"
    params = ConfinementParameters(mesh_size=0.5, surface_mesh_size=0.3, image_resolution=16)
    result = run_sweep([4, 6], params=params, jobs=1, out_dir=out, progress=False)
    rows = result.rows
    assert all(r["status"] == "done" and r["c_error"] > 0 for r in rows)
    for record in result.records:
        assert record.mesh_error["method"] == "coarser-mesh pair" and record.c_error == record.mesh_error["c_error"]
    with open(out / "sweep.csv") as fh:
        table = list(csv.DictReader(fh))
    assert [float(r["c_error"]) for r in table] == pytest.approx([r["c_error"] for r in rows])
    assert "+- " in result.table() and (out / "sweep.png").exists()
    # and the derivatives of c, one column per parameter (empty where the case has none)
    assert [float(r["dc_dbead_radius"]) for r in table] == pytest.approx(
        [record.sensitivities["dc_dp"]["bead_radius"] for record in result.records])
    assert all(r["dc_dbead_stiffness"] == "" for r in table)


def test_a_scene_gets_the_partner_its_mesh_allows(tmp_path):
    import shapeopt as so
    from shapeopt_hydrogel.scene import build_case, parse_scene

    beads = "[beads]\ncount = 4\nradius = 1.2\n[output]\nfree_reference = true\nwrite = []\n"
    generated, _ = build_case(parse_scene("[gel]\nmesh_size = 0.8\nsurface_mesh_size = 0.4\n" + beads), progress=False)
    assert generated.coarse_method == "coarser-mesh pair" and generated.coarse_edge_length == pytest.approx(1.6)
    partner = generated.coarse()
    assert partner.coarse is None and partner.free and partner.outputs == ()
    assert partner.reference.count(3) < generated.reference.count(3) / 4
    preset, _ = build_case(parse_scene("[gel]\nquality = \"publication\"\n" + beads), progress=False)
    assert preset.coarse_method == "nested pair" and preset.coarse().reference.count(3) * 8 == preset.reference.count(3)
    so.write(tmp_path / "ball.vtu", so.meshgen.ball(radius=1.0, h=0.6))
    filed, _ = build_case(parse_scene(f"[gel]\nmesh = \"{tmp_path / 'ball.vtu'}\"\n" + beads), progress=False)
    assert filed.coarse is None and "refinements = 1" in filed.no_estimate_reason
    refined, _ = build_case(parse_scene(f"[gel]\nmesh = \"{tmp_path / 'ball.vtu'}\"\nrefinements = 1\n" + beads),
                            progress=False)
    assert refined.coarse_method == "nested pair"
    assert refined.coarse().reference.count(3) * 8 == refined.reference.count(3)
    quiet, _ = build_case(parse_scene("[gel]\nmesh_size = 0.8\n" + beads.replace("write = []", "write = []\n"
                                                                                "error_estimate = \"none\"")),
                          progress=False)
    assert quiet.coarse is None and quiet.no_estimate_reason is None


def test_a_scene_names_its_error_estimate_or_is_told_what_it_may_be():
    from shapeopt_hydrogel.scene import SceneError, parse_scene

    with pytest.raises(SceneError, match=r"output.error_estimate: must be one of 'pair', 'none', got 'pairs'.*'pair'"):
        parse_scene("[gel]\nmesh_size = 0.8\n[output]\nerror_estimate = \"pairs\"\n")
