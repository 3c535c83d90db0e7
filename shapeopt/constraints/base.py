"""The constraint protocol: what a constraint gives an optimizer.

A :class:`Constraint` contributes rows to the problem's constraint system at a point
(:class:`~shapeopt.dofs.State`): residuals, their Jacobian over the
:class:`~shapeopt.dofs.DofLayout`'s unknowns, and whether they are equalities
(``residual == 0``) or one-sided (``residual >= 0``).  For Newton it also gives the curvature
of its rows (the multiplier-weighted sum of their Hessians); a one-sided constraint gives the
smooth barrier energy that stands in for it while contacts are found, and says how far a
point is *through* it (so a step that carries a vertex across an obstacle is refused).

The optimizer treats every constraint through this protocol only; the rows of each are kept
in blocks by owner (:class:`~shapeopt.constraints.rows.ConstraintRows`).  A new kind of
constraint (a two-sided bound, one constraint per bead, a constraint on extra unknowns) is
one small subclass: see ``docs/architecture.md``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import TYPE_CHECKING

import numpy as np

from .._typing import BoolArray, FloatArray

from ..errors import ParameterError

if TYPE_CHECKING:  # annotations only: the layout, the terms and the problem build on constraints
    from typing import Callable

    import scipy.sparse as sp

    from ..dofs import DofLayout, State
    from ..geometry.check import Measured
    from ..mesh import Mesh
    from ..terms import Term
    from .rows import ConstraintRows

__all__ = ["Constraint"]


class Constraint(ABC):
    """Base of the constraints.

    Class attributes
    ----------------
    onesided : bool
        The rows are inequalities ``residual >= 0`` (held by an active set), else equalities.
    dense : bool
        The rows couple many unknowns at once (a global constraint's gradient touches every
        vertex): Newton adds them to its sparse matrix as an exact low-rank term instead.
    contact_distance : float or None
        How near (in its residual's units) a one-sided constraint's barrier must bring its
        contacts before its active set holds them exactly: Newton's last barrier is softened
        tenfold per phase until its contacts sit that near (None: the barrier's own minimum
        is near enough).
    """

    onesided: bool = False
    dense: bool = False
    contact_distance: float | None = None

    @abstractmethod
    def rows(self, state: State, layout: DofLayout) -> ConstraintRows:
        """The :class:`~shapeopt.constraints.rows.ConstraintRows` of this constraint at
        ``state``: residual ``(m,)``, Jacobian ``(m, layout.n)``, one-sided flags."""

    def curvature(self, state: State, layout: DofLayout, weights: FloatArray) -> sp.spmatrix | None:
        """``sum_i weights_i * Hessian(residual_i)``, sparse ``(layout.n, layout.n)``, or None
        when the constraint has no second derivatives."""
        return None

    def has_curvature(self, layout: DofLayout) -> bool:
        """Whether :meth:`curvature` gives the rows' second derivatives on ``layout``'s
        unknowns (Newton needs them for every row it holds): whether the subclass implements
        :meth:`curvature`.  A subclass whose curvature exists only on some layouts (a
        functional without a Hessian, blocks it cannot differentiate) says so here."""
        return type(self).curvature is not Constraint.curvature

    def snappable(self, near: BoolArray) -> BoolArray:
        """Which of its rows ``near`` their bound (a barrier's contacts, a mask over its rows)
        are moved onto it before the active set holds them (default: all of them: each near
        row is a contact of its own)."""
        return near

    def freeze(self, mesh: Mesh) -> None:
        """Fix any target left open (a global constraint's default: its value now)."""
        return None

    def barrier(self, gap: float, stiffness: float) -> Term:
        """A :class:`~shapeopt.terms.Term` that keeps this one-sided constraint's residuals
        positive: zero beyond ``gap`` (in the residual's units), infinite at the bound.
        Default: :class:`~shapeopt.constraints.barrier.RowBarrier`, built from :meth:`rows`
        and :meth:`curvature`; a constraint that knows its geometry may write its own."""
        if not self.onesided:
            raise ParameterError(f"{type(self).__name__} has no barrier: only one-sided constraints have one")
        from .barrier import RowBarrier  # built on this protocol: imported where it is used

        return RowBarrier(self, gap, stiffness)

    def penetration(self, state: State) -> FloatArray:
        """How far each row is past its bound (0 where it holds), in the constraint's own
        units: a length when it knows its geometry, else the residual's."""
        rows = self.rows(state, state.layout)
        return np.maximum(-rows.residual, 0.0)

    def through(self, state: State) -> BoolArray:
        """Boolean mask of the rows whose element is *through* the bound, not merely on or
        near it (a vertex carried across an obstacle).  Default: none (no geometry known)."""
        return np.zeros(self.rows(state, state.layout).m, dtype=bool)

    def step_reason(self, path: Callable[[float], State]) -> str | None:
        """Why the straight step ``path`` (``path(t)``: the state at fraction ``t``) is refused
        by this constraint's own geometry, for what :meth:`held_obstacle`'s sweep of flat
        simplices cannot follow (curved faces); None: it is not.  Default: None."""
        return None

    def held_obstacle(self, state: State) -> Measured | None:
        """The obstacle this constraint keeps the body out of at ``state``, how it holds the
        surface against it (its vertices, or the whole surface) and the boundary it holds:
        what the check after every solve measures (:func:`shapeopt.geometry.check_geometry`)
        and every step is kept from crossing.  Default: none (no geometry known)."""
        return None
