"""Plain functions of a vector through the same optimizers: scipy-style ``minimize_vector``.

The methods are steppers on flat vectors; here the vector is an
:class:`~shapeopt.dofs.Unknowns` block and the objective a :class:`FunctionTerm`, so every
registered method — and every option it takes — runs on an ordinary function such as
Rosenbrock's, with the same engine, safety and result type as on a mesh.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Callable

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike

from ..dofs import DofLayout, Unknowns
from ..errors import ParameterError
from ..terms import Term

if TYPE_CHECKING:
    from .._typing import FloatArray
    from .result import OptimizeResult, OptimizeState

__all__ = ["FunctionTerm", "minimize_vector"]


class FunctionTerm(Term):
    """``fun(x)`` of an :class:`~shapeopt.dofs.Unknowns` block, with its gradient ``jac(x)``
    and optionally its Hessian ``hess(x)`` (dense or sparse ``(n, n)``)."""

    def __init__(
        self,
        unknowns: Unknowns,
        fun: Callable[[FloatArray], float],
        jac: Callable[[FloatArray], ArrayLike],
        hess: Callable[[FloatArray], Any] | None = None,
    ) -> None:
        if not (callable(fun) and callable(jac)):
            raise ParameterError("FunctionTerm needs callables fun(x) and jac(x)")
        if hess is not None and not callable(hess):
            raise ParameterError("FunctionTerm hess must be a callable hess(x)")
        self.unknowns: Unknowns = unknowns
        self.fun, self.jac, self.hess = fun, jac, hess

    def _x(self, state):
        return state[self.unknowns].ravel()

    def value(self, state):
        return float(self.fun(self._x(state)))

    def gradients(self, state, layout):
        x = self._x(state)
        value = float(self.fun(x))
        if self.unknowns not in layout:
            return value, []
        return value, [(self.unknowns, np.asarray(self.jac(x), dtype=float).reshape(self.unknowns.shape))]

    def hessians(self, state, layout, psd=False):
        if self.hess is None or self.unknowns not in layout:
            return []
        H = self.hess(self._x(state))
        return [((self.unknowns, self.unknowns), sp.csr_matrix(H))]

    def has_hessian(self, layout):
        return self.hess is not None or self.unknowns not in layout

    @property
    def name(self):
        return getattr(self.fun, "__name__", "function")


def minimize_vector(
    fun: Callable[[FloatArray], float],
    x0: ArrayLike,
    jac: Callable[[FloatArray], ArrayLike],
    hess: Callable[[FloatArray], Any] | None = None,
    method: str = "lbfgs",
    n: int = 1000,
    callback: Callable[[OptimizeState], Any] | None = None,
    **options: Any,
) -> OptimizeResult:
    """Minimize ``fun`` over vectors from ``x0`` with a registered method; returns the
    :class:`~shapeopt.optimize.OptimizeResult` (its ``x`` is the answer).

    ``jac`` gives the gradient and ``hess`` (optional; Newton needs it) the Hessian;
    ``options`` are the method's and the shared ones, as for ``Optimizer.minimize``.  For
    constraints, build an :class:`~shapeopt.OptimizationProblem` over
    :class:`~shapeopt.dofs.Unknowns` (``docs/architecture.md`` shows how).

    Examples
    --------
    >>> import numpy as np
    >>> from scipy.optimize import rosen, rosen_der, rosen_hess
    >>> res = minimize_vector(rosen, [-1.2, 1.0], rosen_der, rosen_hess, method="newton", n=100,
    ...                       quiet=True, etol=0.0, gtol=1e-10)
    >>> bool(np.allclose(res.x, [1.0, 1.0]))
    True
    """
    from ..problem import OptimizationProblem
    from .driver import Optimizer

    unknowns = Unknowns(np.array(x0, dtype=float).ravel(), name="x")
    problem = OptimizationProblem()
    problem.add_energy(FunctionTerm(unknowns, fun, jac, hess))
    return Optimizer(problem, DofLayout([unknowns])).minimize(method, n, callback, **options)
