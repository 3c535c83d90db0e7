"""Line searches (bracket + Brent, and Armijo backtracking) and steepest descent."""

import numpy as np
from scipy.optimize import minimize_scalar

from .stepper import Stepper

__all__ = ["line_minimize", "backtrack", "LineSearchStepper"]


def line_minimize(engine, point, d, alpha0, tol=1e-3, maxiter=10, maxbracket=20, with_gradient=True):
    """Minimize the energy along ``x + alpha d`` (each trial reprojected); Morpho's scheme.

    Brackets a minimum by halving or doubling ``alpha0`` (at most ``maxbracket`` times, never
    past ``steplimit``), then refines it with Brent's method to relative tolerance ``tol`` in
    at most ``maxiter`` iterations.  Returns the best trial found if it lowers the energy,
    else None.

    An invalid trial (an element inverted, the energy infinite) ends the bracket as a wall:
    when the energy still falls up to it, the best valid trial, at least half the way to the
    wall, is returned unrefined, as a step clipped at ``steplimit`` is.  Refining towards the
    wall would spend evaluations only to leave an element on the verge of inverting, which
    blocks the next step.  Inside a bracket of valid trials an invalid one counts as an
    energy barrier.
    """
    E0 = point.energy
    barrier = E0 + abs(E0) + 1e10  # finite stand-in for "rejected", so Brent stays well defined
    alpha_max = engine.clip_step(d, np.inf)
    cache = {}

    def trial(alpha):
        if alpha not in cache:
            cache[alpha] = engine.trial(point, d, alpha, with_gradient=False)
        return cache[alpha]

    def phi(alpha):
        if alpha <= 0:
            return E0
        t = trial(alpha)
        return barrier if t is None else t.energy

    a = min(alpha0, alpha_max)
    if not np.isfinite(a) or a <= 0:
        return None
    if phi(a) >= E0:
        for _ in range(maxbracket):
            a *= 0.5
            if phi(a) < E0:
                break
        else:
            return None
        lo, hi = 0.0, 2 * a
    else:
        lo, hi = 0.0, None
        for _ in range(maxbracket):
            b = min(2 * a, alpha_max)
            if b <= a * (1 + 1e-12):
                break
            if phi(b) >= phi(a):
                hi = b
                break
            lo, a = a, b
    if hi is not None and trial(hi) is None:
        hi = None  # a wall, not a minimum, bounds the bracket
    if hi is not None:
        try:
            minimize_scalar(phi, bracket=(lo, a, hi), method="brent", tol=tol, options={"maxiter": maxiter})
        except ValueError:
            pass  # equal energies at a bracket's ends (round-off): the best trial found stands
    valid = [t for t in cache.values() if t is not None]
    best = min(valid, key=lambda t: t.energy) if valid else None
    if best is None or best.energy >= E0:
        return None
    if with_gradient:
        energy, g = engine.target.energy_and_gradient(best.x)
        best.energy, best.gradient = energy, g
    return best


def backtrack(engine, point, d, alpha0, c1=1e-4, with_gradient=True):
    """Armijo backtracking from ``alpha0`` (halving); None if no sufficient decrease."""
    slope = float(point.projected @ d)
    if not slope < 0:
        return None
    E0 = point.energy
    alpha0 = engine.clip_step(d, alpha0)
    return engine.shortened_trial(
        point, d, alpha0, with_gradient, accept=lambda t: t.energy <= E0 + c1 * t.alpha * slope
    )


class LineSearchStepper(Stepper):
    """Steepest descent along the projected force with a line minimization."""

    name = "linesearch"

    def __init__(self, engine, options=None):
        super().__init__(engine, options)
        self.alpha = engine.settings.stepsize

    def step(self, point):
        if point.force_norm == 0.0:
            return None
        o = self.options
        t = line_minimize(self.engine, point, -point.projected, self.alpha, tol=o.tol, maxiter=o.maxiter,
                          maxbracket=o.maxbracket)
        if t is not None:
            self.alpha = max(t.alpha, 1e-12)
        return t
