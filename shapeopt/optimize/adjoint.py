"""How a quantity of a constrained minimum changes with the problem's parameters: one adjoint
solve, then a dot product per parameter.

At a minimum ``x`` of ``E(x; p)`` with active constraint rows ``r_A(x; p) = 0`` (equalities, and
one-sided rows at their bound) and multipliers ``lambda``, the first-order conditions are
``grad_x L = g - J^T lambda = 0`` and ``r_A = 0``, with ``L = E - lambda . r_A``.  Moving a
parameter ``p`` moves the minimum: differentiating both conditions,

    [ H_L  J^T ] [ dx/dp ]     [ d(grad_x L)/dp ]
    [ J    0   ] [ -dlambda/dp ] = - [ d r_A/dp       ]

with ``H_L`` the Hessian of the Lagrangian (energy Hessian less the multiplier-weighted
curvature of the rows).  For one quantity ``Q(x)`` the matrix is factored once: the adjoint
``w = K^-1 (dQ/dx, 0)`` gives ``dQ/dp = dQ/dp|_x - w . (d(grad_x L)/dp, d r_A/dp)`` for every
parameter, where the right-hand side is evaluated at the fixed ``x`` and ``lambda``.  That is
what :class:`Adjoint` does:

- a parameter that is a block of :class:`~shapeopt.dofs.Unknowns` in the problem, held fixed
  (the positions of an obstacle's parts, say), gets its derivative from the exact Hessian and
  Jacobian columns of that block (:meth:`Adjoint.block_derivative`);
- any other parameter (a material constant, an obstacle's radius) is given as the problem
  rebuilt with the parameter moved (:meth:`Adjoint.derivative`), and its right-hand side is
  the central difference of ``grad_x L`` and ``r_A`` at the fixed solution: a derivative of
  the problem's terms, not a re-solve, so it is exact to the difference's truncation
  (``O(h^2)``), with no solver tolerance in it.

It is the derivative with the active set held, which is the derivative wherever the set does
not change under the perturbation: every active one-sided row pushing (its multiplier
positive, ``Adjoint.weakest_multiplier``) and every inactive one off its bound.  Directions the
energy does not see (a free body's rigid motions) are regularized by a relative shift
``SHIFT`` of the Hessian's diagonal: the quantity and the parameters' right-hand sides of a
well-posed question do not see them either.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Callable

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ..errors import ParameterError

if TYPE_CHECKING:
    from ..dofs import DofLayout, Unknowns
    from ..problem import OptimizationProblem

__all__ = ["Adjoint", "adjoint"]

#: shift of the state block's diagonal, over its mean magnitude, that regularizes the
#: directions the energy does not see
SHIFT = 1e-10


@dataclass
class Adjoint:
    """The adjoint of one quantity at a solved point (built by :func:`adjoint`).

    Attributes
    ----------
    target : ProblemTarget
        The problem on its unknowns (a perturbed problem is evaluated on the same layout).
    x : (n,) array
        The solved point.
    quantity : float
        The quantity's value at the point.
    state : (n,) bool array
        The unknowns that move with the minimum (free, and not a parameter block).
    w : (n,) array
        The adjoint on the unknowns (zero off ``state``).
    w_rows : (m_active,) array
        The adjoint on the active rows.
    active : (m,) bool array
        The rows held (their derivative is the one with this set held).
    multipliers : (m_active,) array
    hessian : sparse (n, n)
        The Lagrangian Hessian at the point (energy Hessian less the rows' weighted curvature).
    jacobian : sparse (m_active, n)
        The active rows' Jacobian.
    residual : float
        Relative residual of the adjoint solve against the unshifted matrix.
    weakest_multiplier : float
        The smallest multiplier of an active one-sided row over the largest (nan without
        any): near zero, a row about to leave the active set, whose derivative is one-sided.
    """

    target: Any
    x: np.ndarray
    quantity: float
    state: np.ndarray
    w: np.ndarray
    w_rows: np.ndarray
    active: np.ndarray
    multipliers: np.ndarray
    hessian: sp.csr_matrix
    jacobian: sp.csr_matrix
    residual: float
    weakest_multiplier: float

    @property
    def layout(self) -> DofLayout:
        return self.target.layout

    def _lagrangian(self, target, rows=True):
        """``(grad_x L on the state, r_A)`` of ``target`` at this point with these multipliers
        (``rows=False``: the energy's gradient alone, and no residuals)."""
        _, g = target.energy_and_gradient(self.x)
        if not rows:
            return g[self.state], np.zeros(self.w_rows.shape[0])
        rows = target.constraint_rows(self.x)
        if rows.m != self.active.shape[0]:
            raise ParameterError(f"a perturbed problem has {rows.m} constraint rows where the solved one has "
                                 f"{self.active.shape[0]}: rebuild it with the same constraints, only the parameter moved")
        J = rows.jacobian[self.active]
        if J.shape[0]:
            g = g - J.T @ self.multipliers
        return g[self.state], rows.residual[self.active]

    def derivative(self, problem_at: Callable[[float], OptimizationProblem], step: float,
                   explicit: float = 0.0, rows: bool = True) -> float:
        """``dQ/dp`` for a parameter the problem is built from: ``problem_at(t)`` is the
        problem with ``p`` moved by ``t`` (the same unknowns and the same constraint rows, in
        the same order), ``step`` the difference's half-width, ``explicit`` the quantity's own
        ``dQ/dp`` at fixed unknowns.  ``rows=False`` says the parameter does not enter the
        constraints (a material constant): their rows are not evaluated, and the energy's
        gradient alone is differenced (``J^T lambda`` cancels)."""
        from .target import ProblemTarget

        plus = self._lagrangian(ProblemTarget(problem_at(step), self.layout), rows)
        minus = self._lagrangian(ProblemTarget(problem_at(-step), self.layout), rows)
        a = (plus[0] - minus[0]) / (2.0 * step)
        s = (plus[1] - minus[1]) / (2.0 * step)
        return float(explicit - (self.w[self.state] @ a + self.w_rows @ s))

    def block_derivative(self, block: Unknowns) -> np.ndarray:
        """``dQ/d block`` (the block's shape) for a parameter block of unknowns: from the
        Lagrangian Hessian's coupling and the rows' Jacobian columns on it."""
        part = self.layout.slice(block)
        coupling = self.hessian[self.state][:, part]
        out = -(coupling.T @ self.w[self.state])
        if self.jacobian.shape[0]:
            out -= self.jacobian[:, part].T @ self.w_rows
        return np.asarray(out).reshape(block.values.shape)


def _kkt_solver(K: sp.csc_matrix) -> Callable[[np.ndarray], np.ndarray]:
    """``K^-1`` of the symmetric indefinite KKT matrix: PARDISO's LDL^T where MKL is
    installed (the Newton solves' factorization: far less fill and time than LU on 3D
    meshes), else SuperLU."""
    from .pardiso import PardisoFactor, load_mkl

    if load_mkl() is not None:
        factor = PardisoFactor(K)
        if factor.ok:
            return factor.solve
    return spla.splu(K).solve


def adjoint(problem: OptimizationProblem, mesh: Any, quantity: Any, parameters: tuple = (),
            activetol: float = 1e-8) -> Adjoint:
    """The :class:`Adjoint` of ``quantity`` at the solved state of ``problem`` on ``mesh``.

    ``quantity`` is a functional of the mesh's vertices (``quantity.value_and_gradient(mesh)``,
    e.g. :class:`~shapeopt.Volume`).  ``parameters``: :class:`~shapeopt.dofs.Unknowns` of the
    problem that are parameters, not state: held where they are, their derivatives come from
    :meth:`Adjoint.block_derivative`.  The active set is the optimizer's at ``activetol``.
    """
    from ..dofs import DofLayout, VertexBlock
    from .engine import Engine, Settings
    from .target import ProblemTarget

    vertices = VertexBlock(mesh)
    layout = DofLayout([vertices] + list(problem.unknowns))
    for block in parameters:
        if block not in layout:
            raise ParameterError(f"the parameter {block!r} is not among the problem's unknowns: add it with "
                                 "problem.add_unknowns")
    target = ProblemTarget(problem, layout)
    x = target.get()
    state = target.free.copy()
    for block in parameters:
        state[layout.slice(block)] = False
    # the multipliers balance the force on the state alone: a parameter block is not in
    # equilibrium (nothing holds a fixed obstacle's parts but the user)
    target.free = state
    point = Engine(target, Settings(activetol=activetol)).evaluate(x)
    H = target.hessian(x)
    weights = point.weights()
    if np.any(weights != 0):
        Hc = target.constraint_curvature(x, point.rows, weights)
        if Hc is None:
            raise ParameterError("a constraint held at the solution has no curvature: its sensitivities need "
                                 "second derivatives of its rows")
        H = (H - Hc).tocsr()
    J = point.rows.jacobian[point.active].tocsr()
    value, grad = quantity.value_and_gradient(mesh)
    q = np.zeros(layout.n)
    q[layout.slice(vertices)] = np.asarray(grad, dtype=float).ravel()

    Hs, Js = H[state][:, state], J[:, state]
    diag = np.abs(Hs.diagonal())
    shift = SHIFT * (float(diag.mean()) if diag.size and diag.mean() > 0 else 1.0)
    m = Js.shape[0]
    K = sp.bmat([[Hs, Js.T], [Js, None]], format="csc") if m else Hs.tocsc()
    regularized = K + sp.diags(np.r_[np.full(Hs.shape[0], shift), np.zeros(m)], format="csc")
    rhs = np.r_[q[state], np.zeros(m)]
    solve = _kkt_solver(regularized)
    solution = solve(rhs)
    solution += solve(rhs - regularized @ solution)  # one step of refinement: the pivots may be perturbed
    scale = float(np.linalg.norm(rhs)) or 1.0
    residual = float(np.linalg.norm(K @ solution - rhs)) / scale
    w = np.zeros(layout.n)
    w[state] = solution[:Hs.shape[0]]
    onesided = point.rows.onesided[point.active]
    lam = point.multipliers[onesided]
    weakest = float(lam.min() / lam.max()) if lam.size and lam.max() > 0 else float("nan")
    return Adjoint(target=target, x=x, quantity=float(value), state=state, w=w, w_rows=solution[Hs.shape[0]:],
                   active=point.active, multipliers=point.multipliers, hessian=H, jacobian=J, residual=residual,
                   weakest_multiplier=weakest)
