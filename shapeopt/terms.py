"""Energy terms: what an optimization problem sums, each reading some blocks of unknowns.

A :class:`Term` is evaluated at a :class:`~shapeopt.dofs.State` and returns its value, its
gradient *per block* of the :class:`~shapeopt.dofs.DofLayout` it depends on, and (where it
can) its Hessian blocks; the problem target places the blocks in the flat vector.  So a term
over vertex positions, a field, extra :class:`~shapeopt.dofs.Unknowns` or any mix of them is
written the same way, and one Newton method solves them all.

:class:`Energy` is the term every ``prob.add_energy(functional, selection, prefactor)``
makes: a functional (a sum over mesh elements) that reads the vertices of the mesh and the
fields it depends on.  Write a :class:`Term` subclass for energies that are not functionals
of a mesh — a tether on extra unknowns, a coupling of unknowns to vertices — and add it with
``prob.add_energy(term)``.
"""

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from .functionals.base import Functional
from .selection import Selection

__all__ = ["Term", "Energy", "ScaledTerm"]


class Term(ABC):
    """Base of the energy terms.

    A subclass implements :meth:`value`, :meth:`gradients` and, for Newton,
    :meth:`hessians` (then :meth:`has_hessian` returns True).  It may also veto a trial step
    (:meth:`check_step`): the barrier of an obstacle refuses a step that carries a vertex
    through it.
    """

    def value(self, state):
        """The term's value at ``state``."""
        return self.gradients(state, state.layout)[0]

    @abstractmethod
    def gradients(self, state, layout):
        """``(value, [(block, gradient)])``: a gradient (shape of the block) for each block of
        ``layout`` the term depends on; blocks it does not read are left out."""

    def hessians(self, state, layout, psd=False):
        """``[((block_a, block_b), matrix)]``: sparse ``(a.size, b.size)`` blocks of the Hessian;
        an off-diagonal pair is given once.  ``psd=True`` asks for a positive semidefinite
        (convex) model where the term has one, the exact Hessian otherwise."""
        return []

    def has_hessian(self, layout):
        """Whether :meth:`hessians` gives every block this term couples in ``layout``."""
        return False

    def check_step(self, path):
        """Why a trial step may not be taken (None if it may).  ``path(t)`` is the
        :class:`~shapeopt.dofs.State` at ``x_old + t (x_new - x_old)`` for ``0 <= t <= 1``."""
        return None

    @property
    def name(self):
        return type(self).__name__


class ScaledTerm(Term):
    """``prefactor * term`` (what ``add_energy(term, prefactor=...)`` makes)."""

    def __init__(self, term, prefactor):
        self.term = term
        self.prefactor = float(prefactor)

    def value(self, state):
        return self.prefactor * self.term.value(state)

    def gradients(self, state, layout):
        value, parts = self.term.gradients(state, layout)
        return self.prefactor * value, [(b, self.prefactor * g) for b, g in parts]

    def hessians(self, state, layout, psd=False):
        exact = psd and self.prefactor < 0  # a negative prefactor turns a convex model concave
        parts = self.term.hessians(state, layout, psd=psd and not exact)
        return [(k, self.prefactor * H) for k, H in parts]

    def has_hessian(self, layout):
        return self.term.has_hessian(layout)

    def check_step(self, path):
        return self.term.check_step(path)

    @property
    def name(self):
        return self.term.name

    def __str__(self):
        return f"energy {self.prefactor:g} * {self.term}"


def _describe_selection(selection):
    return "all" if selection is None else repr(selection)


@dataclass
class Energy(Term):
    """One energy term: ``prefactor * functional.total(mesh, selection)``."""

    functional: Functional
    selection: Selection | None = None
    prefactor: float = 1.0

    # -- on a mesh (the functional's own vocabulary) ---------------------------------------
    def value_and_gradient(self, mesh):
        value, grad = self.functional.value_and_gradient(mesh, self.selection)
        return self.prefactor * value, self.prefactor * grad

    def hessian(self, mesh, psd=False):
        """The weighted Hessian; ``psd=True`` asks for the functional's convex model (a negative
        prefactor turns that model concave, so the exact Hessian is returned then)."""
        if psd and self.prefactor > 0:
            return self.prefactor * self.functional.hessian(mesh, self.selection, psd=True)
        return self.prefactor * self.functional.hessian(mesh, self.selection)

    def _field_blocks(self, layout):
        blocks = (layout.field_block(f) for f in getattr(self.functional, "fields", ()))
        return [b for b in blocks if b is not None]

    # -- as a term -------------------------------------------------------------------------
    def value(self, state):
        return self.prefactor * self.functional.total(state.mesh, self.selection)

    def gradients(self, state, layout):
        mesh = state.mesh
        parts = []
        if layout.vertex_block is not None:
            value, g = self.value_and_gradient(mesh)
            parts.append((layout.vertex_block, g))
        else:
            value = self.value(state)
        for block in self._field_blocks(layout):
            parts.append((block, self.prefactor * self.functional.field_gradient(mesh, block.field, self.selection)))
        return value, parts

    def hessians(self, state, layout, psd=False):
        mesh = state.mesh
        parts = []
        if layout.vertex_block is not None:
            parts.append(((layout.vertex_block, layout.vertex_block), self.hessian(mesh, psd=psd)))
        for block in self._field_blocks(layout):
            convex = psd and self.prefactor > 0
            H = self.functional.field_hessian(mesh, block.field, self.selection, psd=convex)
            parts.append(((block, block), self.prefactor * H))
        return parts

    def has_hessian(self, layout):
        f = self.functional
        fields = self._field_blocks(layout)
        if layout.vertex_block is not None and not f.has_hessian:
            return False
        if fields and not f.has_field_hessian:
            return False
        # a functional of both vertices and a field couples them: the protocol has no mixed
        # blocks, so such a layout is solved without Hessians
        return not (fields and layout.vertex_block is not None)

    @property
    def name(self):
        return type(self.functional).__name__

    def __str__(self):
        return f"energy {self.prefactor:g} * {self.functional!r} on {_describe_selection(self.selection)}"
