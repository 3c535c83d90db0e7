"""The one result type every optimizer returns, the per-iteration state, and the message table."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Iterable

import numpy as np
from numpy.typing import NDArray

from .._typing import FloatArray

if TYPE_CHECKING:  # annotations only
    from ..geometry import GeometryReport

__all__ = ["OptimizeResult", "OptimizeState", "MESSAGES"]

#: why a run stopped -> the message a user reads
MESSAGES: dict[str, str] = {
    "gtol": "converged: projected force below gtol with constraints within ctol",
    "roundoff": "stopped at round-off: no step changes the energy measurably, but the projected force is above "
                "gtol (double precision cannot resolve this gtol here: a gtol above the force reached is met)",
    "etol": "stopped: the energy changes less than etol per iteration, but the projected force is above gtol",
    "maxiter": "stopped: reached the requested number of iterations",
    "callback": "stopped by the callback",
    "stalled": "stopped: no acceptable step (every trial was rejected or increased the energy)",
    "constraints": "stopped: the constraints could not be satisfied to ctol",
    "geometry": "not converged: the solved state fails its geometric check",
}


@dataclass
class OptimizeState:
    """What a ``callback(state)`` sees after each accepted iteration.

    ``x`` is the flat vector of degrees of freedom (vertex-major positions, or field values);
    do not modify it.
    """

    method: str
    iteration: int
    x: FloatArray
    energy: float
    force_norm: float
    step: float
    active: int
    constraint_violation: float
    time: float


@dataclass
class OptimizeResult:
    """The outcome of one optimizer run (the same fields for every method).

    Attributes
    ----------
    converged : bool
        Whether the final point passed the KKT test: constraints within ``ctol`` and the
        projected force below ``gtol`` times ``force_scale`` (or ``gatol``).  An energy
        change below ``etol`` stops a run without making it converged, and so does a Newton
        step below the energy's round-off while the force is still above ``gtol``
        (``criterion == "roundoff"``, :attr:`at_roundoff`: as stationary as double precision
        can tell, not to the tolerance asked).
    criterion : str
        Which criterion stopped it: a key of :data:`MESSAGES`.
    message : str
        The sentence for ``criterion``.
    iterations : int
        Accepted iterations.
    energy : float
        Final total energy.
    history : ndarray
        Energy at the start and after every accepted iteration (``iterations + 1`` values).
    force_history : ndarray
        Norm of the projected force at the same points.
    times : ndarray
        Seconds since the start at the same points.
    constraint_violation : float
        Largest constraint residual at the end.
    force : float
        Norm of the final projected force (the KKT residual).
    force_scale : float
        What ``gtol`` is relative to: the larger of the first iterate's projected force and
        its whole gradient.
    active : int
        One-sided constraint rows active (in contact) at the end.
    min_multiplier : float
        Smallest multiplier of those rows (>= 0: every contact pushes; nan without contacts).
    violation_history, active_history : ndarray
        Constraint residual and active contacts at every recorded point.
    n_energy, n_gradient, n_hessian : int
        Evaluations of the energy, its gradient and its Hessian.
    rejected_trials : int
        Trial points rejected as invalid (an element inverted or collapsed, the energy not
        finite, the constraints not restored, a step through an obstacle); each was shortened.
    method : str
        The method that ran (``"newton->lbfgs"`` when Newton fell back).
    x : ndarray
        The final (last accepted) point as a flat vector of the unknowns.
    geometry : GeometryReport or None
        The check of the final state's surface against the obstacles the one-sided
        constraints hold (:func:`shapeopt.geometry.check_geometry`; ``None``: no obstacle, or
        the check was off).  A failed check makes the run not converged, with criterion
        ``"geometry"`` and its problems in :attr:`message`.
    """

    converged: bool
    criterion: str
    message: str
    iterations: int
    energy: float
    history: FloatArray
    force_history: FloatArray = field(repr=False, default_factory=lambda: np.zeros(0))
    times: FloatArray = field(repr=False, default_factory=lambda: np.zeros(0))
    constraint_violation: float = 0.0
    violation_history: FloatArray = field(repr=False, default_factory=lambda: np.zeros(0))
    active_history: NDArray[np.int_] = field(repr=False, default_factory=lambda: np.zeros(0, dtype=int))
    force: float = float("nan")
    force_scale: float = float("nan")
    active: int = 0
    min_multiplier: float = float("nan")
    n_energy: int = 0
    n_gradient: int = 0
    n_hessian: int = 0
    rejected_trials: int = 0
    method: str = ""
    x: FloatArray | None = field(repr=False, default=None)
    geometry: GeometryReport | None = field(repr=False, default=None)

    @classmethod
    def chain(cls, results: Iterable[OptimizeResult], method: str, judge: Iterable[OptimizeResult] | None = None) -> OptimizeResult:
        """One result for runs made one after the other (the phases of a strategy): summed
        iterations and evaluations, histories joined, times continued, the final state's
        energy, residual and point.  The outcome is that of ``judge`` (default: all runs):
        converged if each of them converged, else the criterion of the first that did not."""
        results = list(results)
        last = results[-1]
        judged = results if judge is None else list(judge)
        failed = [r for r in judged if not r.converged]
        outcome = failed[0] if failed else judged[-1]
        offsets = np.cumsum([0.0] + [r.times[-1] for r in results[:-1]])
        return cls(
            converged=not failed,
            criterion=outcome.criterion,
            message=outcome.message,
            iterations=sum(r.iterations for r in results),
            energy=last.energy,
            history=np.concatenate([results[0].history] + [r.history[1:] for r in results[1:]]),
            force_history=np.concatenate([results[0].force_history] + [r.force_history[1:] for r in results[1:]]),
            times=np.concatenate([results[0].times] + [o + r.times[1:] for o, r in zip(offsets[1:], results[1:])]),
            constraint_violation=last.constraint_violation,
            violation_history=np.concatenate([results[0].violation_history]
                                             + [r.violation_history[1:] for r in results[1:]]),
            active_history=np.concatenate([results[0].active_history] + [r.active_history[1:] for r in results[1:]]),
            force=last.force,
            force_scale=max(r.force_scale for r in results),  # where the whole solve started
            active=last.active,
            min_multiplier=last.min_multiplier,
            n_energy=sum(r.n_energy for r in results),
            n_gradient=sum(r.n_gradient for r in results),
            n_hessian=sum(r.n_hessian for r in results),
            rejected_trials=sum(r.rejected_trials for r in results),
            method=method,
            x=last.x,
            geometry=last.geometry,
        )

    @property
    def relative_force(self) -> float:
        """``force / force_scale``: what ``gtol`` bounds."""
        return self.force / self.force_scale if self.force_scale > 0 else float("inf")

    @property
    def at_roundoff(self) -> bool:
        """Whether the run stopped because no step changes the energy measurably, with the
        force still above ``gtol``: the closest to stationary the arithmetic resolves, which
        a caller may accept, but not converged."""
        return self.criterion == "roundoff"

    @property
    def success(self) -> bool:
        """Alias of :attr:`converged` (scipy's name)."""
        return self.converged

    def __str__(self) -> str:
        return (
            f"{self.method}: {self.message} after {self.iterations} iterations; energy {self.energy:.12g}, "
            f"projected force {self.force:.2e} ({self.relative_force:.1e} of its scale), "
            f"constraint residual {self.constraint_violation:.2e}, {self.active} active contacts; "
            f"evaluations: {self.n_energy} energy, "
            f"{self.n_gradient} gradient, {self.n_hessian} Hessian"
        )
