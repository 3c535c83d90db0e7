"""The stepper protocol: an algorithm on flat vectors, driven by an engine."""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .engine import Engine, Point, Trial

__all__ = ["Stepper"]


class Stepper(ABC):
    """Base of the steppers: propose the next accepted point from the current one.

    A stepper is made for one run as ``Stepper(engine, options)``: ``engine`` is the run's
    :class:`~shapeopt.optimize.engine.Engine` (trial points, projections, settings),
    ``options`` the method's options dataclass.  It sees flat vectors only.
    """

    name: str = "stepper"
    #: whether the force falls by orders of magnitude per step near a minimum (Newton): the
    #: engine's energy-change stop (``etol``) then waits while it does, since such a step
    #: changes the energy by about the force squared, below ``etol`` one step before ``gtol``
    fast_local_convergence: bool = False

    def __init__(self, engine: Engine, options: Any = None) -> None:
        self.engine: Engine = engine
        self.options: Any = options

    @abstractmethod
    def step(self, point: Point) -> Trial | None:
        """Return a :class:`~shapeopt.optimize.engine.Trial` to accept, or None to stop."""

    def accepted(self, old: Point, new: Point) -> None:
        """Hook called after ``new`` is accepted (steppers with memory update it here)."""
        return None
