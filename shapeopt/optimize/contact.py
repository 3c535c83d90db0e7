"""Newton with obstacles: find the contacts with a barrier, then enforce them exactly.

An active-set Newton method must guess which one-sided constraints will be at their bound.
When a body swells or moves into obstacles from far away, each full step pushes hundreds of
vertices into them at once; holding the boundary back while the interior moves inverts
elements, and the steps collapse.  So Newton on a problem with one-sided constraints runs
the :class:`BarrierContact` strategy:

1. **Barrier.**  Every one-sided constraint ``c >= 0`` gives the smooth energy that stands
   in for it (``constraint.barrier(gap, stiffness)``: zero for ``c >= gap``, infinite at
   ``c = 0``), and Newton minimizes the problem with those energies in place of the
   one-sided constraints (global and equality constraints kept), with ``gap`` = 0.1, then
   tenfold narrower down to ``contact_gap`` (0.1 by default: one phase).  Where a constraint
   asks for its contacts nearer than the last barrier leaves them (its ``contact_distance``,
   as a surface's faces do), the last barrier is then softened tenfold per phase: its range
   stays, every contact stays inside it, and each softening brings them about tenfold nearer
   in a few Newton steps (narrowing the range instead frees the contacts it leaves behind,
   and each narrower phase took three to five times as many).  Every iterate is
   strictly feasible: a trial whose barrier is infinite is rejected, and so is one whose
   straight path carries a vertex through an obstacle (each barrier term checks the path
   against its constraint's own geometry).  The first iterate is pushed just clear of the
   bounds.  If a barrier phase stalls (every step cut short by elements about to invert: the
   path led to a degenerate mesh), Newton starts again from the beginning with the active
   set alone, within the same budget of iterations.
2. **Active set.**  From the barrier's minimum, where the contacts sit within ``gap`` of
   their bound, the contacts are moved onto their bounds and the exact problem is solved
   with the active set: the set is now right, the remaining moves are tiny, and Newton
   converges fast.

Every phase is an ordinary ``minimize("newton", ...)`` run; the results are chained into one
(one iteration count, one history, and callbacks see one continuous iteration count).  The
barrier's stiffness is chosen so that its force at half the gap matches the energy's
typical force on the constrained unknowns at the start.
"""

import logging
import warnings
from dataclasses import fields, replace

import numpy as np

from .. import constraints as _c
from ..errors import OptimizationError, ShapeOptWarning
from ..functionals.barrier import barrier_terms
from .result import MESSAGES, OptimizeResult

__all__ = ["BarrierContact", "barrier_gaps"]

logger = logging.getLogger("shapeopt.optimize")


def barrier_gaps(contact_gap):
    """Barrier ranges from 0.1 down to ``contact_gap`` by factors of 10: a wide barrier
    finds the contacts from afar, narrower ones bring them to the bound."""
    final = float(contact_gap)
    gaps = [final]
    while gaps[-1] * 10.0 <= 0.1 * (1 + 1e-12):
        gaps.append(gaps[-1] * 10.0)
    return gaps[::-1]


def _continuing(callback, offset):
    """``callback`` seeing iteration numbers that continue from ``offset``."""
    if callback is None or offset == 0:
        return callback
    return lambda state: callback(replace(state, iteration=state.iteration + offset))


class BarrierContact:
    """The barrier-then-active-set strategy (module docstring) for
    :meth:`Optimizer.minimize("newton") <shapeopt.optimize.driver.Optimizer.minimize>`."""

    method = "newton (barrier, then active set)"

    def solve(self, optimizer, n, callback, settings, options):
        """Run the phases within ``n`` iterations in all; returns one :class:`OptimizeResult`."""
        problem = optimizer.problem
        target = optimizer.target
        onesided = [c for c in problem.constraints if c.onesided]
        newton = {f.name: getattr(options, f.name) for f in fields(options)}
        newton["contact"] = "active-set"  # the phases run Newton itself, not this strategy
        if newton["contact_rounds"] is None:
            newton["contact_rounds"] = self.CONTACT_ROUNDS
        x0 = target.get()
        target.start(x0)
        gaps = barrier_gaps(options.contact_gap)
        # how near the contacts must be when the active set takes over: the last barrier's
        # (about half its range), or nearer where a constraint asks (a surface's faces, each
        # of whose steps tilts it on the obstacle): the last barrier then softens tenfold per
        # phase, which brings its contacts about tenfold nearer each time
        asked = [float(c.contact_distance) for c in onesided if c.contact_distance is not None]
        contact_gap = min([gaps[-1]] + asked)
        softenings = int(np.ceil(np.log10(0.5 * gaps[-1] / contact_gap))) if contact_gap < 0.5 * gaps[-1] else 0
        if self.resumes(target, settings, x0, contact_gap, gaps[-1]):
            # a previous answer, a checkpoint, a continuation step: its contacts are found
            return optimizer.minimize("newton", n, callback, **settings_of(settings), **newton)
        # just clear of the bounds (the barrier is finite for any positive residual): pushing
        # vertices further in could invert thin boundary elements
        self._start_clear(target, settings, x0, 1e-3 * max(gaps))

        results = []
        budget = int(n)
        phases = [(gap, None) for gap in gaps] + [(gaps[-1], 10.0 ** -k) for k in range(1, softenings + 1)]
        for gap, softening in phases:
            if softening is None:
                stiffness = last = self._stiffness(target, target.get(), gap)
            else:
                stiffness = last * softening
            barrier_problem = problem.copy(constraints=[c for c in problem.constraints if not c.onesided])
            for c in onesided:
                barrier_problem.add_energy(c.barrier(gap, stiffness))
            phase = optimizer.for_problem(barrier_problem, settings)
            done = sum(r.iterations for r in results)
            result = phase.minimize("newton", max(budget, 1), _continuing(callback, done),
                                    strict_convergence=True, **newton)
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
                done = sum(r.iterations for r in results)
                restart = optimizer.minimize("newton", max(budget, 1), _continuing(callback, done),
                                             **settings_of(settings, results), **newton)
                return OptimizeResult.chain(results + [restart], "newton (active set; the barrier stalled)",
                                            judge=[restart])
        if results[-1].criterion != "callback" and budget > 0:
            self._snap_contacts(target, settings, contact_gap)
            done = sum(r.iterations for r in results)
            final = optimizer.minimize("newton", budget, _continuing(callback, done), **settings_of(settings, results),
                                       **newton)
            logger.info("newton: active-set phase %s after %d iterations (%.2f s)", final.criterion,
                        final.iterations, final.times[-1])
            results.append(final)
            # the barrier phases only find the contacts: the answer is the active-set phase's
            return OptimizeResult.chain(results, self.method, judge=[final])
        chained = OptimizeResult.chain(results, self.method)
        if chained.criterion == "callback":
            return chained
        # the budget ran out before the exact problem was solved: a barrier's minimum, however
        # converged, holds its contacts only approximately
        return replace(chained, converged=False, criterion="maxiter", message=MESSAGES["maxiter"])

    #: linear solves per step in the active-set phase: the barrier found the contacts, and
    #: predicting more by linearization only over-predicts (NewtonOptions.contact_rounds)
    CONTACT_ROUNDS = 1

    #: a start with contacts on their bounds and a projected force below this fraction of its
    #: gradient is continued by the active set (the barrier is for finding contacts from afar)
    RESUME_FORCE = 1e-3

    @classmethod
    def resumes(cls, target, settings, x, gap, widest=None):
        """Whether the start ``x`` already has its contacts (then it is committed with them on
        their bounds): with the one-sided rows on their bound (as they are, or those within a
        hundredth of ``gap`` moved onto it) active, the projected force is small against the
        gradient the contacts balance (:attr:`RESUME_FORCE`).  Up to a hundredth of
        ``widest`` (default ``gap``), tenfold wider reaches are tried in turn: an answer
        nudged off its contacts (a perturbed restart, a neighbouring case) has them a nudge
        off their bounds, and moving rows that do not touch onto theirs unbalances it."""
        from .engine import Engine

        def has_contacts(y):
            point = Engine(target, settings).evaluate(y)
            gradient = float(np.linalg.norm(point.gradient[target.free]))
            return point.n_active_onesided > 0 and point.force_norm <= cls.RESUME_FORCE * gradient

        if has_contacts(x):
            return True
        rows = target.constraint_rows(x)
        reach = 0.01 * float(gap)
        widest = 0.01 * float(gap if widest is None else widest)
        tried = 0
        while reach <= widest * (1 + 1e-12):
            near = int(np.count_nonzero(rows.onesided & (rows.residual < reach)))
            if near > tried:  # a wider reach that nears no new row would move the same ones
                tried = near
                x1 = cls._contacts_on_bounds(target, settings, x, reach)
                if x1 is not None and has_contacts(x1):
                    target.commit(x1)
                    return True
            reach *= 10.0
        return False

    # -- the steps between the phases -----------------------------------------------------
    #: how much closer to its bounds than the first try a start is pushed clear, in turn, when
    #: the push leaves the mesh or the energy invalid (a start whose elements at the contacts
    #: are squeezed close to the energy's domain: a previous answer of a gel that swelled less)
    CLEAR_FRACTIONS = (1.0, 1e-2, 1e-4)

    @classmethod
    def _start_clear(cls, target, settings, x0, margin):
        """Push the start clear of its bounds (:meth:`_push_clear`) by ``margin``, or by a
        smaller fraction of it (:data:`CLEAR_FRACTIONS`) where that leaves the mesh or the
        energy invalid: the barrier is finite for any positive residual.  The last failure
        is raised."""
        *first, last = cls.CLEAR_FRACTIONS
        for fraction in first:
            try:
                return cls._push_clear(target, settings, x0, fraction * margin)
            except OptimizationError as error:
                logger.info("newton: pushing the start %.3g clear of its bounds failed (%s); closer", fraction * margin,
                            error)
        return cls._push_clear(target, settings, x0, last * margin)

    @staticmethod
    def _push_clear(target, settings, x0, margin):
        """Reproject the start so every one-sided row has residual >= ``margin`` (others as
        usual), check that the mesh and the energy survive it, and commit it."""
        def shifted(y):
            rows = target.constraint_rows(y)
            rows.residual = rows.residual - margin * rows.onesided
            return rows

        rows = shifted(x0)
        x1 = x0
        if np.any(rows.onesided & (rows.residual < 0)) or _c.constraint_violation(rows) > settings.ctol:
            x1, rows, violation, _ = _c.reproject(x0, shifted, target.free, settings.ctol,
                                                  settings.maxconstraintsteps, warn=False)
            if violation > max(settings.ctol, 1e-8) or not np.all(np.isfinite(x1)):
                raise OptimizationError(
                    f"the start violates its one-sided constraints and could not be pushed clear of them "
                    f"(largest residual {violation:.3g}); start the body outside its obstacles")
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

    @staticmethod
    def _stiffness(target, x, gap):
        """Barrier energy scale: its force at half the gap matches the typical force now."""
        _, g = target.energy_and_gradient(x)
        rows = target.constraint_rows(x)
        onesided = rows.onesided
        # the rows the barriers will meet: within ten gaps of their bound (all if none is)
        near = onesided & (rows.residual < 10.0 * gap)
        J = rows.jacobian[near if near.any() else onesided]
        if J.shape[0] == 0:
            return 1.0
        touched = np.unique(J.tocoo().col)
        f_typ = _typical_force(target.layout, g, touched)
        if not f_typ > 0:
            f_typ = float(np.sqrt(np.mean(g**2))) if g.size and np.any(g) else 1.0
        row_norms = np.sqrt(np.asarray(J.multiply(J).sum(axis=1)).ravel())
        c_typ = float(np.mean(row_norms)) if row_norms.size and row_norms.mean() > 0 else 1.0
        _, dB, _ = barrier_terms(np.array([0.5]))
        return f_typ * gap / (abs(float(dB[0])) * c_typ)

    @staticmethod
    def _contacts_on_bounds(target, settings, x, gap):
        """``x`` with the one-sided rows within ``gap`` of their bound moved onto it (a small
        move), or None if that fails or would leave the mesh invalid or the energy infinite."""
        near = None

        def rows_with_contacts_as_equalities(y):
            nonlocal near
            rows = target.constraint_rows(y)
            if near is None:
                near = rows.own_contacts(rows.onesided & (rows.residual < gap))
            rows.onesided = rows.onesided & ~near
            return rows

        x1, _, violation, _ = _c.reproject(x, rows_with_contacts_as_equalities, target.free, settings.ctol,
                                           settings.maxconstraintsteps, warn=False)
        if not (violation <= settings.ctol and np.all(np.isfinite(x1))):
            logger.info("newton: the contacts could not be moved onto their bounds (residual %.3g)", violation)
            return None
        reason = target.invalid_reason(x1, x)
        if reason is not None:
            logger.info("newton: the contacts could not be moved onto their bounds (%s)", reason)
            return None
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ShapeOptWarning)
            if not np.isfinite(target.energy(x1)):
                return None
        logger.info("newton: %d contact(s) moved onto their bounds", int(near.sum()))
        return x1

    @classmethod
    def _snap_contacts(cls, target, settings, gap):
        """Move the unknowns the barrier holds within ``gap`` of a bound onto it, so the
        active-set phase starts with its contacts exactly at their bounds (skipped if that
        fails)."""
        x1 = cls._contacts_on_bounds(target, settings, target.get(), gap)
        if x1 is not None:
            target.commit(x1)


#: a block of unknowns whose RMS force is an order of magnitude below the largest block's does
#: not set the barrier's stiffness (:func:`_typical_force`): it is not yet pushing on anything
IDLE_FORCE = 0.1


def _typical_force(layout, g, touched):
    """RMS of the force on the ``touched`` unknowns; with several blocks of unknowns (a gel
    and the beads it presses on, say) the least of the blocks' RMS, so the stiff block's
    large forces do not set a barrier the soft one cannot push into.  A block whose force is
    below :data:`IDLE_FORCE` of the largest pushes on nothing yet (tethered beads at rest,
    which move only as the gel reaches them): a barrier as weak as its force would hold
    nothing back, and Newton's steps would run into the obstacles until the line search cuts
    them short, iteration after iteration."""
    if len(layout.blocks) == 1:
        force = np.abs(g[touched])
        return float(np.sqrt(np.mean(force**2))) if force.size else 0.0
    typical = []
    for block in layout.blocks:
        part = layout.slice(block)
        force = g[touched[(touched >= part.start) & (touched < part.stop)]]
        if force.size:
            typical.append(float(np.sqrt(np.mean(force**2))))
    if not typical:
        return 0.0
    return min(t for t in typical if t >= IDLE_FORCE * max(typical))  # a block at rest (0) is idle too


def settings_of(settings, results=()):
    """The shared options as keyword arguments (to run another phase with the same ones),
    judged against the force scale of the phases ``results`` before it (the solve's start)."""
    options = {f.name: getattr(settings, f.name) for f in fields(settings)}
    options["force_scale"] = max([settings.force_scale] + [r.force_scale for r in results])
    return options
