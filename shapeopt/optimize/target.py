"""The problem seen as functions of one flat vector: the only place blocks become ``x``.

A :class:`ProblemTarget` joins an :class:`~shapeopt.problem.OptimizationProblem` to a
:class:`~shapeopt.dofs.DofLayout`.  At a point ``x`` it loads every block (the
:class:`~shapeopt.dofs.State` terms see), sums the energy terms, places their per-block
gradients and Hessian blocks in the flat vector and matrix, stacks every constraint's rows,
and judges whether a trial point may be accepted (each block's own test — inverted
elements, say — then each term's veto of the step).  The algorithms see only this flat
interface, so each can run on a mesh, a field, extra unknowns or any mix of them.
"""

import numpy as np
import scipy.sparse as sp

from ..constraints import ConstraintRows
from ..constraints.crossing import crossing_reason
from ..functionals.assemble import scatter_hessian
from ..functionals.base import psd_blocks
from ..functionals.packed import PackedHessians

__all__ = ["ProblemTarget"]


class ProblemTarget:
    """``problem`` on the unknowns of ``layout`` as functions of a flat vector.

    Attributes
    ----------
    n : int
        Number of unknowns.
    free : (n,) bool array
        The unknowns the problem lets move (fixed vertices removed).
    shape : tuple
        Shape of a gradient or force as a user sees it (``(nv, dim)`` for a mesh alone).
    n_energy, n_gradient, n_hessian : int
        Evaluations since the last :meth:`reset_counters`.
    """

    def __init__(self, problem, layout):
        self.problem = problem
        self.layout = layout
        if layout.mesh is not None:
            problem.freeze_targets(layout.mesh)
        self.n = layout.n
        self.shape = layout.shape
        self.free = layout.free(problem)
        self.reset_counters()

    def reset_counters(self):
        self.n_energy = self.n_gradient = self.n_hessian = 0

    # -- state --------------------------------------------------------------------------
    def get(self):
        """The accepted point (a copy)."""
        return self.layout.get()

    def commit(self, x):
        """Write an accepted point to the owners of the unknowns (mesh, fields, arrays)."""
        self.layout.commit(x)

    def state(self, x):
        """The :class:`~shapeopt.dofs.State` at ``x``."""
        return self.layout.load(x)

    def displacement(self, dx):
        """How far a step ``dx`` moves the unknowns (the largest vertex move, say)."""
        return self.layout.displacement(dx)

    # -- energy -------------------------------------------------------------------------
    @property
    def terms(self):
        """The energy terms that contribute: a term with a zero prefactor is never assembled
        (the energy's domain still is not checked for it: it contributes nothing)."""
        return [t for t in self.problem.energies if getattr(t, "prefactor", 1.0) != 0.0]

    def energy(self, x):
        """The problem's total energy at ``x``."""
        state = self.state(x)
        self.n_energy += 1
        return float(sum(term.value(state) for term in self.terms))

    def energy_and_gradient(self, x):
        state = self.state(x)
        self.n_energy += 1
        self.n_gradient += 1
        total = 0.0
        grad = np.zeros(self.n)
        for term in self.terms:
            value, parts = term.gradients(state, self.layout)
            total += value
            for block, g in parts:
                grad[self.layout.slice(block)] += g.ravel()
        return float(total), grad

    @property
    def has_hessian(self):
        """Whether every term has an exact Hessian and every equality constraint its
        curvature on these unknowns (what Newton needs)."""
        return not self.missing_hessians()

    def missing_hessians(self):
        """Names of the terms and equality constraints without second derivatives here."""
        missing = self.terms_without_hessian()
        missing += [getattr(c, "name", type(getattr(c, "functional", c)).__name__)
                    for c in self.constraints_without_curvature(onesided=False)]
        return sorted(set(missing))

    def terms_without_hessian(self):
        """Names of the energy terms without an exact Hessian on these unknowns."""
        return sorted({t.name for t in self.terms if not t.has_hessian(self.layout)})

    def constraints_without_curvature(self, onesided):
        """The equality (``onesided=False``) or one-sided constraints whose rows have no
        second derivatives on these unknowns (``has_curvature`` is False)."""
        return [c for c in self.problem.constraints
                if bool(c.onesided) == onesided and not c.has_curvature(self.layout)]

    def hessian(self, x, psd=False):
        """Sparse ``(n, n)`` Hessian of the energy; ``psd=True``: the terms' convex models.

        Terms whose Hessians are element blocks on the very same elements
        (:meth:`Energy.element_hessian_blocks <shapeopt.terms.Energy.element_hessian_blocks>`)
        are summed element by element first, then projected (``psd``) and scattered once."""
        state = self.state(x)
        self.n_hessian += 1
        parts = []
        groups = {}  # id(cells) -> (cells, [blocks]): the terms on the very same elements
        for term in self.terms:
            blocks = term.element_hessian_blocks(state, self.layout, psd) if hasattr(term, "element_hessian_blocks") else None
            if blocks is None:
                parts += term.hessians(state, self.layout, psd=psd)
            else:
                groups.setdefault(id(blocks[0]), (blocks[0], []))[1].append(blocks[1])
        mesh = state.mesh
        for cells, group in groups.values():
            if not all(isinstance(b, PackedHessians) for b in group):
                group = [b.full() if isinstance(b, PackedHessians) else b for b in group]
            # (a functional's blocks may be an array it keeps: summed into a new one)
            total = group[0] if len(group) == 1 else group[0] + group[1]
            for more in group[2:]:
                total += more
            if psd:
                total = psd_blocks(total)
            grade = cells.shape[1] - 1
            pattern = mesh.hessian_pattern(grade) if cells is mesh.cells(grade) else None
            H = scatter_hessian(cells, total, mesh.nv, pattern=pattern)
            parts.append(((self.layout.vertex_block, self.layout.vertex_block), H))
        return self.layout.place_hessian(parts)

    # -- constraints --------------------------------------------------------------------
    def constraint_rows(self, x):
        """Every constraint's rows at ``x``, in blocks by owner."""
        state = self.state(x)
        return ConstraintRows.stack([c.rows(state, self.layout) for c in self.problem.constraints], self.n)

    def constraint_curvature(self, x, rows, weights):
        """``sum_i weights_i Hessian(c_i)`` over the rows (``weights``: one per row, zero for
        rows that do not count), or None if a constraint with a nonzero weight has none."""
        state = self.state(x)
        H = sp.csr_matrix((self.n, self.n))
        for owner, w in _weighted_owners(rows, weights):
            Hc = owner.curvature(state, self.layout, w)
            if Hc is None:
                return None
            H = H + Hc
        return H.tocsr()

    def curvature_missing(self, x, rows, weights):
        """The constraints with a nonzero weight whose ``curvature`` gives None at ``x``: why
        :meth:`constraint_curvature` had no answer."""
        state = self.state(x)
        return [owner for owner, w in _weighted_owners(rows, weights) if owner.curvature(state, self.layout, w) is None]

    # -- safety -------------------------------------------------------------------------
    def start(self, x):
        """Remember what later points are judged against (orientations before the run)."""
        state = self.state(x)
        for block, lo, hi in zip(self.layout.blocks, self.layout.offsets[:-1], self.layout.offsets[1:]):
            block.start(x[lo:hi], state)

    def invalid_reason(self, x_new, x_old):
        """Why the point ``x_new`` may not follow ``x_old`` (None if it may): a block refuses
        it (an inverted element), a term vetoes the step (a barrier's path through an
        obstacle), or the straight step carries a boundary face across an obstacle a one-sided
        constraint holds (:mod:`shapeopt.constraints.crossing`)."""
        state = self.state(x_new)
        for block, lo, hi in zip(self.layout.blocks, self.layout.offsets[:-1], self.layout.offsets[1:]):
            reason = block.invalid_reason(state, x_old[lo:hi])
            if reason is not None:
                return reason
        step = x_new - x_old

        def path(t):
            return self.state(x_old + t * step)

        for term in self.problem.energies:
            reason = term.check_step(path)
            if reason is not None:
                return reason
        return crossing_reason(self.problem.constraints, path)


def _weighted_owners(rows, weights):
    """``(constraint, its rows' weights)`` for every constraint with a nonzero weight."""
    for owner, lo, hi in rows.owners:
        w = weights[lo:hi]
        if np.any(w != 0.0):
            yield owner, w


def describe_constraint(constraint):
    """How a message names ``constraint``: its own description where it writes one, else its
    class name."""
    own = type(constraint).__str__ is not object.__str__
    return str(constraint) if own else type(constraint).__name__
