"""The optimization problem: plain data that says what to minimize and what to hold fixed.

An :class:`OptimizationProblem` collects energies (functional, selection, prefactor), global
constraints (a functional's total held at a target), local constraints (one equation or
inequality per element of the functional's grade) and fixed vertices.  It contains no
algorithm: :class:`~shapeopt.ShapeOptimizer` and :class:`~shapeopt.FieldOptimizer` read it.
Every record is a small dataclass that can be inspected and printed.
"""

from dataclasses import dataclass

import numpy as np

from .errors import ParameterError, SelectionError
from .field import Field
from .functionals.base import Functional
from .selection import Selection

__all__ = ["Energy", "GlobalConstraint", "LocalConstraint", "OptimizationProblem"]


def _describe_selection(selection):
    if selection is None:
        return "all"
    return repr(selection)


@dataclass
class Energy:
    """One energy term: ``prefactor * functional.total(mesh, selection)``."""

    functional: Functional
    selection: Selection | None = None
    prefactor: float = 1.0

    def value_and_gradient(self, mesh):
        value, grad = self.functional.value_and_gradient(mesh, self.selection)
        return self.prefactor * value, self.prefactor * grad

    def hessian(self, mesh, psd=False):
        """The weighted Hessian; ``psd=True`` asks for the functional's convex model (a negative
        prefactor turns that model concave, so the exact Hessian is returned then)."""
        if psd and self.prefactor > 0:
            return self.prefactor * self.functional.hessian(mesh, self.selection, psd=True)
        return self.prefactor * self.functional.hessian(mesh, self.selection)

    def field_value_and_gradient(self, mesh, field):
        value = self.functional.total(mesh, self.selection)
        if not any(f is field for f in getattr(self.functional, "fields", ())):
            return self.prefactor * value, np.zeros_like(field.values)
        grad = self.functional.field_gradient(mesh, field, self.selection)
        return self.prefactor * value, self.prefactor * grad

    def __str__(self):
        return f"energy {self.prefactor:g} * {self.functional!r} on {_describe_selection(self.selection)}"


@dataclass
class GlobalConstraint:
    """The functional's total over the selection stays at ``target``."""

    functional: Functional
    selection: Selection | None = None
    target: float | None = None

    def __str__(self):
        target = "its initial value" if self.target is None else f"{self.target:.12g}"
        return f"constraint {self.functional!r} on {_describe_selection(self.selection)} == {target}"


@dataclass
class LocalConstraint:
    """Each element of the functional's grade: ``integrand == target`` (``>=`` if one-sided)."""

    functional: Functional
    selection: Selection | None = None
    onesided: bool = False
    target: float = 0.0

    def __str__(self):
        op = ">=" if self.onesided else "=="
        return (
            f"local constraint {self.functional!r} on {_describe_selection(self.selection)}: "
            f"integrand {op} {self.target:g} per element"
        )


def _check_functional(functional, what):
    if not isinstance(functional, Functional):
        raise ParameterError(
            f"{what} needs a shapeopt Functional (e.g. so.Area()), got {type(functional).__name__}; "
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
    """Energies, constraints and fixed vertices of a shape (or field) optimization.

    Parameters
    ----------
    mesh : Mesh, optional
        The mesh the problem lives on.  It is used to freeze the target of a global
        constraint at the functional's current total when :meth:`add_constraint` is called
        without a target (Morpho's rule); without a mesh the target is frozen when an
        optimizer first sees the problem.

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

    def __init__(self, mesh=None):
        self.mesh = mesh
        self.energies = []
        self.constraints = []
        self.local_constraints = []
        self.fields = []
        self._fixed = []  # Selections or vertex-id arrays, resolved against the optimizer's mesh

    # -- building -----------------------------------------------------------------------
    def _check_selection(self, selection):
        if selection is not None and not isinstance(selection, Selection):
            raise SelectionError(f"selection must be a shapeopt Selection or None, got {type(selection).__name__}")
        return selection

    def add_energy(self, functional, selection=None, prefactor=1.0):
        """Add ``prefactor * functional`` (over ``selection``) to the energy; returns the record."""
        _check_functional(functional, "add_energy")
        record = Energy(functional, self._check_selection(selection), _finite_number("prefactor", prefactor))
        self.energies.append(record)
        return record

    def add_constraint(self, functional, selection=None, target=None):
        """Hold the functional's total at ``target`` (default: its value now); returns the record."""
        _check_functional(functional, "add_constraint")
        selection = self._check_selection(selection)
        if target is None and self.mesh is not None:
            target = functional.total(self.mesh, selection)
        if target is not None:
            target = _finite_number("target", target)
        record = GlobalConstraint(functional, selection, target)
        self.constraints.append(record)
        return record

    def add_local_constraint(self, functional, selection=None, onesided=False, target=0.0):
        """Constrain each element of the functional's grade: ``integrand == target``, or
        ``integrand >= target`` when ``onesided`` (an obstacle).  Returns the record."""
        _check_functional(functional, "add_local_constraint")
        record = LocalConstraint(
            functional, self._check_selection(selection), bool(onesided), _finite_number("target", target)
        )
        self.local_constraints.append(record)
        return record

    def fix(self, selection):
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

    def add_field(self, field):
        """Register a field the problem's functionals depend on (for FieldOptimizer)."""
        if not isinstance(field, Field):
            raise ParameterError(f"add_field needs a shapeopt Field, got {type(field).__name__}")
        if not any(f is field for f in self.fields):
            self.fields.append(field)
        return field

    # -- reading ------------------------------------------------------------------------
    def fixed_vertices(self, mesh):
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

    def freeze_targets(self, mesh):
        """Give every global constraint without a target the functional's current total."""
        for c in self.constraints:
            if c.target is None:
                c.target = float(c.functional.total(mesh, c.selection))

    @property
    def has_hessians(self):
        """Whether every energy and global constraint provides an exact Hessian."""
        return all(e.functional.has_hessian for e in self.energies) and all(
            c.functional.has_hessian for c in self.constraints
        )

    def __repr__(self):
        return (
            f"OptimizationProblem({len(self.energies)} energies, {len(self.constraints)} constraints, "
            f"{len(self.local_constraints)} local constraints, {len(self._fixed)} fixed sets)"
        )

    def __str__(self):
        lines = [repr(self)]
        lines += ["  " + str(r) for r in self.energies + self.constraints + self.local_constraints]
        for item in self._fixed:
            n = item.count(0) if isinstance(item, Selection) else item.size
            lines.append(f"  fixed: {n} vertices")
        return "\n".join(lines)
