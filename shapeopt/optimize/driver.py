"""The optimizer a script talks to: Morpho's option attributes and one entry, ``minimize``.

An :class:`Optimizer` joins a problem to the unknowns it moves (a
:class:`~shapeopt.dofs.DofLayout`).  ``opt.minimize(method, n, **options)`` looks the
method up in :data:`~shapeopt.optimize.methods.METHODS`, freezes this optimizer's shared
options (its attributes) and the method's options into copies, and runs an
:class:`~shapeopt.optimize.engine.Engine`; ``relax``, ``newton``... are aliases, so
Morpho-style scripts read as before.
"""

from __future__ import annotations

from dataclasses import fields, replace
from typing import TYPE_CHECKING, Any, Callable

from ..errors import ParameterError
from .engine import Engine, Settings
from .methods import get_method
from .solved_geometry import judge_geometry, outermost_solve, solved_geometry
from .target import ProblemTarget

if TYPE_CHECKING:
    from .._typing import FloatArray
    from ..dofs import DofLayout
    from ..problem import OptimizationProblem
    from .result import OptimizeResult, OptimizeState
    from .stepper import Stepper

__all__ = ["Optimizer", "DRIVER_OPTIONS"]

#: options every method shares (attributes of the optimizer, Morpho's names)
DRIVER_OPTIONS: tuple[str, ...] = Settings.names()


class Optimizer:
    """Minimizes a problem's energy over the unknowns of ``layout``, subject to its constraints.

    :class:`~shapeopt.ShapeOptimizer` (vertex positions) and
    :class:`~shapeopt.FieldOptimizer` (a field's values) build the layout for you; give one
    yourself to optimize any mix of vertices, fields and :class:`~shapeopt.dofs.Unknowns`.

    Parameters
    ----------
    problem : OptimizationProblem
    layout : DofLayout
    settings : Settings, optional
        Initial values of the shared options (default: Morpho's).

    Options (attributes)
    --------------------
    The fields of :class:`~shapeopt.optimize.engine.Settings`: ``stepsize`` (0.1),
    ``steplimit`` (0.5), ``etol`` (1e-8), ``ctol`` (1e-10), ``maxconstraintsteps`` (20),
    ``quiet`` (False), ``gtol`` (1e-8, relative), ``gatol`` (0), ``force_scale`` (0),
    ``activetol`` (1e-8),
    ``max_shortenings`` (30),
    ``strict_convergence`` (False), ``max_blocked`` (20), ``check_geometry`` (True).  Each
    method's own options are
    keyword arguments of :meth:`minimize` (their defaults: :meth:`method_options`).
    """

    # the shared options, set from Settings in __init__
    stepsize: float
    steplimit: float
    etol: float
    ctol: float
    maxconstraintsteps: int
    quiet: bool
    gtol: float
    gatol: float
    force_scale: float
    activetol: float
    max_shortenings: int
    strict_convergence: bool
    max_blocked: int
    check_geometry: bool

    def __init__(self, problem: OptimizationProblem, layout: DofLayout, settings: Settings | None = None) -> None:
        self.problem: OptimizationProblem = problem
        self.layout: DofLayout = layout
        self.target: ProblemTarget = ProblemTarget(problem, layout)
        for f in fields(Settings):
            setattr(self, f.name, getattr(settings or Settings(), f.name))
        self._method_options: dict[str, Any] = {}
        # what a method leaves for its next call on this optimizer (Newton: its factorization
        # and shift), so a Morpho-style loop of newton(1) calls continues one solve
        self.carry: dict[str, Any] = {}

    # -- options ------------------------------------------------------------------------
    def settings(self, **overrides: Any) -> Settings:
        """The shared options now (a validated :class:`Settings` copy), with ``overrides``."""
        values = {name: getattr(self, name) for name in DRIVER_OPTIONS}
        values.update(overrides)
        return Settings(**values)

    def for_problem(self, problem: OptimizationProblem, settings: Settings | None = None) -> Optimizer:
        """An :class:`Optimizer` of another ``problem`` over the same unknowns, with these
        ``settings`` (default: this optimizer's); a strategy runs its phases on such."""
        return Optimizer(problem, self.layout, settings or self.settings())

    def method_options(self, method: str) -> Any:
        """This optimizer's default options of ``method`` (a dataclass instance; change its
        fields to change the default of every later run of that method on this optimizer)."""
        spec = get_method(method)
        if spec.name not in self._method_options:
            self._method_options[spec.name] = spec.options()
        return self._method_options[spec.name]

    # -- public helpers -----------------------------------------------------------------
    def total_energy(self) -> float:
        """The problem's total energy at the current state."""
        return self.target.energy(self.target.get())

    def total_force(self) -> FloatArray:
        """The force the optimizer moves along: minus the energy gradient, projected onto the
        tangent space of the active constraints, zero on fixed unknowns (shape of the
        unknowns: ``(nv, dim)`` for a mesh)."""
        point = Engine(self.target, self.settings()).evaluate(self.target.get())
        return (-point.projected).reshape(self.target.shape)

    # -- the one entry ------------------------------------------------------------------
    def minimize(self, method: str, n: int = 1, callback: Callable[[OptimizeState], Any] | None = None, **options: Any) -> OptimizeResult:
        """Run ``n`` iterations of the registered ``method`` (a name in
        :data:`~shapeopt.optimize.methods.METHODS`); returns an :class:`OptimizeResult`.

        ``options`` are the method's own (its options dataclass, e.g. ``memory`` for lbfgs,
        ``linear_solver`` for newton) and, for this run only, any of the shared options
        (``etol``, ``gtol``, ``stepsize``...).  ``callback(state)`` is called after every
        accepted iteration with an :class:`OptimizeState`; returning True or raising
        ``StopIteration`` stops the run.  After the run the body's surface is checked
        against the obstacles of the one-sided constraints (``check_geometry``,
        :attr:`OptimizeResult.geometry`).
        """
        spec = get_method(method)
        own = set(spec.option_names())
        unknown = sorted(set(options) - own - set(DRIVER_OPTIONS))
        if unknown:
            raise ParameterError(
                f"{spec.name} has no option {', '.join(map(repr, unknown))}; its options: "
                f"{', '.join(sorted(own)) or 'none'}; shared options: {', '.join(DRIVER_OPTIONS)}")
        method_options = replace(self.method_options(spec.name), **{k: v for k, v in options.items() if k in own})
        settings = self.settings(**{k: v for k, v in options.items() if k not in own})
        with outermost_solve() as outermost:
            if spec.solve is not None:
                result = spec.solve(self, n, callback, settings, method_options)
            else:
                result = self.run(spec.stepper, n, callback, settings, method_options, method=spec.name)
        if outermost and settings.check_geometry:
            result = judge_geometry(result, solved_geometry(self.problem, self.target))
        return result

    def run(
        self,
        stepper: Callable[..., Stepper],
        n: int,
        callback: Callable[[OptimizeState], Any] | None,
        settings: Settings,
        options: Any,
        method: str | None = None,
    ) -> OptimizeResult:
        """One engine run of ``stepper(engine, options)`` with ``settings`` (what
        :meth:`minimize` does for a method without a ``solve`` of its own)."""
        return Engine(self.target, settings).run(lambda engine: stepper(engine, options), n, callback, method=method)

    # -- Morpho's names -----------------------------------------------------------------
    def relax(self, n: int = 1, callback: Callable[[OptimizeState], Any] | None = None, **options: Any) -> OptimizeResult:
        """``n`` steps of fixed-step gradient descent (``x -= stepsize * force``), Morpho's
        method and the paper's; a step that would be invalid is halved until it is not."""
        return self.minimize("relax", n, callback, **options)

    def linesearch(self, n: int = 1, callback: Callable[[OptimizeState], Any] | None = None, **options: Any) -> OptimizeResult:
        """``n`` iterations of steepest descent with a line minimization (bracket, then
        Brent to a relative tolerance of 1e-3 in at most 10 iterations)."""
        return self.minimize("linesearch", n, callback, **options)

    def conjugate_gradient(self, n: int = 1, callback: Callable[[OptimizeState], Any] | None = None, **options: Any) -> OptimizeResult:
        """``n`` iterations of nonlinear conjugate gradients with the Hager–Zhang beta."""
        return self.minimize("conjugate_gradient", n, callback, **options)

    def lbfgs(self, n: int = 1, callback: Callable[[OptimizeState], Any] | None = None, **options: Any) -> OptimizeResult:
        """``n`` iterations of limited-memory BFGS on the projected gradient (``memory=10``)."""
        return self.minimize("lbfgs", n, callback, **options)

    def newton(self, n: int = 1, callback: Callable[[OptimizeState], Any] | None = None, **options: Any) -> OptimizeResult:
        """``n`` iterations of constrained Newton–Krylov on the Lagrangian's exact Hessian, with
        a backtracking line search; obstacles are found with barriers first.  Falls back to
        :meth:`lbfgs` when a term has no Hessian.  Options:
        :class:`~shapeopt.optimize.methods.NewtonOptions`."""
        return self.minimize("newton", n, callback, **options)

    @property
    def contact(self) -> str:
        """Shorthand for ``method_options("newton").contact`` (``"barrier"`` or ``"active-set"``)."""
        return self.method_options("newton").contact

    @contact.setter
    def contact(self, value: str) -> None:
        self._method_options["newton"] = replace(self.method_options("newton"), contact=value)

    @property
    def contact_gap(self) -> float:
        """Shorthand for ``method_options("newton").contact_gap``."""
        return self.method_options("newton").contact_gap

    @contact_gap.setter
    def contact_gap(self, value: float) -> None:
        self._method_options["newton"] = replace(self.method_options("newton"), contact_gap=value)

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(stepsize={self.stepsize}, steplimit={self.steplimit}, etol={self.etol}, "
            f"ctol={self.ctol}, maxconstraintsteps={self.maxconstraintsteps}, quiet={self.quiet})"
        )
