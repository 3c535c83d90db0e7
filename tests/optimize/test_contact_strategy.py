"""Newton with obstacles as a strategy over public runs: one budget, one continuous
iteration count for callbacks, one chained history."""

import numpy as np
import pytest

import droplet2d


@pytest.mark.parametrize("iterations", [150, 6])
def test_phases_share_one_budget_and_one_iteration_count(iterations):
    seen = []
    mesh, result = droplet2d.droplet(aspect=1.0, method="newton", iterations=iterations, gravity=2.0, floor=-0.9,
                                     callback=lambda state: seen.append(state.iteration))
    assert result.iterations <= iterations
    assert seen == list(range(1, result.iterations + 1))  # continuous across the phases
    assert result.history.shape == result.force_history.shape == result.times.shape == (result.iterations + 1,)
    assert np.all(np.diff(result.times) >= 0)
    assert result.method.startswith("newton (")


def test_a_callback_stop_ends_every_phase():
    calls = []

    def stop_at_four(state):
        calls.append(state.iteration)
        return state.iteration == 4

    _, result = droplet2d.droplet(aspect=1.0, method="newton", iterations=150, gravity=2.0, floor=-0.9,
                                  callback=stop_at_four)
    assert result.criterion == "callback" and result.iterations == 4 and calls == [1, 2, 3, 4]


def test_the_active_set_alone_is_a_plain_newton_run():
    _, result = droplet2d.droplet(aspect=1.0, method="newton", iterations=150, gravity=2.0, floor=-0.9,
                                  contact="active-set")
    assert result.method == "newton"


def test_a_budget_spent_on_the_barrier_is_not_convergence():
    # the first barrier phase of this gel beside a wall converges in exactly 16 iterations;
    # with a budget of 16 the exact (active-set) problem is never solved, so the run must say
    # it stopped on its budget, not that it converged
    import shapeopt as so
    from shapeopt_hydrogel import Hydrogel, NetworkShear, Plane, phi0_for_swelling_ratio

    ref = so.meshgen.ball(1.0, h=0.6, surface_h=0.6)
    gel = Hydrogel(ref, phi0=phi0_for_swelling_ratio(3.0), a=0.0, b=1.0, c=0.499, d=-1.0, phiref=0.0359465)
    results = {}
    for n in (16, 200):
        mesh = ref.copy()
        prob = so.OptimizationProblem(mesh)
        prob.add_energy(gel)
        prob.add_energy(NetworkShear.for_gel(gel))
        prob.add_constraint(Plane((1, 0, 0), -1.0).constraint(so.Selection(mesh, boundary=True)))
        opt = so.ShapeOptimizer(prob, mesh)
        opt.quiet = True
        results[n] = opt.newton(n, etol=0.0, gtol=1e-10)
    assert results[200].converged and results[200].iterations == 16  # the barrier phase took them all
    assert results[16].iterations == 16 and not results[16].converged and results[16].criterion == "maxiter"
