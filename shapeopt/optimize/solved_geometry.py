"""The geometric check after a solve: every obstacle the problem's one-sided constraints hold
(:meth:`~shapeopt.constraints.Constraint.held_obstacle`) against the body's surface
(:func:`shapeopt.geometry.check_geometry`), for every problem, not only the ones an
application checks itself.  A run that "converged" into a state whose faces cut an obstacle,
or whose body swallowed one, did not converge to anything usable."""

from __future__ import annotations

from contextvars import ContextVar
from typing import TYPE_CHECKING

from ..constraints.self_contact import SelfContact
from ..geometry import check_geometry
from .result import MESSAGES

if TYPE_CHECKING:
    from ..geometry import GeometryReport
    from ..problem import OptimizationProblem
    from .result import OptimizeResult
    from .target import ProblemTarget

__all__ = ["solved_geometry", "judge_geometry", "outermost_solve"]

#: whether a solve is running in this context: the phases of a strategy are solves too, and
#: only the outermost is checked
_SOLVING: ContextVar[bool] = ContextVar("shapeopt_solving", default=False)


class outermost_solve:
    """``with outermost_solve() as outermost:`` — ``outermost`` is True unless a solve is
    already running in this context."""

    def __enter__(self) -> bool:
        self.outermost = not _SOLVING.get()
        self.token = _SOLVING.set(True)
        return self.outermost

    def __exit__(self, *exc: object) -> None:
        _SOLVING.reset(self.token)


def _self_contacts(problem):
    """The problem's self-contact terms (unwrapped from their prefactors)."""
    terms = [getattr(term, "term", term) for term in problem.energies]
    return [t for t in terms if isinstance(t, SelfContact)]


def solved_geometry(problem: OptimizationProblem, target: ProblemTarget) -> GeometryReport | None:
    """The check of the target's current state against the obstacles its constraints hold
    and, with a self-contact term, of its surface against itself (``None``: nothing to
    check, or the body is not a mesh the check measures)."""
    self_contacts = _self_contacts(problem)
    if not self_contacts and not any(c.onesided for c in problem.constraints):
        return None
    state = target.state(target.get())
    mesh = state.mesh
    if mesh is None or mesh.dim not in (2, 3) or mesh.max_grade not in (mesh.dim, mesh.dim - 1):
        return None
    held = []
    for i, constraint in enumerate(problem.constraints):
        if constraint.onesided:
            measured = constraint.held_obstacle(state)
            if measured is not None:
                measured.index, measured.source = i, f"constraint {i}"
                held.append(measured)
    if not held and not self_contacts:
        return None
    crossed = any(term.intersects(mesh.vertices) for term in self_contacts) if self_contacts else None
    return check_geometry(mesh, [], added=held, self_intersecting=crossed)


def judge_geometry(result: OptimizeResult, report: GeometryReport | None) -> OptimizeResult:
    """``result`` with ``report`` attached; not converged (criterion ``"geometry"``, the
    problems in its message) when the check failed."""
    result.geometry = report
    if report is not None and not report.ok:
        result.converged = False
        result.criterion = "geometry"
        result.message = f"{MESSAGES['geometry']}: " + "; ".join(report.problems)
    return result
