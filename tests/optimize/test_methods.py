"""The one optimizer entry: the METHODS registry, per-method options, per-run options, and
every registered method on Rosenbrock's function through minimize_vector (flat vectors, no
mesh)."""

import warnings

import numpy as np
import pytest
from scipy.optimize import rosen, rosen_der, rosen_hess

import shapeopt as so
from shapeopt.optimize import METHODS, Method, Stepper, minimize_vector, register_method
from shapeopt.optimize.methods import LBFGSOptions, NewtonOptions

# (iterations, stepsize, tolerance on |x - (1, 1)|): the fixed-step and steepest-descent
# methods crawl along Rosenbrock's curved valley, the others converge
ROSENBROCK = {
    "relax": (20000, 1e-3, 1e-3),
    "linesearch": (5000, 0.1, 1e-2),
    "conjugate_gradient": (500, 0.1, 1e-6),
    "lbfgs": (500, 0.1, 1e-6),
    "newton": (100, 0.1, 1e-8),
}


def test_every_builtin_is_registered_with_an_options_dataclass():
    assert list(METHODS) == ["relax", "linesearch", "conjugate_gradient", "lbfgs", "newton"]
    for name, method in METHODS.items():
        assert method.name == name and issubclass(method.stepper, Stepper)
        method.options()  # the defaults are valid
    assert set(ROSENBROCK) == set(METHODS)


@pytest.mark.parametrize("method", list(METHODS))
def test_each_method_minimizes_rosenbrock(method):
    n, stepsize, tol = ROSENBROCK[method]
    res = minimize_vector(rosen, [-1.2, 1.0], rosen_der, rosen_hess, method=method, n=n, stepsize=stepsize,
                          quiet=True, etol=0.0, gtol=1e-9)
    assert isinstance(res, so.optimize.OptimizeResult)
    assert np.linalg.norm(res.x - 1.0) < tol, (method, res.x, res.criterion)
    assert res.history[-1] < res.history[0]
    if tol <= 1e-6:
        assert res.converged and res.criterion == "gtol"


def test_newton_on_rosenbrock_converges_quadratically():
    res = minimize_vector(rosen, [-1.2, 1.0], rosen_der, rosen_hess, method="newton", n=100, quiet=True,
                          etol=0.0, gtol=1e-12)
    f = res.force_history
    assert res.converged and res.iterations < 40
    assert res.force <= 1e-12 * res.force_scale
    # near the minimum each step squares the force (up to a modest constant), judged on the
    # steps that start above the round-off floor of the gradient (~1e-13 here)
    near = np.flatnonzero((f[:-1] < 1e-2) & (f[:-1] > 1e-9))
    assert near.size >= 2
    assert np.all(f[near + 1] <= 100.0 * f[near] ** 2)


def loop():
    t = np.linspace(0, 2 * np.pi, 25)[:-1]
    mesh = so.Mesh(np.c_[np.cos(t), 0.6 * np.sin(t)], [[i, (i + 1) % 24] for i in range(24)])
    prob = so.OptimizationProblem(mesh)
    prob.add_energy(so.Length())
    prob.add_constraint(so.AreaEnclosed())
    opt = so.ShapeOptimizer(prob, mesh)
    opt.quiet = True
    return mesh, opt


def test_minimize_and_the_aliases_are_the_same_runs():
    m1, a = loop()
    m2, b = loop()
    ra, rb = a.minimize("lbfgs", 15), b.lbfgs(15)
    assert np.array_equal(m1.vertices, m2.vertices) and np.array_equal(ra.history, rb.history)


def test_unknown_methods_and_options_are_errors_naming_the_valid_ones():
    _, opt = loop()
    with pytest.raises(so.ParameterError, match="registered: relax"):
        opt.minimize("bfgs", 3)
    with pytest.raises(so.ParameterError, match="its options: memory"):
        opt.minimize("lbfgs", 3, memroy=5)
    with pytest.raises(so.ParameterError, match="memory"):
        opt.lbfgs(3, memory=0)
    with pytest.raises(so.ParameterError, match="contact"):
        opt.newton(3, contact="penalty")
    with pytest.raises(so.ParameterError, match="linear solver"):
        opt.newton(3, linear_solver="cholmod")


def test_options_of_one_run_do_not_leak_into_the_next_or_into_other_optimizers():
    _, a = loop()
    _, b = loop()
    a.minimize("lbfgs", 3, etol=0.0, memory=3)
    assert a.etol == 1e-8 and a.method_options("lbfgs").memory == 10
    a.method_options("newton").penalty = 1e4  # this optimizer's default from now on
    assert b.method_options("newton").penalty == NewtonOptions().penalty == 1e6
    a.contact = "active-set"
    assert a.method_options("newton").contact == "active-set" and b.contact == "barrier"


def test_lbfgs_memory_reaches_the_stepper():
    m1, a = loop()
    m2, b = loop()
    a.lbfgs(12, memory=1)
    b.lbfgs(12, memory=10)
    assert not np.allclose(m1.vertices, m2.vertices)
    assert LBFGSOptions(memory=4).memory == 4


class HeavyBall(Stepper):
    """Gradient descent with momentum: a third-party method in a dozen lines."""

    name = "heavy_ball"

    def __init__(self, engine, options):
        super().__init__(engine, options)
        self.velocity = None

    def step(self, point):
        if point.force_norm == 0.0:
            return None
        v = -point.projected if self.velocity is None else self.options.beta * self.velocity - point.projected
        t = self.engine.shortened_trial(point, v, self.engine.settings.stepsize, with_gradient=True)
        self.velocity = None if t is None else (t.x - point.x) / self.engine.settings.stepsize
        return t


def test_a_registered_method_runs_by_name():
    from dataclasses import dataclass

    @dataclass
    class HeavyBallOptions:
        beta: float = 0.9

    register_method(Method("heavy_ball", HeavyBall, HeavyBallOptions, "momentum"))
    try:
        res = minimize_vector(lambda x: float(x @ x), [3.0, -4.0], lambda x: 2 * x, method="heavy_ball", n=400,
                              stepsize=0.05, beta=0.5, quiet=True, etol=0.0, gtol=1e-10)
        assert res.converged and np.allclose(res.x, 0.0, atol=1e-9) and res.method == "heavy_ball"
    finally:
        METHODS.pop("heavy_ball")


def test_newton_claims_round_off_only_with_an_undamped_model():
    # at the minimum of a quadratic the Newton step is zero: round-off, a convergence claim;
    # the same short step after the shift was raised (rejected steps) is no such evidence
    from shapeopt.dofs import DofLayout, Unknowns
    from shapeopt.optimize import Engine, FunctionTerm
    from shapeopt.optimize.newton import NewtonStepper

    u = Unknowns([1.0, 2.0])
    prob = so.OptimizationProblem()
    prob.add_energy(FunctionTerm(u, lambda x: float(((x - [1.0, 2.0]) ** 2).sum()), lambda x: 2 * (x - [1.0, 2.0]),
                                 lambda x: 2 * np.eye(2)))
    opt = so.Optimizer(prob, DofLayout([u]))
    engine = Engine(opt.target, opt.settings())
    point = engine.evaluate(opt.target.get())
    stepper = NewtonStepper(engine, NewtonOptions())
    zero = np.zeros(2)
    assert stepper._at_roundoff(point, zero, 0.0)
    stepper.rel_shift = 1.0
    assert not stepper._at_roundoff(point, zero, 0.0)


def test_refused_newton_directions_raise_the_shift_no_higher_than_its_cap():
    # an energy finite only where it starts: every direction is refused, each refusal raising
    # the shift a hundredfold; capped, a later step that finds a good model again needs a few
    # quarterings to come back, not dozens
    from shapeopt.dofs import DofLayout, Unknowns
    from shapeopt.optimize import Engine, FunctionTerm
    from shapeopt.optimize.newton import NewtonStepper

    start = np.array([3.0, -2.0])
    u = Unknowns(start.copy())
    prob = so.OptimizationProblem()
    prob.add_energy(FunctionTerm(u, lambda x: float((x**2).sum()) if np.array_equal(x, start) else np.inf,
                                 lambda x: 2 * x, lambda x: 2 * np.eye(2)))
    opt = so.Optimizer(prob, DofLayout([u]))
    engine = Engine(opt.target, opt.settings())
    stepper = NewtonStepper(engine, NewtonOptions())
    stepper.rel_shift = 50.0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        stepper.step(engine.evaluate(opt.target.get()))
    assert stepper.rel_shift == NewtonStepper.MAX_SHIFT
