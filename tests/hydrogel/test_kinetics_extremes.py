"""The gel's gradient flow at the extremes the study meets: a first step far below the
flow's own time, tethered beads that move with the gel, and small beads, each stepped
through from the reference state without a failed step, every accepted state passing its
geometric check against the beads."""

import numpy as np
import pytest

import shapeopt as so
from shapeopt_hydrogel.kinetics import linear_swelling
from shapeopt_hydrogel.shear import NetworkShear
from shapeopt_hydrogel.study.parameters import ConfinementParameters
from shapeopt_hydrogel.study.protocol import confinement_case
from shapeopt_hydrogel.study.solver import confined_problem


def _confined_flow(**overrides):
    """``(flow, case, theory)``: the study's gel of a draft preset with ``overrides``, its
    beads as obstacles, flowing through a friction of 1 from its reference state."""
    params = ConfinementParameters.preset("draft", error_estimate="none", **overrides)
    case, _ = confinement_case(params, outputs=(), progress=False)
    modulus = sum(p * f.modulus for f, p in case.energies if isinstance(f, NetworkShear))
    theory = linear_swelling(case.gel, 1.0, params.gel_radius, shear_modulus=modulus)
    mesh = case.reference.copy()
    problem = confined_problem(mesh, case.reference, case.gel, case.obstacles, extra_energies=case.energies,
                               contact=case.contact)
    return so.GradientFlow(problem, so.Friction(1.0, reference=case.reference), mesh), case, theory


def _run_checked(flow, t_end, dt, **run):
    """Run ``flow``; returns the result and, for every accepted step, its geometric verdict
    and the number of contact rows its minimization held."""
    verdicts = []
    result = flow.run(t_end, dt, callback=lambda state: verdicts.append((state.result.geometry, state.result.active)),
                      **run)
    return result, verdicts


def test_a_first_step_a_billion_times_shorter_than_the_flow_is_taken():
    flow, case, theory = _confined_flow(beads=0, mesh_size=0.5)
    result, _ = _run_checked(flow, 1e-3 * theory.tau, 1e-9 * theory.tau)
    assert result.converged and result.monotone and result.retried == 0
    assert result.steps[0].dt == pytest.approx(1e-9 * theory.tau)
    assert so.Volume().total(flow.mesh) > so.Volume().total(case.reference)  # it swells


@pytest.mark.parametrize("overrides", [
    dict(beads=4, bead_stiffness=5.0, mesh_size=0.5),
    # the surface at 0.2, not the 0.05 that small beads ask of a study's mesh: 1.8k tets, not 8.5k
    dict(beads=8, bead_radius=0.3, mesh_size=0.5, surface_mesh_size=0.2),
], ids=["tethered beads", "small beads"])
def test_confined_flows_step_into_their_beads_without_a_failed_step(overrides):
    flow, case, theory = _confined_flow(**overrides)
    start = [u.values.copy() for u in flow.problem.unknowns]
    t_end = 0.1 * theory.slowest_time  # the gel pressing on its beads (contacts build up from t ~ 1e-3)
    result, verdicts = _run_checked(flow, t_end, 1e-4 * theory.tau, rtol=0.1)
    assert result.converged and result.monotone
    assert result.retried == 0, [s.failures for s in result.steps if s.failures]
    assert all(v is not None and v.ok for v, _ in verdicts)  # every accepted state outside every bead
    assert result.steps[-1].t == pytest.approx(t_end)
    assert verdicts[-1][1] > 0  # the gel pressed on its beads (they touch the swelling gel early)
    if "bead_stiffness" in overrides:
        moved = max(np.abs(u.values - s).max() for u, s in zip(flow.problem.unknowns, start))
        assert moved > 1e-4  # the tethered beads were pushed
