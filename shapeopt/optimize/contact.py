"""Newton with obstacles: find the contacts with a barrier, then enforce them exactly.

An active-set Newton method must guess which one-sided constraints will be at their bound.
When a body swells or moves into obstacles from far away, each full step pushes hundreds of
vertices into them at once; holding the boundary back while the interior moves inverts
elements, and the steps collapse.  So :meth:`~shapeopt.optimize.driver.Optimizer.newton`
proceeds in two phases when the problem has one-sided local constraints:

1. **Barrier.**  Every one-sided constraint ``c >= 0`` becomes a smooth energy
   (:class:`~shapeopt.functionals.barrier.Barrier`) that is zero for ``c >= gap`` and
   infinite at ``c = 0``; Newton minimizes the resulting unconstrained problem (global and
   equality constraints kept).  Every iterate is strictly feasible: a trial whose barrier
   is infinite, or whose path passes deep through an obstacle (checked at interior points
   of the step), is rejected.  The first iterate is pushed just clear of the bounds.
   If a barrier phase stalls (every step cut short by elements about to invert: the path
   led to a degenerate mesh), Newton starts again from the beginning with the active set
   alone, with a fresh budget of iterations.
2. **Active set.**  From the barrier's minimum, where the contacts sit within ``gap`` of
   their bound, the exact problem is solved with every constraint closer than ``gap``
   active: the set is now right, the remaining moves are tiny, and Newton converges fast.

The barrier's stiffness is chosen so that its force at half the gap matches the energy's
typical force on the constrained vertices at the start.
"""

import logging
import warnings

import numpy as np

from .. import constraints as _c
from ..errors import OptimizationError, ShapeOptWarning
from ..functionals.barrier import Barrier, barrier_terms
from .result import OptimizeResult

__all__ = ["newton_with_barrier"]

logger = logging.getLogger("shapeopt.optimize")

_PATH_POINTS = (0.25, 0.5, 0.75)
# A straight step that slides a contact vertex along a curved obstacle dips into it between
# its (feasible) end points; that is harmless, since only iterates count.  A step whose path
# passes deep inside (a level set below -1/2: within 0.7 radii of a sphere's centre)
# carries the vertex through the obstacle, to a state on its far side: that is rejected.
_TUNNEL_DEPTH = -0.5


def _onesided_rows(driver, x):
    rows = driver.constraint_rows(x)
    return rows, rows.onesided


def _push_clear(driver, x, margin):
    """Reproject so every one-sided row has residual >= margin (others as usual)."""
    def shifted(y):
        rows = driver.constraint_rows(y)
        rows.residual = rows.residual - margin * rows.onesided
        return rows

    rows = shifted(x)
    if not np.any(rows.onesided & (rows.residual < 0)) and _c.constraint_violation(rows) <= driver.ctol:
        return x
    x1, rows, violation, _ = _c.reproject(x, shifted, driver.target.free, driver.ctol,
                                          driver.maxconstraintsteps, warn=False)
    if violation > max(driver.ctol, 1e-8) or not np.all(np.isfinite(x1)):
        raise OptimizationError(
            f"the start violates its one-sided constraints and could not be pushed clear of them "
            f"(largest residual {violation:.3g}); start the body outside its obstacles")
    return x1


def _stiffness(driver, x, gap):
    """Barrier energy scale: its force at half the gap matches the typical force now."""
    _, g = driver.target.energy_and_gradient(x)
    rows = driver.constraint_rows(x)
    J = rows.jacobian[rows.onesided]
    if J.shape[0] == 0:
        return 1.0
    touched = np.unique(J.tocoo().col)
    force = np.abs(g[touched])
    f_typ = float(np.sqrt(np.mean(force**2))) if force.size else 0.0
    if not f_typ > 0:
        f_typ = float(np.sqrt(np.mean(g**2))) if g.size and np.any(g) else 1.0
    row_norms = np.sqrt(np.asarray(J.multiply(J).sum(axis=1)).ravel())
    c_typ = float(np.mean(row_norms)) if row_norms.size and row_norms.mean() > 0 else 1.0
    _, dB, _ = barrier_terms(np.array([0.5]))
    return f_typ * gap / (abs(float(dB[0])) * c_typ)


def _path_check(driver, records):
    """Reject a step whose straight path dips into an obstacle between its end points."""
    target = driver.target

    def check(x_old, x_new):
        for t in _PATH_POINTS:
            m = target.at(x_old + t * (x_new - x_old))
            for lc in records:
                values = lc.functional.integrand(m, lc.selection)
                sel = lc.selection if lc.selection is not None else lc.functional.default_selection(m)
                if sel is not None:
                    values = values[sel.ids(lc.functional.element_grade(m))]
                if np.any(values - lc.target < _TUNNEL_DEPTH):
                    return "the step would carry a vertex through an obstacle"
        return None

    return check


def newton_with_barrier(driver, n, callback=None, options=None):
    """The two-phase Newton for problems with one-sided local constraints (module doc)."""
    from ..problem import OptimizationProblem
    from . import ShapeOptimizer
    from .newton import NewtonStepper

    problem = driver.problem
    target = driver.target
    mesh = target.mesh
    onesided = [lc for lc in problem.local_constraints if lc.onesided]
    x0 = target.get()
    target.start(x0)
    # just clear of the bounds (the barrier is finite for any positive residual): pushing
    # vertices further in could invert thin boundary elements
    x1 = _push_clear(driver, x0, 1e-3 * max(_gaps(options.contact_gap)))
    reason = target.invalid_reason(x1, x0)
    if reason is not None:
        raise OptimizationError(
            f"pushing the start clear of its obstacles would leave the mesh invalid ({reason}); "
            "start the body outside its obstacles, or refine the mesh near them")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ShapeOptWarning)
        start_energy = target.energy(x1)
    if not np.isfinite(start_energy):
        raise OptimizationError(
            "pushing the start clear of its obstacles leaves the energy infinite (elements squeezed "
            "out of the energy's domain); start the body outside its obstacles, or refine the mesh near them")
    target.commit(x1)

    results = []
    budget = int(n)
    for gap in _gaps(options.contact_gap):
        barrier_problem = OptimizationProblem(mesh)
        barrier_problem.energies = list(problem.energies)
        barrier_problem.constraints = list(problem.constraints)
        barrier_problem.local_constraints = [lc for lc in problem.local_constraints if not lc.onesided]
        barrier_problem._fixed = list(problem._fixed)
        stiffness = _stiffness(driver, target.get(), gap)
        for lc in onesided:
            barrier_problem.add_energy(Barrier(lc.functional, gap=gap, stiffness=stiffness, target=lc.target),
                                       lc.selection)
        sub = ShapeOptimizer(barrier_problem, mesh)
        for option in ("stepsize", "steplimit", "etol", "ctol", "maxconstraintsteps", "quiet", "gtol", "activetol"):
            setattr(sub, option, getattr(driver, option))
        sub.path_check = _path_check(sub, onesided)
        sub.strict_convergence = True
        result = sub._run(lambda d: NewtonStepper(d, options), max(budget, 1), callback, method="newton")
        results.append(result)
        budget -= result.iterations
        logger.info("newton: barrier with gap %.3g %s after %d iterations (%.2f s, stiffness %.3g)",
                    gap, result.criterion, result.iterations, result.times[-1], stiffness)
        if result.criterion == "callback" or budget <= 0:
            break
        if result.criterion == "stalled":
            # the barrier's path led somewhere Newton cannot leave (a degenerate mesh, say):
            # start again from the beginning with the active set alone
            logger.info("newton: the barrier phase stalled; restarting with the active set")
            target.commit(x0)
            fallback = driver._run(lambda d: NewtonStepper(d, options), int(n), callback, method="newton")  # a fresh budget
            fallback.method = "newton (active set; the barrier stalled)"
            fallback.iterations += sum(r.iterations for r in results)
            return fallback
    gap = float(options.contact_gap)

    _snap_contacts(driver, gap)
    final = driver._run(lambda d: NewtonStepper(d, options), max(budget, 1), callback, method="newton")
    logger.info("newton: active-set phase %s after %d iterations (%.2f s)", final.criterion, final.iterations,
                final.times[-1])
    results.append(final)
    offsets = np.cumsum([0.0] + [r.times[-1] for r in results[:-1]])
    return OptimizeResult(
        converged=final.converged and all(r.converged for r in results[:-1]),
        criterion=final.criterion if all(r.converged for r in results[:-1]) else results[-2].criterion,
        message=final.message if all(r.converged for r in results[:-1]) else results[-2].message,
        iterations=sum(r.iterations for r in results),
        energy=final.energy,
        history=np.concatenate([results[0].history] + [r.history[1:] for r in results[1:]]),
        force_history=np.concatenate([results[0].force_history] + [r.force_history[1:] for r in results[1:]]),
        times=np.concatenate([results[0].times] + [o + r.times[1:] for o, r in zip(offsets[1:], results[1:])]),
        constraint_violation=final.constraint_violation,
        n_energy=sum(r.n_energy for r in results),
        n_gradient=sum(r.n_gradient for r in results),
        n_hessian=sum(r.n_hessian for r in results),
        rejected_trials=sum(r.rejected_trials for r in results),
        method="newton (barrier, then active set)",
    )


def _snap_contacts(driver, gap):
    """Move the vertices the barrier holds within ``gap`` of a bound onto it (a small move),
    so the active-set phase starts with its contacts exactly at their bounds.  Skipped if
    that would invalidate the mesh."""
    target = driver.target
    x = target.get()
    near = None

    def rows_with_contacts_as_equalities(y):
        nonlocal near
        rows = driver.constraint_rows(y)
        if near is None:
            near = rows.onesided & (rows.residual < gap)
        rows.onesided = rows.onesided & ~near
        return rows

    x1, _, violation, _ = _c.reproject(x, rows_with_contacts_as_equalities, target.free, driver.ctol,
                                       driver.maxconstraintsteps, warn=False)
    if violation <= driver.ctol and np.all(np.isfinite(x1)) and target.invalid_reason(x1, x) is None:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ShapeOptWarning)
            finite = np.isfinite(target.energy(x1))
        if finite:
            target.commit(x1)
            logger.info("newton: %d contact(s) moved onto their bounds", int(near.sum()))
            return
    logger.info("newton: the contacts could not be moved onto their bounds (%s)",
                target.invalid_reason(x1, x) or f"residual {violation:.3g}")


def _gaps(contact_gap):
    """Barrier ranges from 0.1 down to ``contact_gap`` by factors of 10: a wide barrier
    finds the contacts from afar, narrower ones bring them to the bound."""
    final = float(contact_gap)
    gaps = [final]
    while gaps[-1] * 10.0 <= 0.1 * (1 + 1e-12):
        gaps.append(gaps[-1] * 10.0)
    return gaps[::-1]
