"""``ScalarPotential``: a function of position at every vertex, as an energy or as a
level-set constraint; its zero set's geometry comes from
:class:`shapeopt.geometry.LevelSetGeometry` (a closest-point projection)."""

from __future__ import annotations

import warnings
from typing import TYPE_CHECKING, Any, Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from shapeopt import symbolic
from shapeopt.errors import FunctionalError, ParameterError, ShapeOptWarning
from shapeopt.functionals.base import Functional
from shapeopt.geometry import LevelSetGeometry
from shapeopt.geometry.obstacle import as_points

from .callables import (
    NumericPoint,
    as_points_function,
    broadcast_values,
    is_number,
    matrix_components,
    quiet,
    vector_components,
)

if TYPE_CHECKING:
    from shapeopt.constraints import Constraint
    from shapeopt.selection import Selection

__all__ = ["ScalarPotential"]


def _check_potential(potential):
    """Refuse what is not a function of position, as Morpho does, saying what to pass."""
    if is_number(potential):
        raise ParameterError(
            f"ScalarPotential({potential!r}): the potential must be a function of position; pass a callable "
            f"f(x, y, z) or a sympy expression in x, y, z. For a constant energy c at every vertex pass "
            f"lambda x, y, z: c (it has no gradient and does not move the optimum)"
        )
    if callable(potential) or symbolic.is_expression(potential) or isinstance(potential, str):
        return
    raise ParameterError(
        f"ScalarPotential needs a callable f(x, y, z) or a sympy expression in x, y, z, got {potential!r}"
    )


class ScalarPotential(LevelSetGeometry, Functional):
    """``f(x)`` at every vertex (grade 0): an energy, or a level-set constraint ``f = 0`` /
    ``f >= 0``.

    As an obstacle (a one-sided constraint keeps the gel where ``f >= 0``) it knows the
    geometry of its zero set (:class:`shapeopt.geometry.LevelSetGeometry`): signed distances
    and closest points by a converged closest-point projection, so the checks and constraints
    that ask for lengths get them from any level set.

    Parameters
    ----------
    potential : callable or sympy expression
        A vectorized callable ``f(x, y, z)`` (``f(x, y)`` in 2D) taking one array per
        coordinate; or a callable of exactly one argument ``f(points)`` taking the ``(n, dim)``
        points (so 1D potentials get ``(n, 1)``); or a sympy expression (or string) in the
        symbols ``x, y, z``.  A number (``ScalarPotential(0.4)``, or an expression without
        symbols) is refused with a :class:`~shapeopt.ParameterError`, as Morpho refuses a
        non-callable: a constant is spelled ``lambda x, y, z: 0.4``.
    gradient : callable or sequence, optional
        Called like the potential, returning the ``dim`` components (a list of arrays, or an
        array ``(n, dim)``); or a sequence of sympy expressions.  Default: exact (sympy, or a traced
        callable), else central differences with a warning.
    hessian : callable, optional
        ``hess(x, y, z)`` returning ``(n, dim, dim)``.  Default: exact when the potential is
        symbolic or traceable, else central differences (a warning says so).
    convex : bool
        The region ``{f < 0}`` is convex (a sphere's, an ellipsoid's inside; the caller knows
        it, nothing checks it).  A face's least distance to a convex region is a convex
        minimization, so it is certified from below: steps are searched face by face against
        it, and a face's minimization restarts from its last answer.  Default: not known to
        be convex (a subclass's own value), so its distances are converged projections only
        (the step filter says so once).

    Notes
    -----
    A callable potential given with a callable ``gradient`` and ``hessian`` is used exactly
    as given: nothing is traced or compiled (sympy is not even imported), and its
    floating-point warnings are not silenced.  This is how the obstacles of
    :mod:`shapeopt_hydrogel.obstacles` pass their analytic level sets, and the fast path for
    any potential whose derivatives are known.

    Examples
    --------
    ``ScalarPotential(lambda x, y, z: x**2 + y**2 + z**2 - 1)`` is traced by sympy (exact
    derivatives), as is ``ScalarPotential(lambda p: (p**2).sum(axis=1) - 1)``; ``ScalarPotential(lambda x, y, z: np.sin(x))`` is not (numpy ufuncs do not
    accept symbols) and falls back to central differences unless given ``gradient=``.
    """

    grade = 0

    def __init__(self, potential: Any, gradient: Any = None, hessian: Callable[..., ArrayLike] | None = None,
                 convex: bool | None = None) -> None:
        super().__init__()
        if convex is not None:  # None: the class's own (a subclass of a convex shape knows)
            if not isinstance(convex, (bool, np.bool_)):
                raise ParameterError(f"ScalarPotential convex must be True or False, got {convex!r}")
            self.convex = bool(convex)
        _check_potential(potential)
        if gradient is not None and not (callable(gradient) or isinstance(gradient, (list, tuple))
                                         or symbolic.is_expression(gradient)):
            raise ParameterError(f"ScalarPotential gradient must be a callable or a sequence of expressions, got {gradient!r}")
        if hessian is not None and not callable(hessian):
            raise ParameterError(f"ScalarPotential hessian must be a callable, got {hessian!r}")
        self.potential = potential
        self._user_gradient = gradient
        self._user_hessian = hessian
        self._compiled: dict[int, Any] = {}  # dim -> dict of point functions

    # -- compilation, once per dimension ------------------------------------------------
    def _functions(self, dim):
        try:
            return self._compiled[dim]
        except KeyError:
            funcs = self._compiled[dim] = self._compile(dim)
            return funcs

    def _compile(self, dim):
        pot = self.potential
        user_grad = self._user_gradient
        expr = None
        given = False
        if callable(pot) and not symbolic.is_expression(pot):
            value = as_points_function(pot)
            value_fn = lambda P: broadcast_values(value(P), P.shape[0], "potential")  # noqa: E731
            # with both derivatives at hand a trace could only supply what is already given
            given = (callable(user_grad) and not symbolic.is_expression(user_grad)
                     and self._user_hessian is not None)
            if not given:
                expr = symbolic.trace(value, dim)
        else:
            expr = symbolic.as_expression(pot)
        exact = symbolic.SymbolicFunction(expr, dim) if expr is not None else None
        if exact is not None and not callable(pot):
            value_fn = exact.value
        kind = "given" if given else "symbolic" if exact is not None else "numeric"
        funcs = {"value": value_fn, "exact": given or exact is not None, "kind": kind}
        if given:
            g = as_points_function(user_grad)
            h = as_points_function(self._user_hessian)
            funcs["gradient"] = lambda P: vector_components(g(P), P.shape[0], dim, "gradient")
            funcs["hessian"] = lambda P: matrix_components(h(P), P.shape[0], dim)
            return funcs
        numeric = NumericPoint(value_fn)

        if user_grad is not None:
            if callable(user_grad) and not symbolic.is_expression(user_grad):
                g = as_points_function(user_grad)
                funcs["gradient"] = lambda P: vector_components(g(P), P.shape[0], dim, "gradient")
            else:
                components = [symbolic.SymbolicFunction(e, dim) for e in user_grad]
                if len(components) != dim:
                    raise FunctionalError(f"ScalarPotential got {len(components)} gradient expressions for a {dim}D mesh")
                funcs["gradient"] = lambda P: np.stack([c.value(P) for c in components], axis=1)
        elif exact is not None:
            funcs["gradient"] = exact.gradient
        else:
            warnings.warn(
                f"ScalarPotential: {getattr(pot, '__name__', pot)!r} cannot be traced with sympy (it uses numpy "
                "functions on its arguments) and has no gradient=: using central differences (about 10 digits); "
                "pass gradient= or a sympy expression for exact derivatives", ShapeOptWarning, stacklevel=5)
            funcs["gradient"] = numeric.gradient

        if self._user_hessian is not None:
            h = as_points_function(self._user_hessian)
            funcs["hessian"] = lambda P: matrix_components(h(P), P.shape[0], dim)
        elif exact is not None:
            funcs["hessian"] = exact.hessian
        else:
            funcs["hessian"] = numeric.hessian
            if user_grad is not None:
                grad = funcs["gradient"]

                def hessian_from_gradient(P):
                    # central differences of the exact gradient: ~8 digits
                    H = NumericPoint.derivative(grad, P)
                    return 0.5 * (H + H.transpose(0, 2, 1))

                funcs["hessian"] = hessian_from_gradient
        for key in ("value", "gradient", "hessian"):
            funcs[key] = quiet(funcs[key])
        return funcs

    def __getstate__(self):
        # the compiled point functions are closures, rebuilt on demand: keep pickles valid
        state = self.__dict__.copy()
        state["_compiled"] = {}
        return state

    # -- point evaluation (public: obstacles and tests use it) ---------------------------------
    def _points(self, points):
        return as_points(points)

    def values_at(self, points: ArrayLike) -> NDArray[np.float64]:
        """``f`` at points ``(n, dim)``: ``(n,)``."""
        P = self._points(points)
        return self._functions(P.shape[1])["value"](P)

    def gradient_at(self, points: ArrayLike) -> NDArray[np.float64]:
        """``df/dx`` at points: ``(n, dim)``."""
        P = self._points(points)
        return self._functions(P.shape[1])["gradient"](P)

    def hessian_at(self, points: ArrayLike) -> NDArray[np.float64]:
        """``d2f/dx2`` at points: ``(n, dim, dim)``."""
        P = self._points(points)
        return self._functions(P.shape[1])["hessian"](P)

    # -- element kernels (grade 0: one vertex per element) -------------------------------
    def element_values(self, el):
        return self.values_at(el.X[:, 0, :])

    def element_gradients(self, el):
        P = el.X[:, 0, :]
        return self.values_at(P), self.gradient_at(P)[:, None, :]

    def element_hessians(self, el):
        return self.hessian_at(el.X[:, 0, :])[:, None, :, None, :]

    def constraint(self, selection: Selection | None = None) -> Constraint:
        """The one-sided constraint ``f >= 0`` on the vertices of ``selection`` (one row per
        vertex: the level set's value), as ``prob.add_local_constraint(pot, onesided=True)``."""
        from shapeopt.constraints import LocalConstraint

        return LocalConstraint(self, selection, onesided=True)

    def __repr__(self):
        return f"{type(self).__name__}({self.potential!r})"
