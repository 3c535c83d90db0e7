"""Limited-memory BFGS on the projected gradient, with Armijo backtracking."""

from collections import deque

import numpy as np

from .linesearch import backtrack, line_minimize
from .stepper import Stepper

__all__ = ["LBFGSStepper", "two_loop"]


def two_loop(g, pairs):
    """The L-BFGS two-loop recursion: approximately ``H^-1 g`` from ``(s, y)`` pairs."""
    q = g.copy()
    alphas = []
    for s, y, rho in reversed(pairs):
        a = rho * float(s @ q)
        alphas.append(a)
        q -= a * y
    if pairs:
        s, y, _ = pairs[-1]
        q *= float(s @ y) / float(y @ y)
    for (s, y, rho), a in zip(pairs, reversed(alphas)):
        b = rho * float(y @ q)
        q += (a - b) * s
    return q


class LBFGSStepper(Stepper):
    """L-BFGS: curvature pairs from accepted steps and projected gradients; memory is cleared
    when the set of active one-sided constraints changes."""

    name = "lbfgs"

    def __init__(self, engine, options=None):
        super().__init__(engine, options)
        self.pairs = deque(maxlen=10 if options is None else options.memory)

    def step(self, point):
        if point.force_norm == 0.0:
            return None
        if self.pairs:
            d = -self.engine.project_direction(two_loop(point.projected, list(self.pairs)), point)
            if float(d @ point.projected) >= 0:
                self.pairs.clear()
        if not self.pairs:
            # no curvature yet: a line minimization along the force sets the scale
            return line_minimize(self.engine, point, -point.projected, self.engine.settings.stepsize)
        t = backtrack(self.engine, point, d, 1.0)
        if t is None:
            self.pairs.clear()
            t = line_minimize(self.engine, point, -point.projected, self.engine.settings.stepsize)
        return t

    def accepted(self, old, new):
        if not np.array_equal(old.active, new.active):
            self.pairs.clear()
            return
        s = new.x - old.x
        y = new.projected - old.projected
        sy = float(s @ y)
        if sy > 1e-12 * np.linalg.norm(s) * np.linalg.norm(y):
            self.pairs.append((s, y, 1.0 / sy))
