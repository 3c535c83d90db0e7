"""The engine of one optimizer run: shared settings, the accept/reject machinery, the loop.

The algorithms (:mod:`.relax`, :mod:`.linesearch`, :mod:`.cg`, :mod:`.lbfgs`,
:mod:`.newton`) are *steppers* that propose the next accepted point from the current one;
an :class:`Engine` owns everything they share, on flat vectors only:

* evaluation of energy, gradient, constraint rows and the projected force at a point;
* trial points: ``x + alpha d`` on the free degrees of freedom, reprojected onto the
  constraints, rejected (and counted) when they invert an element, make the energy
  non-finite, raise, or are vetoed by a term;
* convergence tests, history, logging, the callback, and restoring the last accepted
  state whatever ends the run (a KeyboardInterrupt included).

An engine is made for one run with a frozen copy of the :class:`Settings`, so nothing a run
does changes another.
"""

import logging
import time
import warnings
from dataclasses import dataclass, fields

import numpy as np

from .. import constraints as _c
from ..errors import OptimizationError, ParameterError, ShapeOptWarning
from .result import MESSAGES, OptimizeResult, OptimizeState

__all__ = ["Engine", "Settings", "Point", "Trial"]

logger = logging.getLogger("shapeopt.optimize")


def _nonnegative(name, value, integer=False):
    try:
        v = int(value) if integer else float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a number, got {value!r}") from None
    if not np.isfinite(v) or v < 0:
        raise ParameterError(f"{name} must be a finite non-negative number, got {value!r}")
    return v


@dataclass
class Settings:
    """The options every method shares (Morpho's names and defaults where Morpho has them).

    Attributes
    ----------
    stepsize : float
        The fixed step of ``relax`` and the first trial step of the line searches (0.1).
    steplimit : float
        Largest displacement of any unknown in one step of the line-search methods (0.5).
    etol : float
        Stop when an iteration's relative energy change is below it (1e-8).  This alone
        never makes a run converged: only the force test below does.
    ctol : float
        Constraint residual the reprojection drives to (1e-10).
    maxconstraintsteps : int
        Cap on the Newton steps of one reprojection (20; a warning says when it is hit).
    quiet : bool
        When False, one line per iteration goes to the ``shapeopt.optimize`` logger (INFO).
    gtol : float
        Converged (with the constraints within ``ctol``) when the projected force's norm is
        below ``gtol`` times the force scale: the larger of the first iterate's projected
        force and its whole gradient (whose part normal to the constraints the reactions
        balance), so a start that is already an equilibrium is recognised (1e-8).
    gatol : float
        Also converged when the projected force's norm is below this absolute value (0: off).
    force_scale : float
        The least scale ``gtol`` is relative to (0: the run's own); a run that continues a
        solve (the active-set phase after the barrier phases) is judged against the solve's.
    activetol : float
        One-sided constraints with residual below it are active, at their bound (1e-8).
    max_shortenings : int
        Halvings of a trial step before a stepper gives up on it (30).
    strict_convergence : bool
        When True, a step cut short because longer ones were invalid never counts as
        converged, and ``max_blocked`` such steps in a row stop the run as stalled (the
        barrier phases of Newton with obstacles run so).
    max_blocked : int
        See ``strict_convergence`` (20).
    check_geometry : bool
        After a solve, check the body's surface against every obstacle its one-sided
        constraints hold (:func:`shapeopt.geometry.check_geometry`: no face inside an
        obstacle, no obstacle inside the body), put the report in
        :attr:`~shapeopt.OptimizeResult.geometry`, and count a failed check as not converged
        (criterion ``"geometry"``) (True; a Morpho-style loop of one-iteration calls may
        turn it off and check once at the end).
    """

    stepsize: float = 0.1
    steplimit: float = 0.5
    etol: float = 1e-8
    ctol: float = 1e-10
    maxconstraintsteps: int = 20
    quiet: bool = False
    gtol: float = 1e-8
    gatol: float = 0.0
    force_scale: float = 0.0
    activetol: float = 1e-8
    max_shortenings: int = 30
    strict_convergence: bool = False
    max_blocked: int = 20
    check_geometry: bool = True

    def __post_init__(self):
        for name in ("stepsize", "steplimit", "etol", "ctol", "gtol", "gatol", "force_scale", "activetol"):
            setattr(self, name, _nonnegative(name, getattr(self, name)))
        for name in ("maxconstraintsteps", "max_shortenings", "max_blocked"):
            setattr(self, name, _nonnegative(name, getattr(self, name), integer=True))
        self.quiet = bool(self.quiet)
        self.strict_convergence = bool(self.strict_convergence)
        self.check_geometry = bool(self.check_geometry)

    @classmethod
    def names(cls):
        return tuple(f.name for f in fields(cls))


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

    @property
    def min_onesided_multiplier(self):
        """Smallest multiplier of the active one-sided rows (>= 0 at a KKT point; nan if none)."""
        onesided = self.rows.onesided[self.active]
        return float(self.multipliers[onesided].min()) if onesided.any() else float("nan")

    def weights(self):
        """The multipliers spread over every row (zero on inactive rows)."""
        lam = np.zeros(self.active.shape[0])
        lam[self.active] = self.multipliers
        return lam


class _History:
    """What a run records per accepted point (the start included)."""

    def __init__(self, point):
        self.energy, self.force, self.violation, self.active, self.time = [], [], [], [], []
        self.add(point, 0.0)

    def add(self, point, elapsed):
        self.energy.append(point.energy)
        self.force.append(point.force_norm)
        self.violation.append(point.violation)
        self.active.append(point.n_active_onesided)
        self.time.append(elapsed)


class Engine:
    """One run's machinery over a flat-vector ``target`` (a
    :class:`~shapeopt.optimize.target.ProblemTarget`) with the given :class:`Settings`."""

    #: the factor a fast-converging stepper's step must cut the force by for an energy change
    #: below ``etol`` not to stop the run (:attr:`~shapeopt.optimize.stepper.Stepper.fast_local_convergence`).
    #: Near a minimum the energy changes by about the force squared, below any ``etol`` long
    #: before the force test holds; a step that halves the force is progress (a tenfold cut
    #: stopped a gel pressed into beads at a relative force of 4e-5, two steps short of gtol)
    FAST_PROGRESS = 0.5

    def __init__(self, target, settings):
        self.target = target
        self.settings = settings
        self.rejected_trials = 0
        self.force_scale = 0.0

    @property
    def free(self):
        return self.target.free

    # -- machinery the steppers use -----------------------------------------------------
    def constraint_rows(self, x):
        return self.target.constraint_rows(x)

    def project(self, g, rows):
        """Projected gradient, active mask and multipliers at a point with these rows."""
        return _c.project_with_active_set(g, rows, self.target.free, self.settings.activetol)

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
        """Shorten ``alpha`` so that no unknown moves more than ``steplimit``."""
        size = self.target.displacement(d)
        steplimit = self.settings.steplimit
        if steplimit > 0 and size > 0 and alpha * size > steplimit:
            alpha = steplimit / size
        return alpha

    def trial(self, point, d, alpha, with_gradient=False, hold=None):
        """The reprojected point ``x + alpha d``, or None if it must be rejected (counted in
        :attr:`rejected_trials`).

        Functionals' warnings about a trial's state (an element compressed out of the energy's
        domain, say) are silenced: such a trial is rejected, and only accepted states matter.
        """
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ShapeOptWarning)
            t = self._trial(point, d, alpha, with_gradient, hold)
        self.rejected_trials += t is None
        return t

    def _trial(self, point, d, alpha, with_gradient, hold=None):
        s = self.settings
        x = point.x.copy()
        free = self.target.free
        x[free] += alpha * d[free]
        try:
            if point.rows.m:
                x, rows, violation, _ = _c.reproject(
                    x, self.constraint_rows, free, s.ctol, s.maxconstraintsteps, warn=False,
                    hold=hold(alpha) if callable(hold) else hold,
                )
            else:
                rows, violation = point.rows, 0.0
            if not np.all(np.isfinite(x)):
                return None
            if violation > s.ctol and violation > point.violation:
                logger.debug("trial step %.3g rejected: constraint residual %.3g after reprojection", alpha, violation)
                return None
            reason = self.target.invalid_reason(x, point.x)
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
        ``hold`` marks one-sided rows the reprojection keeps at their bound: a mask, or a
        function of the step length giving one."""
        blocked = False
        for _ in range(self.settings.max_shortenings):
            t = self.trial(point, d, alpha, with_gradient, hold)
            if t is not None and (accept is None or accept(t)):
                t.blocked = blocked
                return t
            blocked |= t is None
            alpha *= 0.5
        return None

    # -- the loop -----------------------------------------------------------------------
    def stationary(self, point):
        """The KKT test at ``point``: constraints within ``ctol`` and the projected force (the
        gradient less its part the active constraints' reactions balance, one-sided ones
        released where they pull) below ``gtol`` times the run's force scale, or ``gatol``."""
        s = self.settings
        return point.violation <= s.ctol and point.force_norm <= max(s.gtol * self.force_scale, s.gatol)

    def _feasible_start(self, x0):
        """``x0`` moved onto its constraints; an error if that leaves the mesh invalid or the
        energy infinite (a body started deep inside an obstacle, say)."""
        s, target = self.settings, self.target
        x1, _, violation, _ = _c.reproject(x0, self.constraint_rows, target.free, s.ctol, s.maxconstraintsteps)
        if not np.all(np.isfinite(x1)):
            return x0  # the constraints cannot be met from here: the steps will say so
        reason = target.invalid_reason(x1, x0)
        if reason is None:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", ShapeOptWarning)
                if not np.isfinite(target.energy(x1)):
                    reason = "the energy infinite (elements squeezed out of the energy's domain)"
        else:
            reason = f"the mesh invalid ({reason})"
        if reason is not None:
            raise OptimizationError(
                f"the start violates its constraints (largest residual {_c.constraint_violation(self.constraint_rows(x0)):.3g}) "
                f"and moving it onto them leaves {reason}; start the body outside its obstacles, "
                "or refine the mesh near them")
        return x1

    def run(self, make_stepper, n, callback=None, method=None):
        """Up to ``n`` iterations of the stepper ``make_stepper(engine)``; returns the
        :class:`OptimizeResult`.  ``method`` names the run (default: the stepper's name)."""
        s = self.settings
        n = _nonnegative("n", n, integer=True)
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
            if _c.constraint_violation(rows0) > s.ctol:
                # the start is off the constraint set (a random start for a level set, say)
                accepted = self._feasible_start(x0)
                target.commit(accepted)
            point = self.evaluate(accepted)
            stepper = make_stepper(self)
            name = method or stepper.name
            record = _History(point)
            iterations = 0
            self.force_scale = max(point.force_norm, float(np.linalg.norm(point.gradient[target.free])),
                                   s.force_scale)
            blocked_run = 0
            if self.stationary(point):
                criterion = "gtol"  # the start is an equilibrium already
                n = 0
            for iterations in range(1, n + 1):
                trial = stepper.step(point)
                if trial is None:
                    iterations -= 1
                    if self.stationary(point):
                        criterion = "gtol"
                    elif getattr(stepper, "roundoff", False):
                        criterion = "roundoff"
                    else:
                        criterion = "stalled"
                    break
                new = self.evaluate(trial.x, trial)
                stepper.accepted(point, new)
                previous, point = point, new
                accepted = point.x
                target.commit(accepted)
                elapsed = time.perf_counter() - started
                record.add(point, elapsed)
                if point.violation > s.ctol and not warned:
                    warned = True
                    warnings.warn(
                        f"{name}: constraints were not satisfied to ctol={s.ctol:g} within "
                        f"maxconstraintsteps={s.maxconstraintsteps} (residual {point.violation:.3g}); "
                        "raise maxconstraintsteps or reduce the step",
                        ShapeOptWarning,
                        stacklevel=4,
                    )
                if not s.quiet:
                    logger.info(
                        "%s %5d  energy %.12g  |force| %.3e  step %.3e  active %d  residual %.2e",
                        name, iterations, point.energy, point.force_norm, point.step,
                        point.n_active_onesided, point.violation,
                    )
                change = abs(point.energy - previous.energy)
                scale = max(abs(point.energy), 1e-300)
                feasible = point.violation <= s.ctol
                # a step cut short by invalid trials (elements about to invert) may change the
                # energy little without being near a minimum
                strict = s.strict_convergence
                # a fast-converging step (the force halved or more) is progress
                # however little the energy moved: stopping there left Newton one step short of gtol
                converging = (getattr(stepper, "fast_local_convergence", False)
                              and point.force_norm < self.FAST_PROGRESS * previous.force_norm)
                if feasible and change < s.etol * scale and not (strict and trial.blocked) and not converging:
                    criterion = "etol"  # the energy has stopped changing: not a claim of convergence
                blocked_run = blocked_run + 1 if trial.blocked else 0
                if strict and blocked_run >= s.max_blocked:
                    criterion = "stalled"  # every step cut short by invalid trials: stuck
                if self.stationary(point):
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
            # a stop at round-off is not convergence: its force is above gtol (MESSAGES)
            converged=criterion == "gtol",
            criterion=criterion,
            message=MESSAGES[criterion],
            iterations=iterations,
            energy=float(point.energy),
            history=np.array(record.energy),
            force_history=np.array(record.force),
            times=np.array(record.time),
            violation_history=np.array(record.violation),
            active_history=np.array(record.active, dtype=int),
            force=point.force_norm,
            force_scale=self.force_scale,
            active=point.n_active_onesided,
            min_multiplier=point.min_onesided_multiplier,
            constraint_violation=float(point.violation),
            n_energy=target.n_energy,
            n_gradient=target.n_gradient,
            n_hessian=target.n_hessian,
            rejected_trials=self.rejected_trials,
            method=name,
            x=accepted.copy(),
        )
