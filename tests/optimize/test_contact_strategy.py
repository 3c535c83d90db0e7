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
