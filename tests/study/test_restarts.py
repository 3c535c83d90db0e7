"""The restart check: an answer pushed and solved again comes back to itself, or the lower
equilibrium next to it is found, adopted and reported."""

from types import SimpleNamespace

import numpy as np
import pytest

import shapeopt as so
from shapeopt.errors import OptimizationError, ParameterError
from shapeopt_hydrogel.analysis import GeometryError
from shapeopt_hydrogel.cli import build_parser, parameters_from_args
from shapeopt_hydrogel.study import ConfinementParameters, run_confinement
from shapeopt_hydrogel.study.restarts import HALVINGS, restart_confined, smooth_displacement

def summary_c(result, volume):
    from shapeopt_hydrogel.study import swelling_suppression

    return swelling_suppression(result.V_i, result.V_free, volume)


DRAFT = dict(mesh_size=0.4, surface_mesh_size=0.24, image_resolution=16)


def test_the_push_is_smooth_bounded_and_seeded():
    ball = so.meshgen.ball(radius=1.0, h=0.25, seed=0)
    x = ball.vertices
    u = smooth_displacement(x, np.random.default_rng(3))
    assert np.max(np.linalg.norm(u, axis=1)) == pytest.approx(1.0)
    assert np.array_equal(u, smooth_displacement(x, np.random.default_rng(3)))
    assert not np.allclose(u, smooth_displacement(x, np.random.default_rng(4)))
    # long waves: the push changes along an edge by at most ~3.8 times its length on this
    # unit ball (measured over five seeds; its gradient is set by the ball, not the mesh),
    # where vertex noise of the same largest size changes by 8.9 times (and grows as h shrinks)
    def steepest(field):
        edges = ball.cells(1)
        change = np.linalg.norm(field[edges[:, 0]] - field[edges[:, 1]], axis=1)
        return np.max(change / np.linalg.norm(x[edges[:, 0]] - x[edges[:, 1]], axis=1))

    noise = np.random.default_rng(3).standard_normal(x.shape)
    noise /= np.max(np.linalg.norm(noise, axis=1))
    assert steepest(u) < 5.0 < steepest(noise)


def _tet(scale=1.0):
    return so.Mesh(scale * np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]]), np.array([[0, 1, 2, 3]]))


def _stage(energy, converged=True):
    return SimpleNamespace(energy=energy, converged=converged, iterations=7, seconds=0.1, message="stopped")


def test_restarts_are_classified_and_the_lowest_equilibrium_is_adopted():
    first = _tet()
    ends = {0: (_tet(1.01), _stage(-1.0 - 1e-13)),   # the same equilibrium (round-off apart)
            1: (_tet(0.9), _stage(-1.001)),          # a lower one
            2: (_tet(1.1), _stage(-0.9)),            # a higher one
            3: (_tet(0.8), _stage(-1.002, False)),   # lower but not converged: never adopted
            4: (_tet(0.95), _stage(-1.0005))}        # lower, but above the lowest found
    calls = []

    def solve(start, index):
        calls.append(start)
        return ends[index]

    mesh, stage, report, record = restart_confined(first, _stage(-1.0), solve, 5, amplitude=0.01, check=lambda m: "ok")
    assert [r.outcome for r in record.restarts] == ["same", "lower", "higher", "not converged", "lower"]
    assert record.adopted == 1 and mesh is ends[1][0] and stage is ends[1][1] and report == "ok"
    assert record.verdict == "lower equilibrium found"
    # every push starts from the first answer, displaced by at most the amplitude
    assert all(np.max(np.linalg.norm(s - first.vertices, axis=1)) == pytest.approx(0.01) for s in calls)
    summary = record.summary(c_of=lambda v: 100 * v)
    assert summary["adopted"] == 1 and summary["restarts"][3]["c"] is None
    assert summary["first_c"] == pytest.approx(100 * so.Volume().total(first))
    name, text = record.row()
    assert name == "restarts" and "restart 2's equilibrium adopted" in text


def test_an_unusable_push_is_halved_and_a_failed_check_recorded():
    first = _tet()
    tries = []

    def solve(start, index):
        tries.append(np.max(np.linalg.norm(start - first.vertices, axis=1)))
        if index == 0 and len(tries) < 3:
            raise OptimizationError("pushing the start clear of its obstacles leaves the energy infinite")
        if index == 1:
            raise OptimizationError("always")
        return _tet(1.2), _stage(-2.0)

    def check(mesh):
        raise GeometryError(SimpleNamespace(problems=["bead 1 inside the gel"]))

    _, stage, _, record = restart_confined(first, _stage(-1.0), solve, 2, amplitude=0.4, check=check)
    assert tries[:3] == pytest.approx([0.4, 0.2, 0.1])  # halved twice, then solved
    first_restart, second = record.restarts
    # lower, but its state failed the geometric check: a failure, never the answer
    assert first_restart.outcome == "failed" and first_restart.message.startswith("geometry")
    assert first_restart.amplitude == pytest.approx(0.1)
    assert second.outcome == "failed" and "always" in second.message and len(tries) == 3 + HALVINGS + 1
    assert record.adopted is None and stage.energy == -1.0 and record.verdict == "inconclusive"


@pytest.mark.benchmark  # 16 s on 2 cores; restarts adopting a lower equilibrium are also tested below
def test_the_draft_answer_comes_back_to_itself():
    # held on the whole surface (the default): a push brings faces through the beads with
    # their edges and vertices, pulled back out face by face (each contact's own feature
    # held), and each restart solves and comes back to the first equilibrium
    res = run_confinement(ConfinementParameters(restarts=1, error_estimate="none", sensitivities=False, **DRAFT), progress=False, outputs=("summary",))
    record = res.restarts
    assert record.verdict == "stable" and record.adopted is None
    assert [r.outcome for r in record.restarts] == ["same"]
    assert all(r.converged and abs(r.energy - record.energy) < 1e-11 for r in record.restarts)
    summary = res.summary()["restarts"]
    assert summary["c_spread"] < 5e-8 and summary["first_c"] == pytest.approx(res.c, abs=1e-12)
    assert res.timings["restarts"] > 0
    assert "stable (1 restart(s): 1 same)" in res.table()


def test_a_lower_equilibrium_next_to_the_answer_is_found_and_adopted():
    # h = 0.3 with the rotation free: the first solve stops at E = -0.9971135 (c 76.16 %); a
    # push of a quarter edge finds the equilibrium 5.4e-6 lower (c 76.15 %), which passes every
    # check (with the rotation held, the default, this mesh's answer comes back to itself).
    # Held at the vertices: on the whole surface this mesh's answer comes back to itself
    params = ConfinementParameters(mesh_size=0.3, restarts=1, image_resolution=16, hold_rotation=False, error_estimate="none", sensitivities=False,
                                   contact="vertices")
    res = run_confinement(params, progress=False, outputs=("summary",))
    record = res.restarts
    assert record.verdict == "lower equilibrium found" and record.adopted == 0
    lower = record.restarts[0]
    assert record.energy == pytest.approx(-0.9971134537, abs=1e-8)  # measured, as the c below
    assert lower.converged and lower.energy == pytest.approx(-0.9971188693, abs=1e-8)
    assert summary_c(res, record.volume) == pytest.approx(76.164, abs=0.005)
    assert res.c == pytest.approx(76.153, abs=0.005)
    st = res.stages["confined"]
    assert st.energy == lower.energy and st.converged and res.geometry["confined"].ok
    assert res.V_conf == pytest.approx(lower.volume, rel=1e-12)  # the answer is the lower equilibrium's
    summary = res.summary()["restarts"]
    assert summary["first_c"] != pytest.approx(res.c, abs=1e-4) and summary["c_spread"] > 1e-3


def test_restarts_are_an_option_of_confine_and_refused_for_the_paper_protocol():
    args = build_parser().parse_args(["confine", "--restarts", "3"])
    assert parameters_from_args(args).restarts == 3
    assert ConfinementParameters().restarts == 0
    with pytest.raises(ParameterError, match="restarts"):
        ConfinementParameters(restarts=-1)
    with pytest.raises(ParameterError, match="fixed-step protocol"):
        ConfinementParameters(restarts=1, protocol="paper")
    with pytest.raises(ParameterError, match="tethered"):
        ConfinementParameters(restarts=1, bead_stiffness=10.0)

