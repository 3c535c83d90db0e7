"""Continuation in the swelling ratio: a gel that swells far against its beads reaches its
equilibrium through the equilibria of gels that swell less.

From the reference ball, a gel of large ``r_sw`` pushes hundreds of boundary vertices into
the beads at once and squeezes the elements next to them: at ``r_sw = 9.9`` on the default
case, Newton's first barrier phase stalls on elements about to collapse, and its active-set
restart has not converged after 500 iterations (its whole surface held; held at its vertices
the gel closes over four beads).  Solved instead at ``r_sw = 3`` (where every case measured
converges from the reference) and then at swelling ratios growing by at most
:data:`STEP_FACTOR`, each from the one before, the same case converges at every step
(``docs/speed-accuracy.md`` has the numbers).

Each step is the same problem with a gel of a smaller ``r_sw`` (its initial polymer fraction
``phi0``); only the last one is the answer, judged and checked as any confined solve.  The
run reports every step (:class:`SwellingContinuation`: its swelling ratio, iterations,
seconds and whether it converged), in its table and in ``summary.json``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from shapeopt.errors import OptimizationError

__all__ = ["DIRECT_UP_TO", "STEP_FACTOR", "MAX_INSERTED", "SwellingPath", "ContinuationStep", "SwellingContinuation",
           "CompressedStart", "swelling_schedule", "continuation_steps", "continue_in_swelling",
           "check_start_in_domain", "max_swelling_ratio"]

#: the swelling ratio up to which the confined solve starts from the reference directly (the
#: paper's 3; direct solves also converge at 5 and 7 on the default case, not at 9.9)
DIRECT_UP_TO = 3.0
#: the largest factor between successive swelling ratios of a continuation
STEP_FACTOR = 1.5


def swelling_schedule(target, start=DIRECT_UP_TO, factor=STEP_FACTOR):
    """The swelling ratios solved before ``target``: from ``start`` on, growing by equal
    factors of at most ``factor`` (``[]`` when ``target <= start``).

    >>> [round(r, 3) for r in swelling_schedule(9.9)]
    [3.0, 4.466, 6.65]
    """
    if not target > start * (1 + 1e-12):
        return []
    n = math.ceil(math.log(target / start) / math.log(factor) - 1e-12)
    q = (target / start) ** (1.0 / n)
    return [start * q**k for k in range(n)]


@dataclass
class ContinuationStep:
    """One solve of a continuation: the gel's swelling ratio and its stage."""

    swelling_ratio: float
    stage: object  # StageResult

    def summary(self):
        st = self.stage
        return {"swelling_ratio": self.swelling_ratio, "converged": bool(st.converged), "criterion": st.criterion,
                "iterations": int(st.iterations), "seconds": float(st.seconds), "relative_force": st.relative_force}


@dataclass
class SwellingContinuation:
    """The steps solved before the answer, whose swelling ratio is ``target``
    (:func:`continue_in_swelling`)."""

    target: float
    steps: list = field(default_factory=list)

    @property
    def seconds(self):
        return sum(s.stage.seconds for s in self.steps)

    @property
    def iterations(self):
        return sum(s.stage.iterations for s in self.steps)

    def summary(self):
        """JSON-ready: every step."""
        return {"swelling_ratio": self.target, "steps": [s.summary() for s in self.steps],
                "iterations": self.iterations, "seconds": self.seconds}

    def row(self):
        """The table's line."""
        path = " -> ".join(f"{s.swelling_ratio:.3g}" + ("" if s.stage.converged else " (not converged)")
                           for s in self.steps)
        return ("continuation", f"r_sw {path} -> {self.target:.3g}, each solve from the one before "
                                f"({self.iterations} it, {self.seconds:.2f} s before the confined solve; "
                                f"continuation 'off' starts it from the reference)")


#: the most steps a continuation inserts where a step's answer is out of the next gel's domain
MAX_INSERTED = 4


@dataclass
class SwellingPath:
    """The swelling ratios a continuation solves before its answer (whose ratio is
    ``target``), and ``gel_at(ratio)`` -> ``(gel, energies)``: the gel of any swelling ratio
    on the case's reference."""

    ratios: list
    gel_at: object
    target: float


def continuation_steps(params, reference):
    """The :class:`SwellingPath` of ``params``'s continuation on ``reference`` (None when the
    confined solve starts from the reference directly: no beads, ``continuation="off"``, the
    paper's fixed-step protocol, or ``r_sw <=`` :data:`DIRECT_UP_TO`)."""
    from .model import gel_functional, network_energies

    ratios = swelling_schedule(params.swelling_ratio)
    if not params.beads or params.continuation != "auto" or params.protocol != "equilibrium" or not ratios:
        return None

    def gel_at(ratio):
        at = replace(params, swelling_ratio=float(ratio))
        gel = gel_functional(reference, at)
        return gel, network_energies(gel, at)

    return SwellingPath(ratios, gel_at, float(params.swelling_ratio))


def _compressed(gel, reference, vertices):
    """The least volume ratio ``J`` of the elements at ``vertices`` that ``gel`` cannot take
    (``phi0 / J >= 1``), or None when every element is in its domain."""
    J = reference.with_vertices(vertices).measures() / reference.measures()
    out = J <= gel.phi0
    return float(J[out].min()) if out.any() else None


def _largest_ratio_in_domain(path, low, high, J_min):
    """The largest swelling ratio in ``(low, high)`` whose gel takes an element compressed
    to ``J_min`` (its ``phi0`` below it), by bisection (``phi0`` grows with the ratio)."""
    for _ in range(40):
        mid = 0.5 * (low + high)
        if path.gel_at(mid)[0].phi0 < J_min * (1 - 1e-6):
            low = mid
        else:
            high = mid
    return low


def continue_in_swelling(case, solve):
    """Solve ``case.continuation``'s steps in turn, each from the one before (the first from
    the reference): ``solve(gel, energies, start, name)`` -> ``(mesh, StageResult)``; the
    answer's gel is ``case.gel``.  Returns ``(vertices the answer starts from,
    SwellingContinuation)``.

    A gel that swells far starts nearly dry and may hardly be compressed (its polymer
    fraction ``phi0 / J`` must stay below 1): where a step's answer compresses an element
    out of the next gel's domain, a step is inserted at the largest swelling ratio whose gel
    takes it (at most :data:`MAX_INSERTED`), and the path goes on from there.  Raises
    :class:`CompressedStart` (which says which premise failed and what to change) when that
    makes no headway."""
    path = case.continuation
    target = path.target
    done = SwellingContinuation(target)
    queue = list(path.ratios) + [target]
    ratio = queue.pop(0)
    start, inserted = None, 0
    while True:
        gel, energies = path.gel_at(ratio)
        mesh, stage = solve(gel, energies, start, f"r_sw {ratio:.4g}")
        done.steps.append(ContinuationStep(float(ratio), stage))
        start = mesh.vertices.copy()
        next_ratio = queue[0]
        next_gel = case.gel if len(queue) == 1 else path.gel_at(next_ratio)[0]
        J_min = _compressed(next_gel, case.reference, start)
        if J_min is None:
            if len(queue) == 1:
                return start, done
            ratio = queue.pop(0)
            continue
        within = _largest_ratio_in_domain(path, ratio, next_ratio, J_min)
        if inserted >= MAX_INSERTED or within <= ratio * (1 + 1e-3):
            check_start_in_domain(next_gel, case.reference, mesh, ratio, next_ratio)  # raises: says why
        ratio, inserted = within, inserted + 1


class CompressedStart(OptimizationError):
    """A continuation step's answer compresses elements out of the next gel's domain."""


def check_start_in_domain(gel, reference, mesh, ratio, next_ratio):
    """Raise :class:`CompressedStart` if ``mesh`` (the answer at ``ratio``) compresses an
    element of ``gel`` (the gel of ``next_ratio``) to ``phi >= 1``, where its energy is
    infinite: an element's polymer fraction is ``phi0 / J`` (``J``: its volume over its
    reference volume), and a gel that swells far starts nearly dry (``phi0`` near 1), so it
    may hardly be compressed anywhere.  The message says which premise failed and what to
    change."""
    phi0 = gel.phi0
    if not isinstance(phi0, float):
        return  # a field of phi0 (a gel of regions): its domain is checked by the solve itself
    J = mesh.measures() / reference.measures()
    out = np.flatnonzero(J <= phi0)
    if out.size == 0:
        return
    raise CompressedStart(
        f"the swelling continuation cannot go on from r_sw {ratio:.3g} to {next_ratio:.3g}: the gel of r_sw "
        f"{next_ratio:.3g} starts at polymer fraction phi0 = {phi0:.4f}, so no element may be compressed below "
        f"{phi0:.4f} of its reference volume (phi = phi0 / J >= 1 is outside the Flory-Huggins energy's domain), "
        f"and the answer at r_sw {ratio:.3g} compresses {out.size} element(s) down to J = {J[out].min():.4f}.  "
        f"A gel this close to dry (phi0 -> 1 as r_sw approaches its largest, "
        f"{max_swelling_ratio(gel):.3g} for these chi and phi_ref) cannot be squeezed by its confinement: lower "
        f"--swelling-ratio, or refine the mesh near the beads (--contact-mesh-size), whose smaller elements share "
        f"the compression")


def max_swelling_ratio(gel):
    """The largest free swelling ratio of ``gel``'s chi and phi_ref: that of a dry start
    (``phi0 -> 1``)."""
    from ..thermodynamics import free_swelling_phi

    return 1.0 / free_swelling_phi(gel.a, gel.b, gel.c, gel.d, gel.phiref, 1.0 - 1e-12, gel.charge_fraction, gel.salt)
