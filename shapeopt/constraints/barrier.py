"""The barrier energy of any one-sided constraint, built from its rows and curvature.

Newton finds contacts with barriers (:mod:`shapeopt.optimize.contact`): every one-sided
constraint stands in for itself as a smooth energy that is zero beyond ``gap`` and infinite
at the bound.  A constraint that knows its geometry writes its own (the obstacles' and the
beads' barriers check a step's path against the obstacle); every other one-sided constraint
gets this one, from the protocol alone — so a plugin's constraint (on extra unknowns, say)
works with Newton's contact strategy without writing a barrier.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Callable

import numpy as np

from ..functionals.barrier import barrier_terms
from ..terms import Term
from .crossing import crossing_reason

if TYPE_CHECKING:  # annotations only: the protocol in base.py makes its barriers here
    from ..dofs import DofBlock, DofLayout, State
    from .base import Constraint

__all__ = ["RowBarrier"]


class RowBarrier(Term):
    """``stiffness * sum_i B(r_i / gap)`` over the rows ``r_i >= 0`` of ``constraint``
    (``B`` the clamped log barrier of :mod:`shapeopt.functionals.barrier`).

    Gradient ``J^T (stiffness B'/gap)``; Hessian ``J^T diag(stiffness B''/gap^2) J`` plus
    the constraint's curvature weighted by ``stiffness B'/gap`` (its convex model drops a
    negative curvature part).  A step whose path crosses a row's ``through`` test is refused.
    """

    #: interior points of a step where the path is checked
    PATH_POINTS: tuple[float, ...] = (0.25, 0.5, 0.75)

    def __init__(self, constraint: Constraint, gap: float, stiffness: float) -> None:
        from ..errors import ParameterError

        for name, value in (("gap", gap), ("stiffness", stiffness)):
            if not (np.isfinite(value) and value > 0):
                raise ParameterError(f"RowBarrier {name} must be a finite number > 0, got {value!r}")
        self.constraint: Constraint = constraint
        self.gap: float = float(gap)
        self.stiffness: float = float(stiffness)

    def _terms(self, state, layout):
        rows = self.constraint.rows(state, layout)
        s = rows.residual / self.gap
        near = s < 1.0
        B, dB, d2B = barrier_terms(s[near])
        return rows, near, B, dB, d2B

    def value(self, state: State) -> float:
        rows, near, B, _, _ = self._terms(state, state.layout)
        return self.stiffness * float(np.sum(B))

    def gradients(self, state: State, layout: DofLayout) -> tuple[float, list[tuple[DofBlock, Any]]]:
        rows, near, B, dB, _ = self._terms(state, layout)
        weights = np.zeros(rows.m)
        with np.errstate(invalid="ignore"):
            weights[near] = self.stiffness * dB / self.gap
        g = rows.jacobian.T @ weights
        parts = [(b, g[layout.slice(b)].reshape(b.shape)) for b in layout.blocks]
        return self.stiffness * float(np.sum(B)), parts

    def hessians(self, state: State, layout: DofLayout, psd: bool = False) -> list[tuple[tuple[DofBlock, DofBlock], Any]]:
        import scipy.sparse as sp

        rows, near, _, dB, d2B = self._terms(state, layout)
        J = rows.jacobian[np.flatnonzero(near)]
        with np.errstate(invalid="ignore"):
            H = J.T @ sp.diags(self.stiffness * d2B / self.gap**2) @ J
            slope = np.zeros(rows.m)
            slope[near] = self.stiffness * dB / self.gap
        # B' < 0: the curvature enters with a negative weight; the convex model drops it
        if not psd and self.constraint.has_curvature(layout) and np.any(slope):
            C = self.constraint.curvature(state, layout, slope)
            if C is not None:
                H = H + C
        H = H.tocsr()
        parts: list[tuple[tuple[DofBlock, DofBlock], Any]] = []
        for i, a in enumerate(layout.blocks):
            for b in layout.blocks[i:]:
                M = H[layout.slice(a)][:, layout.slice(b)]
                if M.nnz:
                    parts.append(((a, b), M))
        return parts

    def has_hessian(self, layout: DofLayout) -> bool:
        return self.constraint.has_curvature(layout)

    def check_step(self, path: Callable[[float], State]) -> str | None:
        for t in self.PATH_POINTS:
            if np.any(self.constraint.through(path(t))):
                return f"the step would carry its unknowns through {self.constraint}"
        return crossing_reason([self.constraint], path)

    @property
    def name(self) -> str:
        return f"RowBarrier({type(self.constraint).__name__})"
