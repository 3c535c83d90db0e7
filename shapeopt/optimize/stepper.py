"""The stepper protocol: an algorithm on flat vectors, driven by an engine."""

from abc import ABC, abstractmethod

__all__ = ["Stepper"]


class Stepper(ABC):
    """Base of the steppers: propose the next accepted point from the current one.

    A stepper is made for one run as ``Stepper(engine, options)``: ``engine`` is the run's
    :class:`~shapeopt.optimize.engine.Engine` (trial points, projections, settings),
    ``options`` the method's options dataclass.  It sees flat vectors only.
    """

    name = "stepper"

    def __init__(self, engine, options=None):
        self.engine = engine
        self.options = options

    @abstractmethod
    def step(self, point):
        """Return a :class:`~shapeopt.optimize.engine.Trial` to accept, or None to stop."""

    def accepted(self, old, new):
        """Hook called after ``new`` is accepted (steppers with memory update it here)."""
        return None
