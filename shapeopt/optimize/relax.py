"""Fixed-step gradient descent: Morpho's ``relax`` and the paper's method."""

from abc import ABC, abstractmethod

__all__ = ["Stepper", "RelaxStepper"]


class Stepper(ABC):
    """Base of the steppers: propose the next accepted point from the current one."""

    name = "stepper"

    def __init__(self, driver, options=None):
        self.driver = driver
        self.options = options

    @abstractmethod
    def step(self, point):
        """Return a :class:`~shapeopt.optimize.driver.Trial` to accept, or None to stop."""

    def accepted(self, old, new):
        """Hook called after ``new`` is accepted (steppers with memory update it here)."""
        return None


class RelaxStepper(Stepper):
    """``x -= stepsize * projected gradient``, then reprojection; no line search.

    The energy may go up (a fixed step can overshoot), exactly as in Morpho; only a step
    that is invalid (inverts an element, non-finite energy) is halved until it is valid.
    """

    name = "relax"

    def step(self, point):
        if point.force_norm == 0.0:
            return None
        return self.driver.shortened_trial(point, -point.projected, self.driver.stepsize, with_gradient=True)
