"""The rows of every constraint at one point, kept in blocks by the constraint that owns them."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Iterable

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike

from .._typing import BoolArray, FloatArray

__all__ = ["ConstraintRows", "VOID"]

#: the residual of a *void* one-sided row: one that stands for no contact at this point (a
#: surface feature whose nearest point lies on its rim, where the contact is a lower
#: feature's row).  A finite length no contact comes near: never active, never within a
#: barrier's reach, never a violation, and never held at its bound (a contact that slides
#: from a face onto its edge leaves the face's row void and is held by the edge's)
VOID = 1e30


@dataclass
class ConstraintRows:
    """Residuals and Jacobian of constraint rows at one point.

    Attributes
    ----------
    residual : (m,) array
        ``value - target`` per row.
    jacobian : scipy.sparse.csr_matrix (m, n)
        d residual / d degrees of freedom.
    onesided : (m,) bool array
        Rows that are inequalities ``residual >= 0``.
    owners : list of (constraint, start, stop)
        Which constraint owns which rows (``rows.span(c)`` is its slice); empty for rows
        built by hand.
    """

    residual: FloatArray
    jacobian: sp.csr_matrix
    onesided: BoolArray
    owners: list[tuple[Any, int, int]] = field(default_factory=list)

    @property
    def m(self) -> int:
        return self.residual.shape[0]

    @staticmethod
    def empty(n: int) -> ConstraintRows:
        return ConstraintRows(np.zeros(0), sp.csr_matrix((0, n)), np.zeros(0, dtype=bool))

    @staticmethod
    def of(owner: Any, residual: ArrayLike, jacobian: Any, onesided: bool | ArrayLike = False) -> ConstraintRows:
        """The rows of one constraint ``owner``."""
        residual = np.asarray(residual, dtype=float).reshape(-1)
        flags = np.full(residual.shape[0], bool(onesided)) if np.ndim(onesided) == 0 else np.asarray(onesided, bool)
        return ConstraintRows(residual, jacobian.tocsr(), flags, [(owner, 0, residual.shape[0])])

    @staticmethod
    def stack(blocks: Iterable[ConstraintRows], n: int) -> ConstraintRows:
        """One set of rows from several (their owners' spans shifted to the new rows)."""
        blocks = [b for b in blocks if b.m]
        if not blocks:
            return ConstraintRows.empty(n)
        owners: list[tuple[Any, int, int]] = []
        start = 0
        for b in blocks:
            owners += [(owner, start + lo, start + hi) for owner, lo, hi in b.owners]
            start += b.m
        return ConstraintRows(
            np.concatenate([b.residual for b in blocks]),
            sp.vstack([b.jacobian for b in blocks], format="csr"),
            np.concatenate([b.onesided for b in blocks]),
            owners,
        )

    def span(self, owner: Any) -> slice:
        """The slice of ``owner``'s rows."""
        for o, lo, hi in self.owners:
            if o is owner:
                return slice(lo, hi)
        raise KeyError(f"{owner!r} owns no rows here")

    def own_contacts(self, near: BoolArray) -> BoolArray:
        """The rows of ``near`` (a mask over these rows: contacts near or past their bound)
        that are contacts of their own, as each owner tells (``Constraint.snappable``): on a
        whole surface a face rather than its edges and vertices, which are near or through an
        obstacle only because the face is.  What is moved onto a bound, or held there, as one
        contact."""
        mask = np.array(near, dtype=bool)
        for owner, lo, hi in self.owners:
            snappable = getattr(owner, "snappable", None)
            if snappable is not None:
                mask[lo:hi] = snappable(mask[lo:hi])
        return mask

    @property
    def dense(self) -> BoolArray:
        """Rows whose owner couples many unknowns at once (``owner.dense``: a global
        constraint); solvers keep them out of sparse factorizations."""
        mask = np.zeros(self.m, dtype=bool)
        for owner, lo, hi in self.owners:
            mask[lo:hi] = bool(getattr(owner, "dense", False))
        return mask
