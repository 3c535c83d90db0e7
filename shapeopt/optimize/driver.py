"""The optimizer driver: options, the accept/reject machinery, the iteration loop.

The algorithms (:mod:`.relax`, :mod:`.linesearch`, :mod:`.cg`, :mod:`.lbfgs`,
:mod:`.newton`) each provide a *stepper* that proposes the next accepted point from the
current state; the driver owns everything they share:

* evaluation of energy, gradient, constraint rows and the projected force at a point;
* trial points: ``x + alpha d`` on the free degrees of freedom, reprojected onto the
  constraints, rejected when they invert an element, make the energy non-finite or raise;
* convergence tests, history, logging, the callback, and restoring the last accepted
  state whatever ends the run (a KeyboardInterrupt included).
"""

import logging
import time
import warnings
from dataclasses import dataclass, replace

import numpy as np

from .. import constraints as _c
from ..errors import ParameterError, ShapeOptWarning
from .methods import get_method
from .result import MESSAGES, OptimizeResult, OptimizeState

__all__ = ["Optimizer", "Point", "Trial", "DRIVER_OPTIONS"]

#: options every method shares (attributes of the optimizer, Morpho's names)
DRIVER_OPTIONS = ("stepsize", "steplimit", "etol", "ctol", "maxconstraintsteps", "quiet", "gtol", "activetol",
                  "max_shortenings", "strict_convergence", "max_blocked")

logger = logging.getLogger("shapeopt.optimize")


@dataclass
class Trial:
    """A candidate point after reprojection (energy known, gradient maybe)."""

    x: np.ndarray
    energy: float
    rows: object
    violation: float
    alpha: float
    gradient: np.ndarray | None = None
    blocked: bool = False  # shortened because longer steps were invalid (not by the energy)


@dataclass
class Point:
    """An accepted point with everything the steppers need."""

    x: np.ndarray
    energy: float
    gradient: np.ndarray
    rows: object
    projected: np.ndarray  # projected gradient (minus the force), zero on fixed dofs
    active: np.ndarray  # mask over rows
    multipliers: np.ndarray  # of the active rows
    violation: float
    step: float = 0.0

    @property
    def force_norm(self):
        return float(np.linalg.norm(self.projected))

    @property
    def n_active_onesided(self):
        return int(np.sum(self.active & self.rows.onesided))


def _positive(name, value, integer=False):
    try:
        v = int(value) if integer else float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a number, got {value!r}") from None
    if not np.isfinite(v) or v < 0:
        raise ParameterError(f"{name} must be a finite non-negative number, got {value!r}")
    return v


class Optimizer:
    """Minimizes a problem's energy subject to its constraints (base of the shape and field
    optimizers).

    Options (attributes, Morpho's names and defaults)
    ------------------------------------------------
    stepsize : float, 0.1
        The fixed step of :meth:`relax` and the first trial step of :meth:`linesearch`.
    steplimit : float, 0.5
        Largest displacement of any degree of freedom in one step of the line-search methods.
    etol : float, 1e-8
        Convergence when the relative energy change of an iteration is below ``etol``.
    ctol : float, 1e-10
        Constraint residual the reprojection drives to.
    maxconstraintsteps : int, 20
        Cap on the Newton steps of one reprojection (a warning says when it is hit).
    quiet : bool, False
        When False, log one line per iteration to the ``shapeopt.optimize`` logger (INFO).
    gtol : float, 0.0
        Also converge when the norm of the projected force falls below it (off by default).
    activetol : float, 1e-8
        One-sided constraints with residual below this are active (at their bound).
    contact : {"barrier", "active-set"}, "barrier"
        How :meth:`newton` treats one-sided local constraints (obstacles).  ``"barrier"``
        first solves the problem with each one-sided constraint replaced by a smooth barrier
        energy (:class:`~shapeopt.functionals.barrier.Barrier`) that acts within
        ``contact_gap`` of the bound, which finds the contacts robustly, then enforces the
        contacts it found exactly with the active set.  ``"active-set"`` goes straight to
        the active set.
    contact_gap : float, 1e-2
        Range of the last barrier, in units of the constraint's integrand (the barrier
        phases use 0.1, then tenfold narrower ranges down to this one).
    """

    def __init__(self, problem, target):
        self.problem = problem
        self.target = target
        self.stepsize = 0.1
        self.steplimit = 0.5
        self.etol = 1e-8
        self.ctol = 1e-10
        self.maxconstraintsteps = 20
        self.quiet = False
        self.gtol = 0.0
        self.activetol = 1e-8
        self.max_shortenings = 30
        # strict convergence (the barrier phases of newton): a step cut short because longer
        # ones were invalid never counts as converged, and max_blocked such steps in a row
        # count as stalled
        self.strict_convergence = False
        self.max_blocked = 20
        self._method_options = {}
        self.rejected_trials = 0
        self.path_check = None  # callable(x_old, x_new) -> reason or None, checked on every trial

    # -- public helpers -----------------------------------------------------------------
    def total_energy(self):
        """The problem's total energy at the current state."""
        return self.target.energy(self.target.get())

    def total_force(self):
        """The force the optimizer moves along: minus the energy gradient, projected onto the
        tangent space of the active constraints, zero on fixed vertices (shape of the target)."""
        point = self.evaluate(self.target.get())
        return (-point.projected).reshape(self.target.shape)

    # -- machinery the steppers use -----------------------------------------------------
    def _check_options(self):
        self.stepsize = _positive("stepsize", self.stepsize)
        self.steplimit = _positive("steplimit", self.steplimit)
        self.etol = _positive("etol", self.etol)
        self.ctol = _positive("ctol", self.ctol)
        self.gtol = _positive("gtol", self.gtol)
        self.maxconstraintsteps = _positive("maxconstraintsteps", self.maxconstraintsteps, integer=True)

    def constraint_rows(self, x):
        return self.target.constraint_rows(x)

    def project(self, g, rows):
        """Projected gradient, active mask and multipliers at a point with these rows."""
        return _c.project_with_active_set(g, rows, self.target.free, self.activetol)

    def project_direction(self, d, point):
        """Project a search direction onto the tangent space of ``point``'s active rows."""
        J = point.rows.jacobian[point.active]
        return _c.project(d, J, self.target.free)[0]

    def evaluate(self, x, trial=None):
        """The accepted-point record at ``x`` (reusing what a trial already computed)."""
        if trial is not None and trial.gradient is not None:
            energy, g = trial.energy, trial.gradient
        else:
            energy, g = self.target.energy_and_gradient(x)
        rows = trial.rows if trial is not None else self.constraint_rows(x)
        projected, active, lam = self.project(g, rows)
        return Point(x, energy, g, rows, projected, active, lam, _c.constraint_violation(rows),
                     0.0 if trial is None else trial.alpha)

    def clip_step(self, d, alpha):
        """Shorten ``alpha`` so that no degree of freedom moves more than ``steplimit``."""
        size = self.target.displacement(d)
        if self.steplimit > 0 and size > 0 and alpha * size > self.steplimit:
            alpha = self.steplimit / size
        return alpha

    def trial(self, point, d, alpha, with_gradient=False, hold=None):
        """The reprojected point ``x + alpha d`` or None if it must be rejected.

        Functionals' warnings about a trial's state (an element compressed out of the energy's
        domain, say) are silenced: such a trial is rejected, and only accepted states matter.
        """
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ShapeOptWarning)
            t = self._trial(point, d, alpha, with_gradient, hold)
        self.rejected_trials += t is None
        return t

    def _trial(self, point, d, alpha, with_gradient, hold=None):
        x = point.x.copy()
        free = self.target.free
        x[free] += alpha * d[free]
        try:
            if point.rows.m:
                x, rows, violation, _ = _c.reproject(
                    x, self.constraint_rows, free, self.ctol, self.maxconstraintsteps, warn=False, hold=hold
                )
            else:
                rows, violation = point.rows, 0.0
            if not np.all(np.isfinite(x)):
                return None
            if violation > self.ctol and violation > point.violation:
                logger.debug("trial step %.3g rejected: constraint residual %.3g after reprojection", alpha, violation)
                return None
            reason = self.target.invalid_reason(x, point.x)
            if reason is None and self.path_check is not None:
                reason = self.path_check(point.x, x)
            if reason is not None:
                logger.debug("trial step %.3g rejected: %s", alpha, reason)
                return None
            if with_gradient:
                energy, g = self.target.energy_and_gradient(x)
                if not np.all(np.isfinite(g)):
                    return None
            else:
                energy, g = self.target.energy(x), None
        except (ArithmeticError, ValueError, FloatingPointError, np.linalg.LinAlgError) as exc:
            logger.debug("trial step %.3g rejected: %s", alpha, exc)
            return None
        if not np.isfinite(energy):
            return None
        return Trial(x, float(energy), rows, violation, alpha, g)

    def shortened_trial(self, point, d, alpha, with_gradient=False, accept=None, hold=None):
        """Try ``alpha``, halving it until the trial is valid (and ``accept(trial)`` holds);
        ``hold`` marks one-sided rows the reprojection keeps at their bound."""
        blocked = False
        for _ in range(self.max_shortenings):
            t = self.trial(point, d, alpha, with_gradient, hold)
            if t is not None and (accept is None or accept(t)):
                t.blocked = blocked
                return t
            blocked |= t is None
            alpha *= 0.5
        return None

    # -- the loop -----------------------------------------------------------------------
    def _run(self, make_stepper, n, callback=None, method=None):
        self._check_options()
        n = _positive("n", n, integer=True)
        target = self.target
        target.reset_counters()
        self.rejected_trials = 0
        x0 = target.get()
        target.start(x0)
        started = time.perf_counter()
        accepted = x0
        criterion = "maxiter"
        warned = False
        try:
            rows0 = self.constraint_rows(x0)
            if _c.constraint_violation(rows0) > self.ctol:
                # the start is off the constraint set (a random start for a level set, say)
                x1, _, violation, _ = _c.reproject(
                    x0, self.constraint_rows, target.free, self.ctol, self.maxconstraintsteps
                )
                if np.all(np.isfinite(x1)) and target.invalid_reason(x1, x0) is None:
                    accepted = x1
                    target.commit(accepted)
            point = self.evaluate(accepted)
            stepper = make_stepper(self)
            name = method or stepper.name
            history, forces, times = [point.energy], [point.force_norm], [0.0]
            iterations = 0
            force0 = max(point.force_norm, 1e-300)
            blocked_run = 0
            for iterations in range(1, n + 1):
                trial = stepper.step(point)
                if trial is None:
                    iterations -= 1
                    criterion = "roundoff" if point.force_norm <= 1e-7 * force0 else "stalled"
                    break
                new = self.evaluate(trial.x, trial)
                stepper.accepted(point, new)
                previous, point = point, new
                accepted = point.x
                target.commit(accepted)
                elapsed = time.perf_counter() - started
                history.append(point.energy)
                forces.append(point.force_norm)
                times.append(elapsed)
                if point.violation > self.ctol and not warned:
                    warned = True
                    warnings.warn(
                        f"{name}: constraints were not satisfied to ctol={self.ctol:g} within "
                        f"maxconstraintsteps={self.maxconstraintsteps} (residual {point.violation:.3g}); "
                        "raise maxconstraintsteps or reduce the step",
                        ShapeOptWarning,
                        stacklevel=3,
                    )
                if not self.quiet:
                    logger.info(
                        "%s %5d  energy %.12g  |force| %.3e  step %.3e  active %d  residual %.2e",
                        name, iterations, point.energy, point.force_norm, point.step,
                        point.n_active_onesided, point.violation,
                    )
                change = abs(point.energy - previous.energy)
                scale = max(abs(point.energy), 1e-300)
                feasible = point.violation <= self.ctol
                # a step cut short by invalid trials (elements about to invert) may change the
                # energy little without being near a minimum
                strict = self.strict_convergence
                if feasible and change < self.etol * scale and not (strict and trial.blocked):
                    criterion = "etol"
                blocked_run = blocked_run + 1 if trial.blocked else 0
                if strict and blocked_run >= self.max_blocked:
                    criterion = "stalled"  # every step cut short by invalid trials: stuck
                if feasible and point.force_norm <= self.gtol:
                    criterion = "gtol"
                if callback is not None:
                    state = OptimizeState(name, iterations, point.x, point.energy, point.force_norm,
                                          point.step, point.n_active_onesided, point.violation, elapsed)
                    try:
                        if callback(state):
                            criterion = "callback"
                    except StopIteration:
                        criterion = "callback"
                if criterion != "maxiter":
                    break
            if criterion == "maxiter" and n == 0:
                iterations = 0
        finally:
            # whatever ends the run, the target holds the last accepted state
            target.commit(accepted)
        return OptimizeResult(
            converged=criterion in ("etol", "gtol", "roundoff"),
            criterion=criterion,
            message=MESSAGES[criterion],
            iterations=iterations,
            energy=float(point.energy),
            history=np.array(history),
            force_history=np.array(forces),
            times=np.array(times),
            constraint_violation=float(point.violation),
            n_energy=target.n_energy,
            n_gradient=target.n_gradient,
            n_hessian=target.n_hessian,
            rejected_trials=self.rejected_trials,
            method=name,
        )

    # -- the methods --------------------------------------------------------------------
    def method_options(self, method):
        """This optimizer's default options of ``method`` (a dataclass instance; change its
        fields to change the default of every later run of that method on this optimizer)."""
        spec = get_method(method)
        if spec.name not in self._method_options:
            self._method_options[spec.name] = spec.options()
        return self._method_options[spec.name]

    def minimize(self, method, n=1, callback=None, **options):
        """Run ``n`` iterations of the registered ``method`` (a name in
        :data:`~shapeopt.optimize.methods.METHODS`); returns an :class:`OptimizeResult`.

        ``options`` are the method's own (its options dataclass, e.g. ``memory`` for lbfgs)
        and, for this run only, any of the optimizer's shared options (``etol``, ``gtol``,
        ``stepsize``...).  ``callback(state)`` is called after every accepted iteration;
        returning True or raising ``StopIteration`` stops the run.
        """
        spec = get_method(method)
        own = set(spec.option_names())
        unknown = sorted(set(options) - own - set(DRIVER_OPTIONS))
        if unknown:
            raise ParameterError(
                f"{spec.name} has no option {', '.join(map(repr, unknown))}; its options: "
                f"{', '.join(sorted(own)) or 'none'}; shared options: {', '.join(DRIVER_OPTIONS)}")
        method_options = replace(self.method_options(spec.name), **{k: v for k, v in options.items() if k in own})
        shared = {k: v for k, v in options.items() if k not in own}
        saved = {k: getattr(self, k) for k in shared}
        try:
            for k, v in shared.items():
                setattr(self, k, v)
            if spec.solve is not None:
                return spec.solve(self, n, callback, method_options)
            return self._run(lambda driver: spec.stepper(driver, method_options), n, callback, method=spec.name)
        finally:
            for k, v in saved.items():
                setattr(self, k, v)

    def relax(self, n=1, callback=None, **options):
        """``n`` steps of fixed-step gradient descent (``x -= stepsize * force``), Morpho's
        method and the paper's; a step that would be invalid is halved until it is not."""
        return self.minimize("relax", n, callback, **options)

    def linesearch(self, n=1, callback=None, **options):
        """``n`` iterations of steepest descent with a line minimization (bracket, then
        Brent to a relative tolerance of 1e-3 in at most 10 iterations)."""
        return self.minimize("linesearch", n, callback, **options)

    def conjugate_gradient(self, n=1, callback=None, **options):
        """``n`` iterations of nonlinear conjugate gradients with the Hager–Zhang beta."""
        return self.minimize("conjugate_gradient", n, callback, **options)

    def lbfgs(self, n=1, callback=None, **options):
        """``n`` iterations of limited-memory BFGS on the projected gradient (``memory=10``)."""
        return self.minimize("lbfgs", n, callback, **options)

    def newton(self, n=1, callback=None, **options):
        """``n`` iterations of constrained Newton: the sparse Hessian of the Lagrangian solved
        in the tangent space of the active constraints (a regularized KKT system), with a
        backtracking line search.  Falls back to :meth:`lbfgs` when a functional has no
        Hessian.  Options: :class:`~shapeopt.optimize.methods.NewtonOptions`."""
        return self.minimize("newton", n, callback, **options)

    @property
    def contact(self):
        """Shorthand for ``method_options("newton").contact``."""
        return self.method_options("newton").contact

    @contact.setter
    def contact(self, value):
        self._method_options["newton"] = replace(self.method_options("newton"), contact=value)

    @property
    def contact_gap(self):
        """Shorthand for ``method_options("newton").contact_gap``."""
        return self.method_options("newton").contact_gap

    @contact_gap.setter
    def contact_gap(self, value):
        self._method_options["newton"] = replace(self.method_options("newton"), contact_gap=value)

    def __repr__(self):
        return (
            f"{type(self).__name__}(stepsize={self.stepsize}, steplimit={self.steplimit}, etol={self.etol}, "
            f"ctol={self.ctol}, maxconstraintsteps={self.maxconstraintsteps}, quiet={self.quiet})"
        )
