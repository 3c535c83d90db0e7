"""Nonlinear conjugate gradients with the Hager–Zhang beta (Morpho's conjugategradient)."""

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
    and reset to steepest descent when they stop descending or the active set changes."""

    name = "conjugate_gradient"

    def __init__(self, engine, options=None):
        super().__init__(engine, options)
        self.direction = None
        self.alpha = engine.settings.stepsize

    def step(self, point):
        if point.force_norm == 0.0:
            return None
        d = -point.projected if self.direction is None else self.direction
        if float(d @ point.projected) >= 0:
            d = -point.projected
        o = self.options
        search = {"tol": o.tol, "maxiter": o.maxiter, "maxbracket": o.maxbracket}
        t = line_minimize(self.engine, point, d, self.alpha, **search)
        if t is None and self.direction is not None:
            d = -point.projected
            t = line_minimize(self.engine, point, d, self.engine.settings.stepsize, **search)
        if t is not None:
            self.alpha = max(t.alpha, 1e-12)
        self._last = d
        return t

    def accepted(self, old, new):
        if not np.array_equal(old.active, new.active):
            self.direction = None
            return
        beta = hager_zhang_beta(new.projected, old.projected, self._last, eta=self.options.eta)
        d = -new.projected + beta * self._last
        self.direction = self.engine.project_direction(d, new)
