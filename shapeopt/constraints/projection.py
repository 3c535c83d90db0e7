"""Constraint algebra on flat vectors: force projection, one-sided active sets, reprojection.

Every function here reads :class:`~shapeopt.constraints.rows.ConstraintRows` (residuals,
sparse Jacobian, one-sided flags) and knows nothing of meshes or of which constraint owns
which row.

The projection of a force uses the Gram matrix ``G = J J^T`` of *all* active rows jointly
(several global constraints at once, a vertex on two level sets), never one row at a time.
One-sided rows (``r >= 0``) take part only where they are active (at or past their bound)
and are released when their multiplier says the force pulls away from the bound.
Fixed degrees of freedom are removed from every column before anything is solved.
"""

from __future__ import annotations

import warnings
from typing import TYPE_CHECKING, Any, Callable

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numpy.typing import ArrayLike

from ..errors import ShapeOptWarning
from .._typing import BoolArray, FloatArray
from .rows import VOID

if TYPE_CHECKING:
    from .rows import ConstraintRows

__all__ = ["gram_solve", "project", "active_rows", "project_with_active_set", "reproject", "constraint_violation"]


def gram_solve(Jf: Any, b: FloatArray) -> FloatArray:
    """Solve ``(Jf Jf^T) y = b`` for the multipliers, robust to redundant rows."""
    m = Jf.shape[0]
    if m == 0:
        return np.zeros(0)
    G = (Jf @ Jf.T).tocsc()
    scale = float(np.max(np.abs(G.diagonal()))) if m else 1.0
    scale = scale if scale > 0 else 1.0
    # a tiny shift keeps the solve defined when rows are redundant (or a gradient vanishes)
    G = G + sp.identity(m, format="csc") * (1e-13 * scale)
    if m <= 64:
        return np.linalg.solve(G.toarray(), b)
    # G is symmetric positive definite: a symmetric ordering and diagonal pivots (Cholesky's
    # stability) instead of SuperLU's general ones.  A few rows that touch every vertex (a
    # mean rotation held) filled the general factors: 5,479 surface-contact rows of 60 beads
    # took 0.41 s per factorization, 0.03 s now (the same residual)
    return spla.splu(G, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                     options={"SymmetricMode": True}).solve(b)


def project(g: FloatArray, J: Any, free: BoolArray) -> tuple[FloatArray, FloatArray]:
    """Remove from ``g`` its components normal to the rows of ``J`` (free dofs only).

    Returns ``(projected, multipliers)`` with ``projected = g - J^T multipliers`` on the free
    degrees of freedom and zero on the fixed ones.
    """
    out = np.where(free, g, 0.0)
    if J.shape[0] == 0:
        return out, np.zeros(0)
    Jf = J[:, free]
    lam = gram_solve(Jf, Jf @ g[free])
    out[free] = g[free] - Jf.T @ lam
    return out, lam


def active_rows(rows: ConstraintRows, tol: float) -> BoolArray:
    """Equality rows always; one-sided rows at or past their bound (residual < tol)."""
    return ~rows.onesided | (rows.residual < tol)


def project_with_active_set(
    g: FloatArray, rows: ConstraintRows, free: BoolArray, tol: float, max_release: int = 10
) -> tuple[FloatArray, BoolArray, FloatArray]:
    """Project the gradient ``g`` onto the tangent space of the active constraints.

    One-sided rows are active where ``residual < tol``; an active one-sided row whose
    multiplier is negative (the descent direction ``-g`` would move the element away from its
    bound) is released and the projection is repeated without it.

    Returns ``(projected, active_mask, multipliers_of_active_rows)``.
    """
    active = active_rows(rows, tol)
    if rows.m == 0:  # no constraints (a free body): skip the sparse slicing a relax step would pay for
        return np.where(free, g, 0.0), active, np.zeros(0)
    for _ in range(max_release):
        J = rows.jacobian[active]
        projected, lam = project(g, J, free)
        release = rows.onesided[active] & (lam < 0)
        if not release.any():
            return projected, active, lam
        idx = np.flatnonzero(active)
        active[idx[release]] = False
    J = rows.jacobian[active]
    projected, lam = project(g, J, free)
    return projected, active, lam


def constraint_violation(rows: ConstraintRows) -> float:
    """Largest violation: ``|residual|`` of equality rows, ``max(-residual, 0)`` of one-sided rows."""
    if rows.m == 0:
        return 0.0
    viol = np.where(rows.onesided, np.maximum(-rows.residual, 0.0), np.abs(rows.residual))
    return float(np.max(viol))


#: consecutive Newton steps whose violation grows past the least one seen before a
#: reprojection gives up (:func:`reproject`)
DIVERGING = 3


def reproject(
    x: ArrayLike,
    evaluate_rows: Callable[[FloatArray], ConstraintRows],
    free: BoolArray,
    ctol: float,
    max_steps: int,
    warn: bool = True,
    hold: ArrayLike | None = None,
) -> tuple[FloatArray, ConstraintRows, float, int]:
    """Newton iterations on the constraint residuals back to the constraint set.

    Each iteration takes the minimum-norm correction ``dx = -J^T (J J^T)^-1 r`` over the
    equality rows and the one-sided rows that are violated (or were violated earlier in this
    reprojection: an element pushed back onto its bound stays held there); of the violated
    rows of one contact only its own feature's (:meth:`ConstraintRows.own_contacts`: a face
    through an obstacle, not its edges and vertices).

    Parameters
    ----------
    x : (n,) array
    evaluate_rows : callable ``x -> ConstraintRows``
    free : (n,) bool array
    ctol : float
        Target for :func:`constraint_violation`.
    max_steps : int
        Cap on the Newton iterations; a :class:`~shapeopt.ShapeOptWarning` says when the cap
        stopped it before ``ctol`` was reached, or when it stopped earlier because the
        violation grew for :data:`DIVERGING` steps in a row (it diverges: a trial step too long
        for the linearized constraints).
    hold : (m,) bool array, optional
        One-sided rows to hold at their bound as equalities (an active set's contacts).

    Returns
    -------
    x, rows, violation, steps
    """
    x = np.array(x, dtype=float)
    rows = evaluate_rows(x)
    held = np.zeros(rows.m, dtype=bool) if hold is None else np.array(hold, dtype=bool)
    steps = 0
    best, growing = np.inf, 0
    while True:
        # a held contact whose row turned void slid onto a lower feature, whose own row holds it
        held &= ~(rows.onesided & (rows.residual >= VOID))
        violation = constraint_violation(rows)
        if rows.m:
            # held one-sided rows (given, or pushed back onto their bound in this reprojection)
            # are equalities here: they count while off their bound, so a Newton step that
            # overshoots a convex bound outwards does not leave its row short of active
            violation = max(violation, float(np.max(np.abs(rows.residual[held]), initial=0.0)))
        if violation <= ctol or rows.m == 0:
            return x, rows, constraint_violation(rows), steps
        # Newton on the residuals converges fast or not at all: a violation that grows for
        # DIVERGING steps past the least one seen is a trial the caller will refuse anyway
        growing = growing + 1 if violation > best else 0
        best = min(best, violation)
        if steps >= max_steps or growing >= DIVERGING:
            break
        # a face through an obstacle has its edges and vertices through it too, only less:
        # held with it they would ask a flat face to meet a curved obstacle at several points
        held |= rows.own_contacts(rows.onesided & (rows.residual < 0))
        active = ~rows.onesided | held
        Jf = rows.jacobian[active][:, free]
        correction = Jf.T @ gram_solve(Jf, rows.residual[active])
        if not np.all(np.isfinite(correction)):
            break
        x[free] -= correction
        rows = evaluate_rows(x)
        steps += 1
    if warn:
        why = (f"after maxconstraintsteps={max_steps} Newton steps" if growing < DIVERGING else
               f"after {steps} Newton steps, the last {DIVERGING} of them growing the violation")
        warnings.warn(
            f"constraints were not satisfied to ctol={ctol:g} {why} (largest residual {violation:.3g}); raise "
            f"maxconstraintsteps, loosen ctol, or take shorter steps",
            ShapeOptWarning,
            stacklevel=3,
        )
    return x, rows, violation, steps
