"""Optimizer behaviour: result type, callbacks, safety, Newton's convergence rate, fallbacks,
fixed vertices, fields, logging and options."""

import logging

import numpy as np
import pytest

import shapeopt as so
from shapeopt.optimize import MESSAGES, OptimizeResult

METHODS = ["relax", "linesearch", "conjugate_gradient", "lbfgs", "newton"]


def ellipse_loop(n=24, aspect=0.6):
    t = np.linspace(0, 2 * np.pi, n + 1)[:-1]
    return so.Mesh(np.c_[np.cos(t), aspect * np.sin(t)], [[i, (i + 1) % n] for i in range(n)])


def loop_problem(mesh):
    prob = so.OptimizationProblem(mesh)
    prob.add_energy(so.Length())
    prob.add_constraint(so.AreaEnclosed())
    return prob


def optimizer(mesh, prob=None):
    opt = so.ShapeOptimizer(loop_problem(mesh) if prob is None else prob, mesh)
    opt.quiet = True
    return opt


class NoHessianLength(so.Functional):
    """Length without a Hessian kernel (forces Newton's fallback)."""

    grade = 1

    def element_gradients(self, el):
        return so.mesh.measure.measure_gradient(el.X)


class Trap(so.Functional):
    """Length, but its energy is NaN once any vertex passes x = 1.05 (leaves the domain)."""

    grade = 1

    def element_gradients(self, el):
        value, grad = so.mesh.measure.measure_gradient(el.X)
        if np.any(el.X[..., 0] > 1.05):
            value = value * np.nan
        return value, grad


def test_defaults_are_morphos():
    opt = optimizer(ellipse_loop())
    assert (opt.stepsize, opt.steplimit, opt.etol, opt.ctol, opt.maxconstraintsteps) == (0.1, 0.5, 1e-8, 1e-10, 20)


@pytest.mark.parametrize("method", METHODS)
def test_one_result_type_for_every_method(method):
    m = ellipse_loop()
    opt = optimizer(m)
    res = getattr(opt, method)(3)
    assert isinstance(res, OptimizeResult)
    assert res.iterations == 3 and res.criterion == "maxiter" and not res.converged
    assert res.message == MESSAGES["maxiter"]
    assert res.history.shape == (4,) and res.times.shape == (4,)
    assert res.energy == pytest.approx(so.Length().total(m)) == pytest.approx(opt.total_energy())
    assert res.n_energy >= 3 and res.n_gradient >= 3
    assert (res.n_hessian > 0) == (method == "newton")
    assert res.constraint_violation <= 1e-10
    assert method in str(res)


def test_callback_can_stop_by_returning_true_or_raising_stopiteration():
    seen = []
    res = optimizer(ellipse_loop()).lbfgs(100, callback=lambda s: seen.append(s.iteration) or s.iteration == 2)
    assert res.criterion == "callback" and res.iterations == 2 and seen == [1, 2]

    def stop(state):
        raise StopIteration

    res = optimizer(ellipse_loop()).relax(100, callback=stop)
    assert res.criterion == "callback" and res.iterations == 1


def test_keyboard_interrupt_leaves_the_last_accepted_vertices():
    m = ellipse_loop()
    accepted = []

    def interrupt(state):
        accepted.append(state.x.copy())
        if state.iteration == 3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        optimizer(m).newton(50, callback=interrupt)
    assert np.array_equal(m.vertices.ravel(), accepted[-1])


def test_steps_that_leave_the_energy_domain_are_shortened_never_accepted():
    m = ellipse_loop(aspect=1.0)
    m.vertices = m.vertices * 1.04  # next to the edge of Trap's domain
    prob = so.OptimizationProblem(m)
    prob.add_energy(Trap(), prefactor=-1.0)  # wants to grow without bound
    opt = optimizer(m, prob)
    opt.stepsize = 1.0
    res = opt.relax(20)
    assert np.isfinite(res.energy) and np.all(np.isfinite(m.vertices))
    assert m.vertices[:, 0].max() <= 1.05


def test_inverting_steps_are_rejected():
    m = so.Mesh([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]], [[0, 1, 2], [1, 3, 2]])
    prob = so.OptimizationProblem(m)
    prob.add_energy(so.Area(), prefactor=-1.0)
    prob.add_energy(so.Gravity(density=1.0, g=[-50.0, 0.0], reference=m.copy()))  # drags everything towards +x
    prob.fix([0, 1, 2])
    opt = optimizer(m, prob)
    opt.stepsize = 10.0  # a huge step would push vertex 3 through the triangle
    start = m.orientation()
    opt.relax(10)
    assert np.array_equal(m.orientation(), start)


def test_newton_converges_quadratically():
    m = ellipse_loop(aspect=0.8)
    opt = optimizer(m)
    opt.etol = 0.0
    opt.gtol = 1e-12
    res = opt.newton(60)
    assert res.converged and res.criterion == "gtol"
    f = res.force_history
    # below ~1e-11 the force is at the round-off floor of the energy (~5) and its gradient,
    # where no rate can be seen; judge the steps that land above it
    near = np.flatnonzero((f[:-1] < 2e-3) & (f[1:] > 1e-11))
    # near the minimum each force is at most a constant times the square of the previous one
    # (a linear rate of even 1/2 would fail this after the first such step)
    assert near.size >= 2
    # (C = 1000 ~ the conditioning of this loop's Lagrangian Hessian)
    assert np.all(f[near + 1] <= 1000.0 * f[near] ** 2)


def test_newton_falls_back_to_lbfgs_without_hessians():
    m = ellipse_loop()
    prob = so.OptimizationProblem(m)
    prob.add_energy(NoHessianLength())
    prob.add_constraint(so.AreaEnclosed())
    with pytest.warns(so.ShapeOptWarning, match="no exact Hessian for NoHessianLength"):
        res = optimizer(m, prob).newton(200, etol=0.0, gtol=1e-8)
    assert res.method == "newton->lbfgs" and res.n_hessian == 0 and res.converged


def test_fixed_vertices_never_move():
    m = ellipse_loop()
    before = m.vertices.copy()
    prob = loop_problem(m)
    prob.fix([0, 5])
    opt = optimizer(m, prob)
    for method in METHODS:
        getattr(opt, method)(5)
    assert np.array_equal(m.vertices[[0, 5]], before[[0, 5]])
    assert not np.allclose(m.vertices, before)
    force = opt.total_force()
    assert force.shape == m.vertices.shape and np.all(force[[0, 5]] == 0)


def test_several_global_constraints_hold_together():
    m = ellipse_loop(aspect=0.5)
    prob = loop_problem(m)
    c2 = prob.add_constraint(so.Length(), target=so.Length().total(m))  # length and area both fixed
    prob.energies.clear()
    prob.add_energy(so.Gravity(density=1.0, g=[0.0, -1.0], reference=m.copy()))
    opt = optimizer(m, prob)
    opt.lbfgs(20)
    assert so.Length().total(m) == pytest.approx(c2.target, abs=1e-9)
    assert so.AreaEnclosed().total(m) == pytest.approx(prob.constraints[0].target, abs=1e-9)


def test_progress_is_logged_unless_quiet(caplog):
    m = ellipse_loop()
    opt = optimizer(m)
    opt.quiet = False
    with caplog.at_level(logging.INFO, logger="shapeopt.optimize"):
        opt.relax(2)
    assert len([r for r in caplog.records if "energy" in r.message]) == 2
    caplog.clear()
    opt.quiet = True
    with caplog.at_level(logging.INFO, logger="shapeopt.optimize"):
        opt.relax(2)
    assert not caplog.records


def test_bad_options_raise():
    opt = optimizer(ellipse_loop())
    opt.stepsize = float("nan")
    with pytest.raises(so.ParameterError, match="stepsize"):
        opt.relax(1)


def test_field_optimizer_minimizes_a_field_energy_under_a_constraint():
    m = so.Mesh(np.linspace(0, 1, 11)[:, None], [[i, i + 1] for i in range(10)])
    phi = so.Field(m, lambda x: x[:, 0] ** 2)
    sq = so.LineIntegral(lambda x, f: f**2, phi)
    mean = so.LineIntegral(lambda x, f: f, phi)
    prob = so.OptimizationProblem(m)
    prob.add_energy(sq)
    prob.add_constraint(mean)  # fixed mean: the minimizer of the squares is the constant field
    prob.fix([0])
    opt = so.FieldOptimizer(prob, phi)
    opt.quiet = True
    opt.etol = 0.0
    start = opt.total_energy()
    res = opt.lbfgs(500)
    assert res.converged and res.energy < start
    assert phi.values[0] == 0.0
    assert mean.total(m) == pytest.approx(prob.constraints[0].target, abs=1e-9)
    # first-order optimality: no force left along the constraint's tangent space
    assert np.linalg.norm(opt.total_force()) < 1e-6 * np.linalg.norm(sq.field_gradient(m, phi))


def test_a_stop_at_round_off_above_gtol_is_not_called_converged():
    """Asked for a force the arithmetic cannot resolve, Newton stops at round-off: the result
    says so (criterion, message, at_roundoff) and does not claim convergence."""
    from shapeopt.dofs import DofLayout, Unknowns
    from shapeopt.optimize import FunctionTerm

    centre = np.array([1.0 / 3.0, 2.0 / 7.0])  # a minimum the arithmetic cannot hit exactly

    def solve(gtol, iterations=20):
        u = Unknowns([1.0, 2.0])
        prob = so.OptimizationProblem()
        prob.add_energy(FunctionTerm(u, lambda x: float(((x - centre) ** 2).sum()) + 1.0,
                                     lambda x: 2 * (x - centre), lambda x: 2 * np.eye(2)))
        opt = so.Optimizer(prob, DofLayout([u]))
        opt.quiet, opt.etol, opt.gtol = True, 0.0, gtol
        return opt.newton(iterations)

    res = solve(1e-30)  # far below the round-off floor of the force
    assert res.criterion == "roundoff" and res.at_roundoff
    assert not res.converged and not res.success
    assert res.relative_force > 1e-30
    assert res.message.startswith("stopped at round-off") and "above gtol" in res.message
    assert solve(1e-10).converged  # a tolerance above the force it reaches is met
