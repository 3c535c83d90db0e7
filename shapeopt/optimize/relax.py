"""Fixed-step gradient descent: Morpho's ``relax`` and the paper's method."""

from .stepper import Stepper

__all__ = ["RelaxStepper"]


class RelaxStepper(Stepper):
    """``x -= stepsize * projected gradient``, then reprojection; no line search.

    The energy may go up (a fixed step can overshoot), exactly as in Morpho; only a step
    that is invalid (inverts an element, non-finite energy) is halved until it is valid.
    """

    name = "relax"

    def step(self, point):
        if point.force_norm == 0.0:
            return None
        return self.engine.shortened_trial(point, -point.projected, self.engine.settings.stepsize, with_gradient=True)
