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

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Callable

import numpy as np
from numpy.typing import ArrayLike

from ._typing import FloatArray, IntArray

from .functionals.base import Functional
from .selection import Selection

if TYPE_CHECKING:  # annotations only: the blocks and the mesh are built before the terms that read them
    import scipy.sparse as sp

    from .dofs import DofBlock, DofLayout, State, Unknowns
    from .functionals.packed import PackedHessians
    from .mesh import Mesh

__all__ = ["Term", "Energy", "ScaledTerm", "Tether"]


class Term(ABC):
    """Base of the energy terms.

    A subclass implements :meth:`value`, :meth:`gradients` and, for Newton,
    :meth:`hessians` (then :meth:`has_hessian` returns True).  It may also veto a trial step
    (:meth:`check_step`): the barrier of an obstacle refuses a step that carries a vertex
    through it.
    """

    def value(self, state: State) -> float:
        """The term's value at ``state``."""
        return self.gradients(state, state.layout)[0]

    @abstractmethod
    def gradients(self, state: State, layout: DofLayout) -> tuple[float, list[tuple[DofBlock, Any]]]:
        """``(value, [(block, gradient)])``: a gradient (shape of the block) for each block of
        ``layout`` the term depends on; blocks it does not read are left out."""

    def hessians(self, state: State, layout: DofLayout, psd: bool = False) -> list[tuple[tuple[DofBlock, DofBlock], Any]]:
        """``[((block_a, block_b), matrix)]``: sparse ``(a.size, b.size)`` blocks of the Hessian;
        an off-diagonal pair is given once.  ``psd=True`` asks for a positive semidefinite
        (convex) model where the term has one, the exact Hessian otherwise."""
        return []

    def has_hessian(self, layout: DofLayout) -> bool:
        """Whether :meth:`hessians` gives every block this term couples in ``layout``."""
        return False

    def check_step(self, path: Callable[[float], State]) -> str | None:
        """Why a trial step may not be taken (None if it may).  ``path(t)`` is the
        :class:`~shapeopt.dofs.State` at ``x_old + t (x_new - x_old)`` for ``0 <= t <= 1``."""
        return None

    @property
    def name(self) -> str:
        return type(self).__name__


class ScaledTerm(Term):
    """``prefactor * term`` (what ``add_energy(term, prefactor=...)`` makes)."""

    def __init__(self, term: Term, prefactor: float) -> None:
        self.term: Term = term
        self.prefactor: float = float(prefactor)

    def value(self, state: State) -> float:
        return self.prefactor * self.term.value(state)

    def gradients(self, state: State, layout: DofLayout) -> tuple[float, list[tuple[DofBlock, Any]]]:
        value, parts = self.term.gradients(state, layout)
        return self.prefactor * value, [(b, self.prefactor * g) for b, g in parts]

    def hessians(self, state: State, layout: DofLayout, psd: bool = False) -> list[tuple[tuple[DofBlock, DofBlock], Any]]:
        exact = psd and self.prefactor < 0  # a negative prefactor turns a convex model concave
        parts = self.term.hessians(state, layout, psd=psd and not exact)
        return [(k, self.prefactor * H) for k, H in parts]

    def has_hessian(self, layout: DofLayout) -> bool:
        return self.term.has_hessian(layout)

    def check_step(self, path: Callable[[float], State]) -> str | None:
        return self.term.check_step(path)

    @property
    def name(self) -> str:
        return self.term.name

    def __str__(self) -> str:
        return f"energy {self.prefactor:g} * {self.term}"


class Tether(Term):
    """A spring on extra unknowns: ``sum_i stiffness_i / 2 * |u_i - anchor_i|^2``.

    Holds :class:`~shapeopt.dofs.Unknowns` (bead centres, a rigid body's position) near an
    anchor with a finite stiffness instead of fixing them: the force ``-stiffness (u - anchor)``
    it exerts is the reaction the rest of the problem pushes against.

    Parameters
    ----------
    unknowns : Unknowns
        Their rows are the tethered items (``(n, dim)`` values: ``n`` points).
    stiffness : float or array_like (n,)
        Spring constant per row, > 0 (energy per length squared).
    anchor : array_like, optional
        Rest positions, the shape of the values; default the values when the tether is made.
    """

    def __init__(self, unknowns: Unknowns, stiffness: ArrayLike, anchor: ArrayLike | None = None) -> None:
        from .dofs import Unknowns  # the blocks import the terms: imported where a tether is made
        from .errors import ParameterError

        if not isinstance(unknowns, Unknowns):
            raise ParameterError(f"Tether holds shapeopt Unknowns, got {type(unknowns).__name__}")
        values = unknowns.values
        rows = values.reshape(values.shape[0], -1)
        k = np.broadcast_to(np.asarray(stiffness, dtype=float), (rows.shape[0],)).copy() \
            if np.ndim(stiffness) <= 1 and np.size(stiffness) in (1, rows.shape[0]) else None
        if k is None or not np.all(np.isfinite(k)) or np.any(k <= 0):
            raise ParameterError(f"Tether stiffness must be a number > 0 or one per row ({rows.shape[0]}), "
                                 f"got {stiffness!r}")
        a = values.copy() if anchor is None else np.array(anchor, dtype=float)
        if a.shape != values.shape or not np.all(np.isfinite(a)):
            raise ParameterError(f"Tether anchor must be finite with the unknowns' shape {values.shape}, "
                                 f"got shape {np.shape(anchor)}")  # type: ignore[arg-type]
        self.unknowns: Unknowns = unknowns
        self.stiffness: FloatArray = k
        self.anchor: FloatArray = a

    def _per_entry(self):
        return np.repeat(self.stiffness, self.anchor.size // self.stiffness.size).reshape(self.anchor.shape)

    def displacement(self, state: State) -> FloatArray:
        """``u - anchor`` at ``state``."""
        return state[self.unknowns] - self.anchor

    def forces(self, state: State) -> FloatArray:
        """The spring force on each item, ``-stiffness (u - anchor)`` (shape of the values)."""
        return -self._per_entry() * self.displacement(state)

    def value(self, state: State) -> float:
        d = self.displacement(state)
        return 0.5 * float(np.sum(self._per_entry() * d * d))

    def gradients(self, state: State, layout: DofLayout) -> tuple[float, list[tuple[DofBlock, Any]]]:
        d = self.displacement(state)
        k = self._per_entry()
        value = 0.5 * float(np.sum(k * d * d))
        return value, ([(self.unknowns, k * d)] if self.unknowns in layout else [])

    def hessians(self, state: State, layout: DofLayout, psd: bool = False) -> list[tuple[tuple[DofBlock, DofBlock], Any]]:
        if self.unknowns not in layout:
            return []
        import scipy.sparse as sp

        return [((self.unknowns, self.unknowns), sp.diags(self._per_entry().ravel(), format="csr"))]

    def has_hessian(self, layout: DofLayout) -> bool:
        return True

    def __str__(self) -> str:
        k = self.stiffness
        shown = f"{k[0]:g}" if np.all(k == k[0]) else f"{k.min():g}..{k.max():g}"
        return f"tether of {self.unknowns.name!r} (stiffness {shown})"


def _describe_selection(selection):
    return "all" if selection is None else repr(selection)


@dataclass
class Energy(Term):
    """One energy term: ``prefactor * functional.total(mesh, selection)``."""

    functional: Functional
    selection: Selection | None = None
    prefactor: float = 1.0

    # -- on a mesh (the functional's own vocabulary) ---------------------------------------
    def value_and_gradient(self, mesh: Mesh) -> tuple[float, FloatArray]:
        value, grad = self.functional.value_and_gradient(mesh, self.selection)
        return self.prefactor * value, self.prefactor * grad

    def hessian(self, mesh: Mesh, psd: bool = False) -> sp.csr_matrix:
        """The weighted Hessian; ``psd=True`` asks for the functional's convex model (a negative
        prefactor turns that model concave, so the exact Hessian is returned then)."""
        if psd and self.prefactor > 0:
            return self.prefactor * self.functional.hessian(mesh, self.selection, psd=True)
        return self.prefactor * self.functional.hessian(mesh, self.selection)

    def element_hessian_blocks(
        self, state: State, layout: DofLayout, psd: bool = False
    ) -> tuple[IntArray, FloatArray | PackedHessians] | None:
        """``(cells, prefactor * element Hessian blocks)`` of the functional's elements (for
        the exact Hessian packed, :class:`~shapeopt.functionals.packed.PackedHessians`,
        where the functional has that fast path), when
        this term's Hessian is nothing but those blocks scattered to the vertices (no
        selection, no assembly of its own, no field unknowns); None otherwise.

        :meth:`ProblemTarget.hessian <shapeopt.optimize.target.ProblemTarget.hessian>` sums
        the blocks of the terms that share a grade before one projection onto the PSD cone
        and one scatter: the convex model of the sum (a gel's mixing energy and its
        network's shear on the same tetrahedron), closer to the exact Hessian than the sum
        of the terms' own models, and half the work."""
        f = self.functional
        if (layout.vertex_block is None or self.selection is not None or self._field_blocks(layout)
                or type(f).hessian is not Functional.hessian or not f.has_hessian):
            return None
        if psd and self.prefactor < 0:
            return None  # its convex model is its exact Hessian (see hessian)
        el = f.elements(state.mesh, None)
        # (projected after the group is summed: the whole blocks)
        blocks = f.element_hessians(el) if psd else f.exact_element_hessians(el)
        return el.cells, (blocks if self.prefactor == 1.0 else self.prefactor * blocks)

    def _field_blocks(self, layout):
        blocks = (layout.field_block(f) for f in getattr(self.functional, "fields", ()))
        return [b for b in blocks if b is not None]

    # -- as a term -------------------------------------------------------------------------
    def value(self, state: State) -> float:
        return self.prefactor * self.functional.total(state.mesh, self.selection)

    def gradients(self, state: State, layout: DofLayout) -> tuple[float, list[tuple[DofBlock, Any]]]:
        mesh = state.mesh
        parts: list[tuple[DofBlock, Any]] = []
        if layout.vertex_block is not None:
            value, g = self.value_and_gradient(mesh)
            parts.append((layout.vertex_block, g))
        else:
            value = self.value(state)
        for block in self._field_blocks(layout):
            parts.append((block, self.prefactor * self.functional.field_gradient(mesh, block.field, self.selection)))
        return value, parts

    def hessians(self, state: State, layout: DofLayout, psd: bool = False) -> list[tuple[tuple[DofBlock, DofBlock], Any]]:
        mesh = state.mesh
        parts: list[tuple[tuple[DofBlock, DofBlock], Any]] = []
        if layout.vertex_block is not None:
            parts.append(((layout.vertex_block, layout.vertex_block), self.hessian(mesh, psd=psd)))
        for block in self._field_blocks(layout):
            convex = psd and self.prefactor > 0
            H = self.functional.field_hessian(mesh, block.field, self.selection, psd=convex)
            parts.append(((block, block), self.prefactor * H))
        return parts

    def has_hessian(self, layout: DofLayout) -> bool:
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
    def name(self) -> str:
        return type(self.functional).__name__

    def __str__(self) -> str:
        return f"energy {self.prefactor:g} * {self.functional!r} on {_describe_selection(self.selection)}"
