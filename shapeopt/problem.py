"""The optimization problem: plain data that says what to minimize and what to hold.

An :class:`OptimizationProblem` collects energy terms (a functional with a selection and a
prefactor, or any :class:`~shapeopt.terms.Term`), constraints (a functional's total held at a
target, one equation or inequality per element, or any
:class:`~shapeopt.constraints.Constraint`), fixed vertices and extra
:class:`~shapeopt.dofs.Unknowns`.  It contains no algorithm: the optimizers read it.  Every
record is a small object that can be inspected and printed.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Iterable

import numpy as np
from numpy.typing import ArrayLike

from ._typing import IntArray

from .constraints import Constraint, GlobalConstraint, LocalConstraint
from .dofs import Unknowns
from .errors import ParameterError, SelectionError
from .field import Field
from .functionals.base import Functional
from .selection import Selection
from .terms import Energy, ScaledTerm, Term

if TYPE_CHECKING:
    from .mesh import Mesh

__all__ = ["Energy", "GlobalConstraint", "LocalConstraint", "OptimizationProblem"]


def _check_functional(functional, what, also=""):
    if not isinstance(functional, Functional):
        raise ParameterError(
            f"{what} needs a shapeopt Functional (e.g. so.Area()){also}, got {type(functional).__name__}; "
            "did you pass the class instead of an instance?"
        )


def _finite_number(name, value):
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a number, got {value!r}") from None
    if not np.isfinite(out):
        raise ParameterError(f"{name} must be finite, got {value!r}")
    return out


class OptimizationProblem:
    """Energies, constraints, fixed vertices and extra unknowns of an optimization.

    Parameters
    ----------
    mesh : Mesh, optional
        The mesh the problem lives on.  It is used to freeze the target of a global
        constraint at the functional's current total when :meth:`add_constraint` is called
        without a target (Morpho's rule); without a mesh the target is frozen when an
        optimizer first sees the problem.

    Attributes
    ----------
    energies : list of Term
        Summed into the objective (:class:`~shapeopt.terms.Energy` records for functionals).
    constraints : list of Constraint
        Every constraint, in the order added (global, local, or your own classes);
        :attr:`global_constraints` and :attr:`local_constraints` select by kind.
    unknowns : list of Unknowns
        Extra degrees of freedom optimized along with the optimizer's own (vertices, or a field).

    Examples
    --------
    >>> import shapeopt as so
    >>> m = so.Mesh([[0, 0], [1, 0], [0, 1]], [[0, 1, 2]])
    >>> prob = so.OptimizationProblem(m)
    >>> _ = prob.add_energy(so.Length(), prefactor=2.0)
    >>> _ = prob.add_constraint(so.Area())
    >>> round(prob.constraints[0].target, 3)
    0.5
    """

    def __init__(self, mesh: Mesh | None = None) -> None:
        self.mesh: Mesh | None = mesh
        self.energies: list[Term] = []
        self.constraints: list[Constraint] = []
        self.fields: list[Field] = []
        self.unknowns: list[Unknowns] = []
        self._fixed: list[Selection | IntArray] = []  # Selections or vertex-id arrays, resolved against the optimizer's mesh

    # -- building -----------------------------------------------------------------------
    def _check_selection(self, selection):
        if selection is not None and not isinstance(selection, Selection):
            raise SelectionError(f"selection must be a shapeopt Selection or None, got {type(selection).__name__}")
        return selection

    def add_energy(
        self, functional: Functional | Term, selection: Selection | None = None, prefactor: float = 1.0
    ) -> Term:
        """Add ``prefactor * functional`` (over ``selection``) to the energy; returns the record.

        ``functional`` may also be a :class:`~shapeopt.terms.Term` (an energy that is not a
        functional of the mesh, e.g. over extra unknowns); a selection does not apply then.
        """
        prefactor = _finite_number("prefactor", prefactor)
        if isinstance(functional, Term):
            if selection is not None:
                raise SelectionError(f"a selection applies to functionals, not to the term {functional.name}")
            record: Term = functional if prefactor == 1.0 else ScaledTerm(functional, prefactor)
        else:
            _check_functional(functional, "add_energy", " or a shapeopt Term")
            record = Energy(functional, self._check_selection(selection), prefactor)
        self.energies.append(record)
        return record

    def add_constraint(
        self, functional: Functional | Constraint, selection: Selection | None = None, target: float | None = None
    ) -> Constraint:
        """Hold the functional's total at ``target`` (default: its value now); returns the record.

        ``functional`` may also be a :class:`~shapeopt.constraints.Constraint` object, added
        as it is.
        """
        if isinstance(functional, Constraint):
            if selection is not None or target is not None:
                raise ParameterError("a Constraint object carries its own selection and target")
            if self.mesh is not None:
                functional.freeze(self.mesh)
            self.constraints.append(functional)
            return functional
        _check_functional(functional, "add_constraint", " or a shapeopt Constraint")
        selection = self._check_selection(selection)
        if target is not None:
            target = _finite_number("target", target)
        record = GlobalConstraint(functional, selection, target)
        if self.mesh is not None:
            record.freeze(self.mesh)
        self.constraints.append(record)
        return record

    def add_local_constraint(
        self, functional: Functional, selection: Selection | None = None, onesided: bool = False, target: float = 0.0
    ) -> LocalConstraint:
        """Constrain each element of the functional's grade: ``integrand == target``, or
        ``integrand >= target`` when ``onesided`` (an obstacle).  Returns the record."""
        _check_functional(functional, "add_local_constraint")
        record = LocalConstraint(
            functional, self._check_selection(selection), bool(onesided), _finite_number("target", target)
        )
        self.constraints.append(record)
        return record

    def fix(self, selection: Selection | ArrayLike) -> OptimizationProblem:
        """Vertices that never move: a Selection (its vertices) or an array of vertex ids."""
        if isinstance(selection, Selection):
            self._fixed.append(selection)
        else:
            ids = np.asarray(selection)
            if ids.dtype == bool:
                ids = np.flatnonzero(ids)
            if ids.ndim != 1 or not np.issubdtype(ids.dtype, np.integer):
                raise SelectionError("fix() takes a Selection, a boolean vertex mask or an array of vertex ids")
            self._fixed.append(ids.astype(np.int64))
        return self

    def add_field(self, field: Field) -> Field:
        """Register a field the problem's functionals depend on (for FieldOptimizer)."""
        if not isinstance(field, Field):
            raise ParameterError(f"add_field needs a shapeopt Field, got {type(field).__name__}")
        if not any(f is field for f in self.fields):
            self.fields.append(field)
        return field

    def add_unknowns(self, unknowns: Unknowns) -> Unknowns:
        """Register extra :class:`~shapeopt.dofs.Unknowns` (e.g. bead centres) that every
        optimizer of this problem moves along with its own unknowns; returns them."""
        if not isinstance(unknowns, Unknowns):
            raise ParameterError(f"add_unknowns needs shapeopt Unknowns, got {type(unknowns).__name__}")
        if not any(u is unknowns for u in self.unknowns):
            self.unknowns.append(unknowns)
        return unknowns

    def copy(
        self, energies: Iterable[Term] | None = None, constraints: Iterable[Constraint] | None = None
    ) -> OptimizationProblem:
        """A new problem with the same mesh, fixed vertices, fields and unknowns, and these
        ``energies`` and ``constraints`` (default: the same ones; the records are shared)."""
        new = OptimizationProblem(self.mesh)
        new.energies = list(self.energies if energies is None else energies)
        new.constraints = list(self.constraints if constraints is None else constraints)
        new.fields = list(self.fields)
        new.unknowns = list(self.unknowns)
        new._fixed = list(self._fixed)
        return new

    # -- reading ------------------------------------------------------------------------
    @property
    def global_constraints(self) -> tuple[GlobalConstraint, ...]:
        """The :class:`GlobalConstraint` records, in order."""
        return tuple(c for c in self.constraints if isinstance(c, GlobalConstraint))

    @property
    def local_constraints(self) -> tuple[LocalConstraint, ...]:
        """The :class:`LocalConstraint` records, in order."""
        return tuple(c for c in self.constraints if isinstance(c, LocalConstraint))

    def fixed_vertices(self, mesh: Mesh) -> IntArray:
        """Sorted ids of the fixed vertices of ``mesh``."""
        ids = [np.zeros(0, dtype=np.int64)]
        for item in self._fixed:
            if isinstance(item, Selection):
                ids.append(item.ids(0))
            else:
                if item.size and (item.min() < 0 or item.max() >= mesh.nv):
                    raise SelectionError(f"fixed vertex ids must lie in 0..{mesh.nv - 1}")
                ids.append(item)
        return np.unique(np.concatenate(ids))

    def freeze_targets(self, mesh: Mesh) -> None:
        """Give every constraint without a target the functional's current total."""
        for c in self.constraints:
            c.freeze(mesh)

    def __repr__(self) -> str:
        n_global, n_local = len(self.global_constraints), len(self.local_constraints)
        other = len(self.constraints) - n_global - n_local
        return (
            f"OptimizationProblem({len(self.energies)} energies, {n_global} constraints, "
            f"{n_local} local constraints{f', {other} other constraints' if other else ''}, "
            f"{len(self._fixed)} fixed sets{f', {len(self.unknowns)} unknowns' if self.unknowns else ''})"
        )

    def __str__(self) -> str:
        lines = [repr(self)]
        lines += ["  " + str(r) for r in self.energies + self.constraints]
        for item in self._fixed:
            n = item.count(0) if isinstance(item, Selection) else item.size
            lines.append(f"  fixed: {n} vertices")
        for u in self.unknowns:
            lines.append(f"  unknowns: {u.name} {u.shape}")
        return "\n".join(lines)
