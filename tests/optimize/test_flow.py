"""GradientFlow (shapeopt.optimize.flow): implicit Euler steps as minimizations, against exact
solutions; the step rules, retries, constraints and invariances."""

import numpy as np
import pytest

import shapeopt as so
from shapeopt.optimize.flow import FlowError
from shapeopt.testing import random_perturbation


def _spring_problem(k=2.0, seed=0):
    """``E = k/2 int |x - X|^2`` (a body pulled back to its reference ``X`` by a uniform
    spring) on a perturbed unit square: with ``Friction(f)`` its flow is ``x - X =
    (x0 - X) exp(-k t / f)``, and an implicit Euler step of ``dt`` multiplies ``x - X`` by
    ``1 / (1 + k dt / f)`` exactly."""
    reference = random_perturbation(so.meshgen.box([0, 0], [1, 1], 0.25), 0.1, seed)
    spring = so.Friction(k, reference=reference.copy())  # as an energy: a spring to the reference
    rng = np.random.default_rng(seed)
    start = reference.vertices + 0.05 * rng.normal(size=reference.vertices.shape)
    mesh = reference.with_vertices(start)
    problem = so.OptimizationProblem(mesh)
    problem.add_energy(spring)
    return problem, mesh, reference


def _loop(n=16, seed=None):
    t = np.linspace(0, 2 * np.pi, n + 1)[:-1]
    loop = so.Mesh(np.c_[1.5 * np.cos(t), np.sin(t) / 1.5], [[i, (i + 1) % n] for i in range(n)])
    if seed is not None:
        loop = random_perturbation(loop, 0.02, seed)
    problem = so.OptimizationProblem(loop)
    problem.add_energy(so.Length())
    problem.add_constraint(so.AreaEnclosed())
    return problem, loop


def test_an_implicit_euler_step_of_a_linear_flow_is_exact():
    k, f, dt = 2.0, 0.5, 0.1
    problem, mesh, reference = _spring_problem(k)
    start = mesh.vertices - reference.vertices
    flow = so.GradientFlow(problem, so.Friction(f, reference=reference), mesh)
    result = flow.run(t_end=1.0, dt=dt, steps="geometric", growth=1.0)
    assert len(result.steps) == 10 and result.steps[-1].t == 1.0
    expected = start * (1.0 + k * dt / f) ** -10
    # each step solved to gtol 1e-8 of the start's force
    assert np.abs(mesh.vertices - reference.vertices - expected).max() < 1e-8 * np.abs(start).max()
    assert result.monotone and result.converged


def test_the_time_step_error_is_first_order():
    k, f, T = 2.0, 0.5, 0.5
    errors = []
    for n in (8, 16, 32):
        problem, mesh, reference = _spring_problem(k)
        start = mesh.vertices - reference.vertices
        so.GradientFlow(problem, so.Friction(f, reference=reference), mesh).run(
            t_end=T, dt=T / n, steps="geometric", growth=1.0)
        exact = start * np.exp(-k * T / f)
        errors.append(np.abs(mesh.vertices - reference.vertices - exact).max())
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all((orders > 0.9) & (orders < 1.1)), orders


def test_adaptive_steps_hold_the_error_and_grow_as_the_flow_slows():
    k, f, T = 2.0, 0.5, 5.0
    problem, mesh, reference = _spring_problem(k)
    start = mesh.vertices - reference.vertices
    result = so.GradientFlow(problem, so.Friction(f, reference=reference), mesh).run(
        t_end=T, dt=1e-3, rtol=0.01, times=[0.25])
    exact = start * np.exp(-k * T / f)
    assert np.abs(mesh.vertices - reference.vertices - exact).max() < 0.05 * np.abs(start).max() * np.exp(-k * T / f) \
        + 1e-5
    dts = np.array([s.dt for s in result.steps])
    assert dts[-2] > 30 * dts[0]  # the steps grew by decades (the last one lands on T)
    assert 0.25 in [s.t for s in result.steps]  # an output time is landed on exactly
    assert all(np.isfinite(s.error) for s in result.steps[1:])


def test_the_loop_relaxes_to_the_regular_polygon_of_its_area_holding_the_area_at_every_step():
    problem, loop = _loop()
    area = so.AreaEnclosed().total(loop)
    areas = []
    flow = so.GradientFlow(problem, so.Friction(1.0, reference=loop.copy()))
    result = flow.run(t_end=1e4, dt=0.01, steps="geometric", growth=1.3, until_equilibrium=True,
                      callback=lambda state: areas.append(so.AreaEnclosed().total(state.flow.mesh)))
    assert result.equilibrium and result.monotone
    assert result.message.startswith("reached equilibrium")
    assert np.abs(np.array(areas) - area).max() < 1e-9
    polygon = 2 * np.sqrt(16 * np.tan(np.pi / 16) * area)
    assert result.energy[-1] == pytest.approx(polygon, abs=1e-9)
    # every step lowered the energy by at least its dissipation term (the minimization's bound)
    drops = -np.diff(result.energy)
    assert np.all(drops >= np.array([s.dissipation for s in result.steps]) - 1e-12 * result.energy[1:])


def test_the_trajectory_does_not_depend_on_the_vertex_numbering():
    problem, loop = _loop(seed=3)
    order = np.random.default_rng(0).permutation(loop.nv)
    inverse = np.argsort(order)
    renumbered = so.Mesh(loop.vertices[order], inverse[loop.cells(1)])
    other = so.OptimizationProblem(renumbered)
    other.add_energy(so.Length())
    other.add_constraint(so.AreaEnclosed())
    runs = []
    for p, m in ((problem, loop), (other, renumbered)):
        runs.append(so.GradientFlow(p, so.Friction(1.0, reference=m.copy())).run(t_end=2.0, dt=0.05,
                                                                                steps="geometric", growth=1.1))
    assert np.allclose(runs[0].energy, runs[1].energy, rtol=1e-10, atol=1e-12)
    assert np.allclose(loop.vertices, renumbered.vertices[inverse], atol=1e-9)


def test_a_step_the_solver_cannot_take_is_retried_smaller_and_reported():
    problem, loop = _loop()
    # a step of 30 takes Newton 10 iterations, one of 0.1 takes 4
    flow = so.GradientFlow(problem, so.Friction(1.0, reference=loop.copy()), max_iterations=5)
    result = flow.run(t_end=30.0, dt=30.0, steps="geometric", growth=1.0)
    assert result.retried >= 1
    first = result.steps[0]
    assert first.retries >= 1 and first.dt < 30.0
    assert "did not converge" in first.failures[0]
    assert result.monotone and result.steps[-1].t == 30.0


def test_a_flow_that_cannot_step_stops_with_an_error_naming_the_time_and_the_fix(monkeypatch):
    problem, loop = _loop()
    flow = so.GradientFlow(problem, so.Friction(1.0, reference=loop.copy()))

    def failing(dt):
        raise FlowError("the energy rose")

    monkeypatch.setattr(flow, "_solve_step", failing)
    with pytest.raises(FlowError, match=r"could not step on from t = 0.*dt_min"):
        flow.run(t_end=1.0, dt=0.1, dt_min=1e-3)
    assert np.array_equal(loop.vertices, flow.dissipation.previous)  # the state is where it was


@pytest.mark.parametrize("options, match", [
    (dict(t_end=0.0), "t_end must be after"),
    (dict(dt=-1.0), "dt must be a positive"),
    (dict(steps="explicit"), "steps must be one of"),
    (dict(growth=1.0), "growth > 1"),
    (dict(rtol=0.0), "rtol must be a positive"),
])
def test_bad_options_are_refused(options, match):
    problem, loop = _loop()
    flow = so.GradientFlow(problem, so.Friction(1.0, reference=loop.copy()))
    kwargs = dict(t_end=1.0, dt=0.1)
    kwargs.update(options)
    with pytest.raises(so.ParameterError, match=match):
        flow.run(**kwargs)


def test_the_dissipation_must_be_one():
    problem, loop = _loop()
    with pytest.raises(so.ParameterError, match="Dissipation"):
        so.GradientFlow(problem, so.Length())


def test_the_problem_given_is_not_changed():
    problem, loop = _loop()
    n = len(problem.energies)
    so.GradientFlow(problem, so.Friction(1.0, reference=loop.copy())).run(t_end=0.1, dt=0.05)
    assert len(problem.energies) == n


def test_the_examples_in_the_docstrings_hold():
    import doctest

    import shapeopt.optimize.flow as module

    assert doctest.testmod(module).failed == 0


def test_the_callback_can_evaluate_the_step_objective_whose_minimum_the_state_is():
    """Without constraints the gradient of E + D(x, x_n)/dt vanishes at every accepted state,
    while the energy's alone does not (the friction balances it)."""
    problem, mesh, reference = _spring_problem()
    seen = []

    def check(state):
        energy_only = state.flow.energy_optimizer.total_force()
        seen.append((np.abs(state.objective_gradient()).max(), np.abs(energy_only).max()))

    flow = so.GradientFlow(problem, so.Friction(0.5, reference=reference), mesh)
    flow.run(t_end=0.5, dt=0.1, steps="geometric", growth=1.0, callback=check)
    objective, energy = np.array(seen).T
    assert np.all(objective < 1e-8 * flow.force_scale) and np.all(energy > 1e-3 * flow.force_scale)


def test_steps_retaken_for_their_error_are_counted():
    """The adaptive rule's re-takes are the cost of its error control: counted per step and
    in all (a first step 100 times too long for rtol 1e-3 is retaken)."""
    problem, mesh, reference = _spring_problem()
    calls = []
    flow = so.GradientFlow(problem, so.Friction(0.5, reference=reference), mesh)
    solve = flow._solve_step
    flow._solve_step = lambda dt: (calls.append(dt), solve(dt))[1]
    result = flow.run(t_end=1.0, dt=1e-3, rtol=1e-3, growth=100.0)
    assert result.rejected == sum(s.rejected for s in result.steps) > 0
    assert len(calls) == len(result.steps) + result.rejected + sum(s.retries for s in result.steps)


def test_single_steps_move_the_time_and_the_previous_state_on():
    """Two steps of dt taken one by one are one run of two fixed steps."""
    k, f, dt = 2.0, 0.5, 0.1
    problem, mesh, reference = _spring_problem(k)
    start = mesh.vertices - reference.vertices
    flow = so.GradientFlow(problem, so.Friction(f, reference=reference), mesh)
    flow.step(dt)
    step, _ = flow.step(dt)
    assert flow.t == pytest.approx(2 * dt) and step.t == pytest.approx(2 * dt)
    assert np.array_equal(flow.dissipation.previous, mesh.vertices)
    expected = start * (1.0 + k * dt / f) ** -2
    assert np.abs(mesh.vertices - reference.vertices - expected).max() < 1e-8 * np.abs(start).max()
