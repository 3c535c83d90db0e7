"""Nonlinear conjugate gradients with the Hager–Zhang beta (Morpho's conjugategradient).

Two safeguards make the recursion hold up on meshes, where a line minimization often ends
early (at ``steplimit``, or just short of a step that would invert an element) rather than
at a minimum along the line:

* the conjugacy of the next direction rests on the last step being an approximate line
  minimum.  It is kept only when the slope along the direction shrank,
  ``|d.g_new| <= sigma |d.g_old|`` (the strong Wolfe curvature condition, which also makes
  ``d.y > 0``, the Hager–Zhang beta's premise); otherwise the next direction is steepest
  descent.  Without this a step cut short by an element about to invert gives a tiny
  ``d.y`` and a huge beta: the direction grows by orders of magnitude, every later step is
  minute, and the run stalls while still descending;
* the first trial step of each line search is scaled to the new direction, so that it
  predicts the decrease the last step achieved, ``alpha_0 = alpha_prev (g.d)_prev / (g.d)``
  (Nocedal & Wright, eq. 3.60), instead of reusing a step length measured along a direction
  of another length.
"""

import numpy as np

from .linesearch import line_minimize
from .stepper import Stepper

__all__ = ["ConjugateGradientStepper", "hager_zhang_beta"]


def hager_zhang_beta(g_new, g_old, d, eta=0.01):
    """Hager & Zhang (2005) beta with their truncation (keeps d a descent direction)."""
    y = g_new - g_old
    dy = float(d @ y)
    if dy == 0.0:
        return 0.0
    beta = float((y - 2.0 * d * (float(y @ y) / dy)) @ g_new) / dy
    lower = -1.0 / (np.linalg.norm(d) * min(eta, np.linalg.norm(g_old)))
    return max(beta, lower)


class ConjugateGradientStepper(Stepper):
    """CG on the projected gradient; directions are projected onto the current tangent space
    and reset to steepest descent when they stop descending, when the active set changes, or
    when the last line search did not end near a minimum along its line (see the module)."""

    name = "conjugate_gradient"

    def __init__(self, engine, options=None):
        super().__init__(engine, options)
        self.direction = None
        self.alpha = None  # the last accepted step along its direction
        self.slope = None  # and that direction's slope d.g where the step started
        self._last = None

    def _first_trial(self, slope):
        if self.alpha is None:
            return self.engine.settings.stepsize
        return self.alpha * self.slope / slope

    def _search(self, point, d, slope):
        o = self.options
        return line_minimize(self.engine, point, d, self._first_trial(slope), tol=o.tol, maxiter=o.maxiter,
                             maxbracket=o.maxbracket)

    def step(self, point):
        if point.force_norm == 0.0:
            return None
        steepest = -point.projected
        d = steepest if self.direction is None else self.direction
        slope = float(d @ point.projected)
        if slope >= 0:
            d, slope = steepest, -float(point.projected @ point.projected)
        t = self._search(point, d, slope)
        if t is None and d is not steepest:
            d, slope = steepest, -float(point.projected @ point.projected)
            t = self._search(point, d, slope)
        if t is not None:
            self.alpha, self.slope = t.alpha, slope
        self._last = d
        return t

    def accepted(self, old, new):
        d = self._last
        slope_old = float(d @ old.projected)
        slope_new = float(d @ new.projected)
        if not np.array_equal(old.active, new.active) or abs(slope_new) > self.options.sigma * abs(slope_old):
            self.direction = None
            return
        beta = hager_zhang_beta(new.projected, old.projected, d, eta=self.options.eta)
        self.direction = self.engine.project_direction(-new.projected + beta * d, new)
