"""Gradient flows as a sequence of minimizations (minimizing movements).

A body whose energy ``E`` is dissipated by a :class:`~shapeopt.functionals.dissipation.Dissipation`
``D`` (a friction, say) moves by the gradient flow ``dD/dxdot = -dE/dx``.  Its implicit
Euler step is a minimization::

    x_{n+1} = argmin_x  E(x) + D(x, x_n) / dt

solved here by the framework's own optimizer on the problem with ``D / dt`` added: every
constraint, obstacle, fixed vertex and extra unknown of the problem holds in every step, as
in a static solve.  The scheme is first order in ``dt`` and unconditionally stable: each
step lowers the energy (``E(x_{n+1}) + D/dt <= E(x_n)``), which :class:`GradientFlow` checks.

Time steps are either controlled by the state's error (``steps="adaptive"``: the local
error of the implicit Euler step, estimated from the state's curvature in time, held below
``rtol`` of the step's change plus ``atol``) or grow geometrically (``steps="geometric"``,
for a relaxation that spans decades); a fixed step is ``steps="geometric", growth=1``.  A
step whose solve fails (not converged, a trial outside the energy's domain, the energy
going up) is retried with a quarter of its step, and counted in the result; below
``dt_min`` the flow stops with a :class:`FlowError`, never with a silent jump.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Callable, Iterable

import numpy as np

from ..arguments import positive
from ..errors import OptimizationError, ParameterError, ShapeOptError
from ..functionals.dissipation import Dissipation
from ..terms import Energy

if TYPE_CHECKING:
    from ..mesh import Mesh
    from ..problem import OptimizationProblem
    from .driver import Optimizer
    from .result import OptimizeResult

__all__ = ["GradientFlow", "FlowStep", "FlowResult", "FlowState", "FlowError", "STEP_RULES"]

#: how time steps are chosen (see the module docstring)
STEP_RULES = ("adaptive", "geometric")

#: a failed step is retried with this fraction of its time step
RETRY_FACTOR = 0.25

#: an accepted step's energy may exceed the previous one by this much of its size (round-off)
ENERGY_SLACK = 1e-12


class FlowError(OptimizationError):
    """A gradient flow cannot go on: a step failed even at the smallest step allowed."""


@dataclass
class FlowStep:
    """One accepted time step.

    Attributes
    ----------
    index : int
        1 for the first step of a run (0 for a step taken alone, :meth:`GradientFlow.step`).
    t : float
        The time at its end.
    dt : float
        Its time step.
    energy : float
        ``E`` at its end (the problem's energy, without the dissipation).
    dissipation : float
        ``D(x_{n+1}, x_n) / dt``, the dissipation term at the step's minimum.
    force : float
        The final projected force of the step's minimization (its residual).
    iterations : int
        The step's optimizer iterations.
    at_roundoff : bool
        The step's minimization stopped at round-off (no step changes its objective
        measurably) with :attr:`force` above the tolerance: as stationary as double precision
        resolves, accepted and counted (:attr:`FlowResult.roundoff`).  It happens where the
        time step is so small that the dissipation term's curvature swamps the force.
    retries : int
        How often the step was retried smaller before it was accepted (each a failed solve:
        :attr:`failures` says why).
    rejected : int
        How often the adaptive rule took the step again shorter because its error estimate
        was above the tolerance (not a failure: the cost of the error control).
    error : float
        The local error estimate of the step (a length; nan for the first step and fixed
        steps, which have no previous step to estimate from).
    seconds : float
        Wall time of the step, retries included.
    failures : list of str
        Why each retry was needed.
    """

    index: int
    t: float
    dt: float
    energy: float
    dissipation: float
    force: float
    iterations: int
    at_roundoff: bool = False
    retries: int = 0
    rejected: int = 0
    error: float = float("nan")
    seconds: float = 0.0
    failures: list[str] = field(default_factory=list)


@dataclass
class FlowState:
    """What a flow's ``callback`` sees after every accepted step: the step, the flow (its
    mesh holds the state now, and its dissipation already measures from it), the step's
    optimizer result, and the state the step started from (``previous``: its unknowns as a
    flat vector), so that the step's objective ``E + D(x, previous) / dt``, whose minimum the
    state is, can still be evaluated (a contact's reaction balances its gradient)."""

    step: FlowStep
    flow: GradientFlow
    result: OptimizeResult
    previous: np.ndarray | None = None

    def objective_gradient(self) -> np.ndarray:
        """The gradient of the step's objective ``E + D(x, x_n) / dt`` at the state, per
        vertex ``(nv, dim)``: what the constraints' reactions balance."""
        flow = self.flow
        target = flow.energy_optimizer.target
        layout = target.layout
        gradient = target.energy_and_gradient(target.get())[1][layout.slice(layout.vertex_block)]
        gradient = gradient.reshape(flow.mesh.vertices.shape)
        if self.previous is None:
            return gradient
        moved_on = flow.dissipation.previous
        flow.dissipation.previous = flow.layout_vertices(self.previous)
        try:
            return gradient + flow.dissipation.gradient(flow.mesh) / self.step.dt
        finally:
            flow.dissipation.previous = moved_on


@dataclass
class FlowResult:
    """The outcome of :meth:`GradientFlow.run`.

    Attributes
    ----------
    steps : list of FlowStep
        The accepted steps, in order.
    t : ndarray
        The time at the start and after every step (``len(steps) + 1`` values).
    energy : ndarray
        ``E`` at the same times.
    converged : bool
        Whether every step's minimization converged, or stopped at round-off (counted in
        :attr:`roundoff`), and the run was not stopped early by a step budget.
    equilibrium : bool
        Whether the final state is an equilibrium of ``E`` alone: its projected force (without
        the dissipation) is below ``gtol`` times :attr:`force_scale`.
    force : float
        That final projected force of ``E``.
    force_scale : float
        The projected force of ``E`` at the flow's start, what ``gtol`` is relative to in
        every step and in :attr:`equilibrium`.
    message : str
        Why the run stopped.
    retried : int
        Steps retried smaller, in all.
    roundoff : int
        Steps whose minimization stopped at round-off above the force tolerance
        (:attr:`FlowStep.at_roundoff`).
    rejected : int
        Steps the adaptive rule took again shorter for their error, in all
        (:attr:`FlowStep.rejected`).
    seconds : float
    """

    steps: list[FlowStep]
    t: np.ndarray
    energy: np.ndarray
    converged: bool
    equilibrium: bool
    force: float
    force_scale: float
    message: str
    retried: int = 0
    roundoff: int = 0
    rejected: int = 0
    seconds: float = 0.0

    @property
    def monotone(self) -> bool:
        """Whether the energy never rose from one step to the next (beyond round-off)."""
        scale = np.maximum(np.abs(self.energy[:-1]), 1.0)
        return bool(np.all(np.diff(self.energy) <= ENERGY_SLACK * scale))

    def __str__(self) -> str:
        return (f"gradient flow: {self.message}; {len(self.steps)} steps to t = {self.t[-1]:.6g}, "
                f"{self.rejected} retaken shorter for their error, {self.retried} retried smaller after a failed "
                f"solve, {self.roundoff} stopped at round-off; energy {self.energy[-1]:.12g}, force of the energy "
                f"{self.force:.2e} ({self.force / self.force_scale if self.force_scale > 0 else float('inf'):.1e} "
                f"of its start){'; at equilibrium' if self.equilibrium else ''}")


def _positive(name, value, allow_none=False):
    """:func:`shapeopt.arguments.positive`, or None where ``allow_none`` and ``value`` is None."""
    return None if value is None and allow_none else positive(name, value)


class GradientFlow:
    """The gradient flow of ``problem``'s energy through ``dissipation``, by minimizing movements.

    Parameters
    ----------
    problem : OptimizationProblem
        The energy, constraints, obstacles, fixed vertices and unknowns, as for a static
        solve (it is not changed: the flow solves a copy with the dissipation added).
    dissipation : Dissipation
        ``D(x, x_n)``, e.g. :class:`~shapeopt.functionals.dissipation.Friction`; its
        previous state is set to the mesh's vertices now and moved on after every step.
    mesh : Mesh, optional
        The body (default: the problem's mesh); it holds the flow's state at every moment.
    method : str
        The optimizer method of each step (default ``"newton"``; its obstacles are found
        with barriers, as in a static solve).
    gtol : float
        A step has converged when its projected force is below ``gtol`` times the energy's
        projected force at the start of the flow (:attr:`force_scale`), the same scale at
        every step so that the tolerance does not tighten as the flow slows down.
    max_iterations : int
        Iterations of one step's minimization.
    options
        Further options of the optimizer (shared ones such as ``ctol``, or the method's own).
        Newton's ``contact`` defaults to ``"active-set"`` here: each step starts from the
        previous state, whose contacts are the right first guess, so the contacts are held
        exactly from the first iteration (3–4 iterations a step on the default scene).  The
        barrier strategy of a static solve, which finds contacts from afar, took 20–40
        iterations in every step; ``contact="barrier"`` asks for it.

    Examples
    --------
    A loop of fluid relaxing under its line tension at fixed area, in time steps growing
    by 1.3 up to t = 1000: it ends at the regular polygon of its area.

    >>> import numpy as np, shapeopt as so
    >>> t = np.linspace(0, 2 * np.pi, 17)[:-1]
    >>> loop = so.Mesh(np.c_[1.5 * np.cos(t), np.sin(t) / 1.5], [[i, (i + 1) % 16] for i in range(16)])
    >>> problem = so.OptimizationProblem(loop)
    >>> _ = problem.add_energy(so.Length())
    >>> _ = problem.add_constraint(so.AreaEnclosed())
    >>> area = so.AreaEnclosed().total(loop)
    >>> flow = so.GradientFlow(problem, so.Friction(1.0, reference=loop.copy()))
    >>> result = flow.run(t_end=1000.0, dt=0.01, steps="geometric", growth=1.3)
    >>> result.monotone, result.converged
    (True, True)
    >>> polygon = 2 * np.sqrt(16 * np.tan(np.pi / 16) * area)  # the regular 16-gon's perimeter
    >>> bool(abs(result.energy[-1] - polygon) < 1e-9)
    True
    """

    def __init__(self, problem: OptimizationProblem, dissipation: Dissipation, mesh: Mesh | None = None, *,
                 method: str = "newton", gtol: float = 1e-8, max_iterations: int = 100, **options: Any) -> None:
        from . import ShapeOptimizer

        if not isinstance(dissipation, Dissipation):
            raise ParameterError(f"the dissipation must be a shapeopt Dissipation (e.g. so.Friction), "
                                 f"got {type(dissipation).__name__}")
        mesh = problem.mesh if mesh is None else mesh
        if mesh is None:
            raise ParameterError("GradientFlow needs a Mesh (pass it, or build the problem with one)")
        self.mesh: Mesh = mesh
        self.dissipation: Dissipation = dissipation
        dissipation.previous = mesh.vertices
        self._term = Energy(dissipation, None, 1.0)
        self.problem: OptimizationProblem = problem.copy(energies=list(problem.energies) + [self._term])
        self.optimizer: Optimizer = ShapeOptimizer(self.problem, mesh)
        self.optimizer.quiet = True
        self.energy_optimizer: Optimizer = self.optimizer.for_problem(problem)
        self.method: str = method
        self.gtol: float = _positive("gtol", gtol)
        if int(max_iterations) < 1:
            raise ParameterError(f"max_iterations must be at least 1, got {max_iterations!r}")
        self.max_iterations: int = int(max_iterations)
        if method == "newton":
            options.setdefault("contact", "active-set")
        self.options: dict[str, Any] = dict(options)
        self.t: float = 0.0
        self.force_scale: float = self.energy_force()
        self._energy_now: float = self.energy()  # E at the accepted state (each step's bound to beat)
        self._last_change: np.ndarray | None = None  # x_n - x_{n-1}, for the error estimate
        self._last_dt: float | None = None

    # -- reading ------------------------------------------------------------------------
    def energy(self) -> float:
        """The problem's energy ``E`` now (without the dissipation)."""
        return self.energy_optimizer.total_energy()

    def energy_force(self) -> float:
        """The norm of ``E``'s projected force now (the static problem's residual)."""
        return float(np.linalg.norm(self.energy_optimizer.total_force()))

    def layout_vertices(self, x: np.ndarray) -> np.ndarray:
        """The vertex positions ``(nv, dim)`` within a flat vector ``x`` of the unknowns."""
        layout = self.optimizer.target.layout
        return np.asarray(x)[layout.slice(layout.vertex_block)].reshape(self.mesh.vertices.shape)

    # -- one step -----------------------------------------------------------------------
    def step(self, dt: float) -> tuple[FlowStep, OptimizeResult]:
        """One implicit Euler step of ``dt`` from the current state, not retried and with no
        error control: returns the step and its optimizer result, with the state, the time
        and the dissipation's previous state moved on.  Raises :class:`FlowError` with the
        reason if it failed (everything is then as before)."""
        x_old = self.optimizer.target.get()
        step, result = self._solve_step(dt)
        self._advance(step, x_old, self.optimizer.target.get())
        return step, result

    def _solve_step(self, dt: float) -> tuple[FlowStep, OptimizeResult]:
        """The minimization of one step of ``dt``, the state moved to its minimum; the time and
        the previous state are left for the caller to move on (:meth:`_advance`) once it
        accepts the step.  Raises :class:`FlowError` if it failed (the state restored)."""
        dt = _positive("dt", dt)
        target = self.optimizer.target
        x_old = target.get()
        energy_old = self._energy_now
        self._term.prefactor = 1.0 / dt
        # Newton's carried state (its lagged factorization, the preconditioner of its Krylov
        # solves) goes on from the last accepted step, whose Hessian differs little: 16 % less
        # time on 6 beads at draft (18.7 against 22.2 s to one slowest time).  A failed step's
        # is dropped (its shift may have grown where the step could not be solved).
        started = time.perf_counter()
        options: dict[str, Any] = dict(etol=0.0, gtol=self.gtol, force_scale=self.force_scale)
        options.update(self.options)
        try:
            result = self.optimizer.minimize(self.method, self.max_iterations, **options)
        except ShapeOptError as exc:
            target.commit(x_old)
            self.optimizer.carry.clear()
            raise FlowError(f"the step's solve failed: {exc}") from exc
        reason = None
        energy = self.energy()
        if not (result.converged or result.at_roundoff):
            reason = f"the step's solve did not converge ({result.message}, force {result.force:.2e})"
        elif not energy <= energy_old + ENERGY_SLACK * max(abs(energy_old), 1.0):
            reason = f"the energy rose from {energy_old:.12g} to {energy:.12g}"
        if reason is not None:
            target.commit(x_old)
            self.optimizer.carry.clear()
            raise FlowError(reason)
        x_new = target.get()
        dissipation = float(self._term.value(target.state(x_new)))
        step = FlowStep(index=0, t=self.t + dt, dt=dt, energy=energy, dissipation=dissipation,
                        force=float(result.force), iterations=int(result.iterations),
                        at_roundoff=bool(result.at_roundoff and not result.converged),
                        seconds=time.perf_counter() - started)
        step.error = self._error_estimate(x_old, x_new, dt)
        return step, result

    def _error_estimate(self, x_old, x_new, dt):
        """The implicit Euler step's local error, ``dt^2 / 2 |x''|``, from the change of the
        state's velocity since the previous step (the largest over the unknowns, a length)."""
        if self._last_change is None or self._last_dt is None:
            return float("nan")
        change = x_new - x_old
        predicted = self._last_change * (dt / self._last_dt)
        return float(np.max(np.abs(change - predicted))) * dt / (dt + self._last_dt)

    def _advance(self, step, x_old, x_new):
        self._last_change = x_new - x_old
        self._last_dt = step.dt
        self.t = step.t
        self._energy_now = step.energy
        self.dissipation.previous = self.mesh.vertices

    # -- the run --------------------------------------------------------------------------
    def run(self, t_end: float, dt: float, *, steps: str = "adaptive", rtol: float = 0.05,
            atol: float | None = None, growth: float = 2.0, dt_max: float | None = None,
            dt_min: float | None = None, times: Iterable[float] = (), max_steps: int = 100_000,
            until_equilibrium: bool = False,
            callback: Callable[[FlowState], Any] | None = None) -> FlowResult:
        """Flow from the current time to ``t_end``, starting with the time step ``dt``.

        Parameters
        ----------
        t_end : float
            The time to reach.
        dt : float
            The first time step.
        steps : {"adaptive", "geometric"}
            ``"adaptive"``: each step's local error held below ``rtol`` times the step's
            largest change plus ``atol``; a step above it is taken again shorter, and the
            next step grows by at most ``growth``.  ``"geometric"``: every step ``growth``
            times the one before (``growth=1``: fixed steps).
        rtol : float
            The adaptive rule's relative tolerance (of each step's largest change).
        atol : float, optional
            The adaptive rule's absolute tolerance, a length; by default ``1e-6`` times the
            body's size (the diagonal of its bounding box).
        growth : float
            The largest (adaptive) or the constant (geometric) ratio of a step to the one
            before.
        dt_max, dt_min : float, optional
            Bounds of the time step; a step that fails at ``dt_min`` (default ``1e-6 dt``)
            stops the flow with a :class:`FlowError`.
        times : iterable of float
            Times the steps land on exactly (for output), besides ``t_end``.
        max_steps : int
            A budget of accepted steps (the result is then not converged).
        until_equilibrium : bool
            Stop early once the state is an equilibrium of the energy alone (its projected
            force below ``gtol`` of the start's).
        callback : callable, optional
            ``callback(FlowState)`` after every accepted step; returning True stops the run.
        """
        t_end = float(t_end)
        if not t_end > self.t:
            raise ParameterError(f"t_end must be after the current time {self.t:g}, got {t_end!r}")
        dt = _positive("dt", dt)
        if steps not in STEP_RULES:
            raise ParameterError(f"steps must be one of {', '.join(STEP_RULES)}, got {steps!r}")
        growth = _positive("growth", growth)
        if steps == "adaptive" and growth <= 1.0:
            raise ParameterError(f"the adaptive rule needs growth > 1 (the most a step may grow), got {growth!r}")
        rtol = _positive("rtol", rtol)
        if atol is None:
            extent = self.mesh.vertices.max(axis=0) - self.mesh.vertices.min(axis=0)
            atol = 1e-6 * float(np.linalg.norm(extent))
        atol = _positive("atol", atol)
        dt_max = _positive("dt_max", dt_max, allow_none=True) or math.inf
        dt_min = _positive("dt_min", dt_min, allow_none=True) or 1e-6 * dt
        stops = sorted({float(s) for s in times if self.t < float(s) < t_end} | {t_end})
        started = time.perf_counter()
        accepted: list[FlowStep] = []
        self._energy_now = self.energy()  # the state may have been moved since the last run
        t_values, energies = [self.t], [self._energy_now]
        message = f"reached t = {t_end:g}"
        converged = True
        planned = min(dt, dt_max)  # the rule's next step, before landing cuts and retries
        while self.t < t_end * (1 - 1e-14):
            if len(accepted) >= max_steps:
                message, converged = f"stopped after max_steps = {max_steps} steps", False
                break
            stop = next(s for s in stops if s > self.t * (1 + 1e-14))
            landing = stop - self.t <= planned * (1 + 1e-9)
            trial = stop - self.t if landing else planned  # cut to land on the stop
            x_old = self.optimizer.target.get()
            failures: list[str] = []
            rejected = 0
            step_started = time.perf_counter()
            while True:
                try:
                    step, result = self._solve_step(trial)
                except FlowError as exc:
                    failures.append(f"dt {trial:.3g}: {exc}")
                    if trial * RETRY_FACTOR < dt_min:
                        raise FlowError(
                            f"the flow could not step on from t = {self.t:.6g}: the step failed down to dt "
                            f"{trial:.3g} (dt_min {dt_min:.3g}); the last failure: {exc}. Give a smaller dt_min, "
                            "a looser gtol or more max_iterations") from exc
                    trial *= RETRY_FACTOR
                    landing = False
                    continue
                if steps == "adaptive" and np.isfinite(step.error):
                    tolerance = rtol * float(np.max(np.abs(self.optimizer.target.get() - x_old))) + atol
                    if step.error > tolerance and trial * RETRY_FACTOR >= dt_min:
                        # too inaccurate (not a failed solve): undo, and take it again shorter
                        self.optimizer.target.commit(x_old)
                        trial *= max(RETRY_FACTOR, 0.9 * math.sqrt(tolerance / step.error))
                        landing = False
                        rejected += 1
                        continue
                break
            x_new = self.optimizer.target.get()
            if landing:
                step.t = stop  # exactly, not stop plus round-off
            step.index = len(accepted) + 1
            step.retries = len(failures)
            step.failures = failures
            step.rejected = rejected
            step.seconds = time.perf_counter() - step_started
            self._advance(step, x_old, x_new)
            accepted.append(step)
            t_values.append(step.t)
            energies.append(step.energy)
            if steps == "geometric":
                planned = min(planned * growth, dt_max)  # the schedule goes on: retries only split a step
            else:
                planned = min(self._next_dt(step, trial, growth, rtol, atol, x_new - x_old), dt_max)
            if callback is not None and callback(FlowState(step, self, result, x_old)) is True:
                message = f"stopped by the callback at t = {self.t:g}"
                break
            if until_equilibrium and self.energy_force() <= self.gtol * self.force_scale:
                message = f"reached equilibrium at t = {self.t:g}"
                break
        force = self.energy_force()
        equilibrium = force <= self.gtol * self.force_scale
        return FlowResult(steps=accepted, t=np.array(t_values), energy=np.array(energies), converged=converged,
                          equilibrium=bool(equilibrium), force=force, force_scale=self.force_scale,
                          message=message, retried=sum(1 for s in accepted if s.retries),
                          roundoff=sum(1 for s in accepted if s.at_roundoff),
                          rejected=sum(s.rejected for s in accepted),
                          seconds=time.perf_counter() - started)

    @staticmethod
    def _next_dt(step, trial, growth, rtol, atol, change):
        """The adaptive rule's next step after an accepted ``trial``: the standard controller
        of a first-order method, ``0.9 sqrt(tolerance / error)`` times it, within
        ``[RETRY_FACTOR, growth]``."""
        if not np.isfinite(step.error):
            return trial * growth
        tolerance = rtol * float(np.max(np.abs(change))) + atol
        if step.error <= 0:
            return trial * growth
        return trial * min(growth, max(RETRY_FACTOR, 0.9 * math.sqrt(tolerance / step.error)))
