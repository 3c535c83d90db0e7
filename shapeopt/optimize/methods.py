"""The registry of optimization methods and the options each one takes.

``METHODS`` maps a method's name to a :class:`Method`: its stepper (the algorithm on flat
vectors) and the dataclass of its options.  :meth:`Optimizer.minimize
<shapeopt.optimize.driver.Optimizer.minimize>` looks the name up here, so a new method is
one stepper module plus one :func:`register_method` call::

    opt.minimize("lbfgs", 200, memory=20)
    opt.minimize("newton", 50, contact="active-set", linear_solver="dense")

Options are per run: the dataclass instance a run uses is a copy, so tuning one run never
changes another (or another optimizer).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, fields, replace
from functools import partial
from typing import TYPE_CHECKING, Callable

import numpy as np

from ..errors import ParameterError
from .fallbacks import Unchosen, choose_method_hint, fallback_chosen, warn_fallback

if TYPE_CHECKING:
    from .result import OptimizeResult

logger = logging.getLogger("shapeopt.optimize")

__all__ = [
    "Method", "METHODS", "register_method", "get_method", "solve_newton",
    "RelaxOptions", "LineSearchOptions", "ConjugateGradientOptions", "LBFGSOptions", "NewtonOptions",
]


def _check_number(owner, name, value, low=0.0, integer=False, strict=False):
    try:
        v = int(value) if integer else float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{owner} option {name} must be a number, got {value!r}") from None
    if integer and float(value) != v:
        raise ParameterError(f"{owner} option {name} must be an integer, got {value!r}")
    if not np.isfinite(v) or (v <= low if strict else v < low):
        raise ParameterError(f"{owner} option {name} must be a finite number {'>' if strict else '>='} {low:g}, "
                             f"got {value!r}")
    return v


@dataclass
class RelaxOptions:
    """``relax`` has no options of its own: its step is the optimizer's ``stepsize``."""


@dataclass
class LineSearchOptions:
    """Line minimization (Morpho's): bracket by halving/doubling, then Brent.

    Attributes
    ----------
    tol : float
        Relative tolerance of Brent's method (1e-3).
    maxiter : int
        Brent iterations at most (10).
    maxbracket : int
        Halvings or doublings while bracketing, at most (20).
    """

    tol: float = 1e-3
    maxiter: int = 10
    maxbracket: int = 20

    def __post_init__(self):
        self.tol = _check_number("line search", "tol", self.tol, strict=True)
        self.maxiter = _check_number("line search", "maxiter", self.maxiter, low=1, integer=True)
        self.maxbracket = _check_number("line search", "maxbracket", self.maxbracket, low=1, integer=True)


@dataclass
class ConjugateGradientOptions(LineSearchOptions):
    """Nonlinear CG: the line search's options and

    Attributes
    ----------
    eta : float
        The Hager–Zhang truncation (0.01).
    sigma : float
        Curvature test of the conjugacy (0.7): the next direction keeps the last one's memory
        only if the line search shrank the slope along it, ``|d.g_new| <= sigma |d.g_old|``
        (an approximate minimum along the line); otherwise it restarts as steepest descent.
    """

    eta: float = 0.01
    sigma: float = 0.7

    def __post_init__(self):
        super().__post_init__()
        self.eta = _check_number("conjugate_gradient", "eta", self.eta, strict=True)
        self.sigma = _check_number("conjugate_gradient", "sigma", self.sigma, strict=True)
        if self.sigma >= 1.0:
            raise ParameterError(f"conjugate_gradient option sigma must be below 1 (a slope that shrank), "
                                 f"got {self.sigma!r}")


@dataclass
class LBFGSOptions:
    """``memory``: curvature pairs kept (10)."""

    memory: int = 10

    def __post_init__(self):
        self.memory = _check_number("lbfgs", "memory", self.memory, low=1, integer=True)


@dataclass
class NewtonOptions:
    """Options of the Newton–Krylov method (see :mod:`shapeopt.optimize.newton`).

    Attributes
    ----------
    cg_maxiter : int
        Conjugate-gradient iterations per Newton step before the preconditioner is refreshed
        (10; four times as many near the minimum).
    shift : float
        Initial Levenberg–Marquardt shift, relative to the Hessian's scale (1e-8).
    min_shift : float
        Its floor (1e-8): keeps zero modes (rigid motions) from swamping the factorization.
    penalty : float
        Augmented-Lagrangian penalty ``rho`` relative to the Hessian's scale (1e6).
    linear_solver : str or LinearSolver
        Backend that factors the preconditioner: a name from
        :data:`shapeopt.optimize.linalg.LINEAR_SOLVERS` or a
        :class:`~shapeopt.optimize.linalg.LinearSolver`.  ``"auto"`` (the default): MKL
        PARDISO from a few thousand unknowns where the ``mkl`` wheel is installed, SuperLU
        otherwise; ``"pardiso"``, ``"superlu"``, ``"dense"`` (small systems) by name.
    contact : {"barrier", "active-set"}
        How one-sided local constraints (obstacles) are treated: ``"barrier"`` first solves
        with each replaced by a smooth barrier energy, which finds the contacts robustly, then
        holds the contacts it found exactly with the active set
        (:class:`~shapeopt.optimize.contact.BarrierContact`); ``"active-set"`` goes straight
        to the active set.
    contact_gap : float
        Range of the last barrier, in the units of the constraint's residual (a surface
        contact's: of its obstacle's size; 0.1: one barrier phase; a smaller gap adds phases of
        tenfold narrower ranges from 0.1 down to it, which docs/optimization.md compares with
        one).
    contact_rounds : int or None
        Linear solves per step for the direction's contacts: after each, the one-sided rows the
        step would push past their bound are held too and the direction is solved again, up to
        this many solves.  Several rounds keep a body swelling into obstacles from afar from
        inverting the elements behind its boundary; once the contacts are found they
        over-predict (the linearization puts far more rows in contact than the answer has) and
        cut the steps short, so one solve, with new contacts held by the line search's
        reprojection, is better (and one solve more where the last prediction puts back a
        contact already on its bound:
        :meth:`~shapeopt.optimize.newton.NewtonStepper._direction_with_contacts`).  ``None``
        (the default): 12 with ``contact="active-set"``, 1 in the barrier strategy's
        active-set phase (its contacts come from the barrier).
    vertex_rows : {"project", "penalty"}
        How held rows that each constrain one vertex (contacts with fixed obstacles) enter
        the Newton system: ``"project"`` (the default) fixes the step's normal part per
        vertex and solves in the tangent space (:mod:`shapeopt.optimize.tangent`), so the
        factored preconditioner does not depend on which contacts are held; ``"penalty"``
        adds ``penalty`` times their ``J^T J``, as every other row gets.
    fallback : str
        Method run instead when a term has no exact Hessian or a constraint no curvature
        (``"lbfgs"``).  Taking it gives a :class:`~shapeopt.ShapeOptWarning` naming what
        has none, unless ``fallback`` was given (even as ``"lbfgs"``): then the user chose it.
    """

    cg_maxiter: int = 10
    shift: float = 1e-8
    min_shift: float = 1e-8
    penalty: float = 1e6
    linear_solver: object = "auto"
    contact: str = "barrier"
    contact_gap: float = 0.1
    contact_rounds: int | None = None
    vertex_rows: str = "project"
    fallback: str = Unchosen("lbfgs")

    def __post_init__(self):
        self.cg_maxiter = _check_number("newton", "cg_maxiter", self.cg_maxiter, low=1, integer=True)
        self.shift = _check_number("newton", "shift", self.shift)
        self.min_shift = _check_number("newton", "min_shift", self.min_shift)
        self.penalty = _check_number("newton", "penalty", self.penalty, strict=True)
        self.contact_gap = _check_number("newton", "contact_gap", self.contact_gap, strict=True)
        if self.contact_rounds is not None:
            self.contact_rounds = _check_number("newton", "contact_rounds", self.contact_rounds, low=1, integer=True)
        if self.vertex_rows not in ("project", "penalty"):
            raise ParameterError(f"newton option vertex_rows must be 'project' or 'penalty', got {self.vertex_rows!r}")
        if self.contact not in ("barrier", "active-set"):
            raise ParameterError(f"newton option contact must be 'barrier' or 'active-set', got {self.contact!r}")
        if self.fallback == "newton" or self.fallback not in METHODS:
            raise ParameterError(f"newton option fallback must name another method ({', '.join(m for m in METHODS if m != 'newton')}), "
                                 f"got {self.fallback!r}")
        from .linalg import get_linear_solver

        get_linear_solver(self.linear_solver)  # fails early, naming the known backends


@dataclass(frozen=True)
class Method:
    """One registered optimization method.

    Attributes
    ----------
    name : str
        The name ``minimize`` takes (and the optimizer's alias method, for the built-ins).
    stepper : type
        A :class:`~shapeopt.optimize.stepper.Stepper` subclass: ``stepper(engine, options)``
        proposes each accepted point.
    options : type
        The dataclass of its options (validated in ``__post_init__``).
    summary : str
        One line for tables and ``--help`` texts.
    solve : callable, optional
        ``solve(optimizer, n, callback, settings, options) -> OptimizeResult`` for methods that
        need more than one run of their stepper (Newton: its fallback and contact phases;
        ``settings`` are the run's shared options, ``options`` the method's).  Default: one
        run of ``stepper`` through an engine.
    """

    name: str
    stepper: type
    options: type
    summary: str = ""
    solve: Callable[..., OptimizeResult] | None = None

    def option_names(self) -> list[str]:
        return [f.name for f in fields(self.options)]


#: name -> :class:`Method`, in the order tables list them
METHODS: dict[str, Method] = {}


def register_method(method: Method) -> Method:
    """Add (or replace) a :class:`Method` in :data:`METHODS`; returns it."""
    if not isinstance(method, Method):
        raise ParameterError(f"register_method needs a Method, got {type(method).__name__}")
    METHODS[method.name] = method
    return method


def get_method(name: str) -> Method:
    """The :class:`Method` registered under ``name``."""
    try:
        return METHODS[name]
    except (KeyError, TypeError):
        raise ParameterError(f"unknown optimization method {name!r}; registered: {', '.join(METHODS)}") from None


def solve_newton(optimizer, n, callback, settings, options):
    """Newton's ``solve``: its fallback method when a Hessian is missing, the
    barrier-then-active-set strategy (:class:`~shapeopt.optimize.contact.BarrierContact`)
    when the problem has one-sided constraints on vertex positions, else one engine run.

    A fallback the user did not choose (``NewtonOptions.fallback`` left at its default) is
    announced once per run by a :class:`~shapeopt.ShapeOptWarning`."""
    from .contact import BarrierContact
    from .newton import NewtonStepper, newton_available

    target = optimizer.target
    fallback = get_method(options.fallback)
    fallback_options = optimizer.method_options(fallback.name)
    ok, reason = newton_available(target)
    if not ok:
        logger.info("newton: %s; using %s instead", reason, fallback.name)
        if not fallback_chosen(options):
            warn_fallback(_no_newton_message(target, reason, fallback.name))
        return optimizer.run(fallback.stepper, n, callback, settings, fallback_options,
                             method=f"newton->{fallback.name}")
    onesided = [c for c in optimizer.problem.constraints if c.onesided]
    barrier = bool(onesided) and options.contact == "barrier" and optimizer.layout.vertex_block is not None
    flat = target.constraints_without_curvature(onesided=True)
    if flat and not fallback_chosen(options):
        warn_fallback(_flat_contacts_message(flat, fallback.name, barrier))
        # announced for the whole run: its phases and steps take the fallback silently
        options = replace(options, fallback=str(options.fallback))
    if barrier:
        return BarrierContact().solve(optimizer, n, callback, settings, options)
    stepper = partial(NewtonStepper, fallback=lambda engine: fallback.stepper(engine, fallback_options),
                      carry=optimizer.carry.setdefault("newton", {}))
    return optimizer.run(stepper, n, callback, settings, options, method="newton")


def _no_newton_message(target, reason, fallback):
    """What a run that Newton cannot start tells the user (``reason``: what has no second
    derivatives)."""
    fixes = []
    if target.terms_without_hessian():
        fixes.append("give the functional an exact Hessian (an element_hessians kernel)")
    if target.constraints_without_curvature(onesided=False):
        fixes.append("give the constraint a curvature (one made from a functional takes it from the functional's "
                     "Hessian)")
    return (f"newton: {reason}, so Newton cannot run: running {fallback} instead (res.method == "
            f"'newton->{fallback}'). To run Newton, {' and '.join(fixes)}; {choose_method_hint(fallback)}")


def _flat_contacts_message(flat, fallback, barrier):
    """What a run with one-sided constraints ``flat`` that have no curvature tells the user:
    what Newton does with them (``barrier``: the contact strategy runs)."""
    from .target import describe_constraint

    plural = len(flat) > 1
    held = f"switches to {fallback} once one of {'their' if plural else 'its'} rows is held (a contact)"
    what = (f"the barrier phase runs {fallback} (the barrier has no Hessian either) and the active-set phase {held}"
            if barrier else f"Newton {held}")
    names = "; ".join(describe_constraint(c) for c in flat)
    return (f"newton: one-sided constraint{'s' if plural else ''} without curvature ({names}): Newton has no "
            f"second-order model of {'them' if plural else 'it'}, so {what}. To avoid this, give "
            f"{'their functionals' if plural else 'its functional'} an exact Hessian (an element_hessians kernel) "
            f"or the constraint a curvature; {choose_method_hint(fallback)}")


def _register_builtins():
    from .cg import ConjugateGradientStepper
    from .lbfgs import LBFGSStepper
    from .linesearch import LineSearchStepper
    from .newton import NewtonStepper
    from .relax import RelaxStepper

    register_method(Method("relax", RelaxStepper, RelaxOptions,
                           "fixed step x -= stepsize * force (Morpho's, the paper's)"))
    register_method(Method("linesearch", LineSearchStepper, LineSearchOptions,
                           "steepest descent with a line minimization"))
    register_method(Method("conjugate_gradient", ConjugateGradientStepper, ConjugateGradientOptions,
                           "nonlinear conjugate gradients (Hager-Zhang)"))
    register_method(Method("lbfgs", LBFGSStepper, LBFGSOptions, "limited-memory BFGS"))
    register_method(Method("newton", NewtonStepper, NewtonOptions,
                           "Newton-Krylov on the Lagrangian's exact Hessian", solve=solve_newton))


_register_builtins()
