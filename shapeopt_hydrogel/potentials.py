"""Vertex potentials: ``ScalarPotential`` (a function of position at every vertex) and
``PairwisePotential`` (a function of the distance between every pair of vertices).

Both accept a vectorized Python callable or a sympy expression.  Derivatives come, in order
of preference, from what the user gives, from sympy (an expression is differentiated
exactly; a callable is first *traced* by calling it on sympy symbols, which works for
arithmetic, ``**`` and sympy functions), and otherwise from central differences, with a
:class:`~shapeopt.ShapeOptWarning` saying so.

A ScalarPotential is used as an energy (``prob.add_energy``) or as a local constraint
(``prob.add_local_constraint(pot, onesided=True)`` keeps every vertex where ``f >= 0``);
the obstacles of :mod:`shapeopt_hydrogel.obstacles` are ScalarPotentials given their
analytic level set, gradient and Hessian.
"""

from __future__ import annotations

import warnings
from typing import TYPE_CHECKING, Any, Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from shapeopt import symbolic
from shapeopt.errors import FunctionalError, ParameterError, SelectionError, ShapeOptWarning
from shapeopt.functionals import assemble
from shapeopt.functionals.base import Functional

if TYPE_CHECKING:
    import scipy.sparse as sp

    from shapeopt.mesh import Mesh
    from shapeopt.selection import Selection

__all__ = ["ScalarPotential", "PairwisePotential"]

_EPS = np.finfo(float).eps


def _takes_points(fn):
    """Whether ``fn`` has exactly one positional parameter: then it is called with the
    points ``(n, dim)``; otherwise with one array per coordinate, ``fn(x, y, z)``."""
    import inspect

    try:
        params = inspect.signature(fn).parameters.values()
    except (TypeError, ValueError):
        return False
    kinds = [p.kind for p in params if p.default is inspect.Parameter.empty or p.kind == p.VAR_POSITIONAL]
    if inspect.Parameter.VAR_POSITIONAL in kinds:
        return False
    positional = [k for k in kinds if k in (inspect.Parameter.POSITIONAL_ONLY, inspect.Parameter.POSITIONAL_OR_KEYWORD)]
    return len(positional) == 1


def _as_points_function(fn):
    """A user callable as a function of points ``(n, dim)``: ``f(points)`` as is,
    ``f(x, y, z)`` with one coordinate array per argument."""
    if _takes_points(fn):
        return fn
    return lambda P: fn(*(P[:, i] for i in range(P.shape[1])))


def _broadcast_values(out, n, what):
    arr = np.asarray(out, dtype=float)
    if arr.shape == (n,):
        return arr
    if arr.ndim == 0:
        return np.full(n, float(arr))
    arr = arr.reshape(-1) if arr.size == n else arr
    if arr.shape != (n,):
        raise FunctionalError(f"the {what} returned shape {np.shape(out)}; expected ({n},) for {n} points")
    return arr


def _vector_components(out, n, dim, what):
    """A user gradient's output as ``(n, dim)``: a sequence of ``dim`` components (each an
    array or a number), or an array ``(n, dim)`` (or ``(dim, n)``)."""
    if isinstance(out, (list, tuple)):
        if len(out) != dim:
            raise FunctionalError(f"the {what} returned {len(out)} components; the mesh is {dim}-dimensional")
        return np.stack([_broadcast_values(c, n, what) for c in out], axis=1)
    arr = np.asarray(out, dtype=float)
    if arr.shape == (n, dim):
        return arr
    if arr.shape == (dim, n):
        return arr.T.copy()
    if arr.shape == (dim,):
        return np.broadcast_to(arr, (n, dim)).copy()
    raise FunctionalError(f"the {what} returned shape {arr.shape}; expected ({n}, {dim}) or {dim} components")


def _matrix_components(out, n, dim):
    """A user Hessian's output as ``(n, dim, dim)``."""
    arr = np.asarray(out, dtype=float)
    if arr.shape == (n, dim, dim):
        return arr
    return arr.reshape(n, dim, dim)


def _quiet(fn):
    """``fn`` with floating-point warnings silenced.  Line searches evaluate a traced or
    differenced potential outside its domain; the optimizer rejects such steps on the NaN,
    so the warnings say nothing.  Point functions given in full run as given."""

    def quiet(P):
        with np.errstate(all="ignore"):
            return fn(P)

    return quiet


class _NumericPoint:
    """Value, gradient and Hessian of a point function by central differences."""

    def __init__(self, value):
        self.value = value

    @staticmethod
    def _steps(P, power):
        return (_EPS ** power) * np.maximum(1.0, np.abs(P))

    @classmethod
    def derivative(cls, f, P):
        """``df/dP`` by central differences: ``f(P)`` of shape ``(n, *shape)`` gives
        ``(n, *shape, dim)``, the last axis the coordinate differentiated."""
        n, dim = P.shape
        h = cls._steps(P, 1 / 3)
        columns = []
        for j in range(dim):
            Pp, Pm = P.copy(), P.copy()
            Pp[:, j] += h[:, j]
            Pm[:, j] -= h[:, j]
            diff = f(Pp) - f(Pm)
            columns.append(diff / (2 * h[:, j]).reshape((n,) + (1,) * (diff.ndim - 1)))
        return np.stack(columns, axis=-1)

    def gradient(self, P):
        return self.derivative(self.value, P)

    def hessian(self, P):
        n, dim = P.shape
        h = self._steps(P, 1 / 4)
        H = np.empty((n, dim, dim))
        for i in range(dim):
            for j in range(i, dim):
                total = np.zeros(n)
                for si, sj, w in ((1, 1, 1), (1, -1, -1), (-1, 1, -1), (-1, -1, 1)):
                    Q = P.copy()
                    Q[:, i] += si * h[:, i]
                    Q[:, j] += sj * h[:, j]
                    total += w * self.value(Q)
                H[:, i, j] = H[:, j, i] = total / (4 * h[:, i] * h[:, j])
        return H


def _is_number(obj):
    """A Python, numpy or sympy number, or a string that reads as one."""
    if isinstance(obj, (bool, int, float, complex, np.number)):
        return True
    if isinstance(obj, np.ndarray) and obj.ndim == 0:
        return True
    if isinstance(obj, str) or symbolic.is_expression(obj):
        try:
            return not symbolic.as_expression(obj).free_symbols
        except ParameterError:
            return False
    return False


def _check_potential(potential):
    """Refuse what is not a function of position, as Morpho does, saying what to pass."""
    if _is_number(potential):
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


class ScalarPotential(Functional):
    """``f(x)`` at every vertex (grade 0): an energy, or a level-set constraint ``f = 0`` /
    ``f >= 0``.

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

    def __init__(self, potential: Any, gradient: Any = None, hessian: Callable[..., ArrayLike] | None = None) -> None:
        super().__init__()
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
            value = _as_points_function(pot)
            value_fn = lambda P: _broadcast_values(value(P), P.shape[0], "potential")  # noqa: E731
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
            g = _as_points_function(user_grad)
            h = _as_points_function(self._user_hessian)
            funcs["gradient"] = lambda P: _vector_components(g(P), P.shape[0], dim, "gradient")
            funcs["hessian"] = lambda P: _matrix_components(h(P), P.shape[0], dim)
            return funcs
        numeric = _NumericPoint(value_fn)

        if user_grad is not None:
            if callable(user_grad) and not symbolic.is_expression(user_grad):
                g = _as_points_function(user_grad)
                funcs["gradient"] = lambda P: _vector_components(g(P), P.shape[0], dim, "gradient")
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
            h = _as_points_function(self._user_hessian)
            funcs["hessian"] = lambda P: _matrix_components(h(P), P.shape[0], dim)
        elif exact is not None:
            funcs["hessian"] = exact.hessian
        else:
            funcs["hessian"] = numeric.hessian
            if user_grad is not None:
                grad = funcs["gradient"]

                def hessian_from_gradient(P):
                    # central differences of the exact gradient: ~8 digits
                    H = _NumericPoint.derivative(grad, P)
                    return 0.5 * (H + H.transpose(0, 2, 1))

                funcs["hessian"] = hessian_from_gradient
        for key in ("value", "gradient", "hessian"):
            funcs[key] = _quiet(funcs[key])
        return funcs

    def __getstate__(self):
        # the compiled point functions are closures, rebuilt on demand: keep pickles valid
        state = self.__dict__.copy()
        state["_compiled"] = {}
        return state

    # -- point evaluation (public: obstacles and tests use it) ---------------------------------
    def _points(self, points):
        P = np.asarray(points, dtype=float)
        if P.ndim == 1:
            P = P[None, :]
        if P.ndim != 2 or not 1 <= P.shape[1] <= 3:
            raise ParameterError(f"points must have shape (n, dim) with dim in 1..3, got {np.shape(points)}")
        return P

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

    def __repr__(self):
        return f"{type(self).__name__}({self.potential!r})"


# --------------------------------------------------------------------------------------
# pairwise
# --------------------------------------------------------------------------------------
class _RadialFunction:
    """phi(r), phi'(r), phi''(r) from a callable or a one-symbol sympy expression."""

    def __init__(self, potential, derivative, second_derivative, owner):
        import sympy

        self.potential = potential
        expr = None
        if callable(potential) and not symbolic.is_expression(potential):
            expr = self._trace(potential)
            self.value = lambda r: _broadcast_values(potential(r), r.shape[0], "potential")
        else:
            expr = symbolic.as_expression(potential)
            free = sorted(expr.free_symbols, key=lambda s: s.name)
            if len(free) > 1:
                raise ParameterError(
                    f"{owner}: the potential {expr} must be a function of one variable (the distance r), "
                    f"it has {', '.join(s.name for s in free)}")
        r = sympy.Symbol("r")
        if expr is not None:
            free = list(expr.free_symbols)
            expr = expr.xreplace({free[0]: r}) if free else expr
            d1 = sympy.diff(expr, r)
            d2 = sympy.diff(d1, r)
            compiled = [sympy.lambdify([r], e, modules=["scipy", "numpy"]) for e in (expr, d1, d2)]
            make = lambda f: (lambda x: _broadcast_values(f(x), x.shape[0], "potential"))  # noqa: E731
            if not callable(potential) or symbolic.is_expression(potential):
                self.value = make(compiled[0])
            exact_d1, exact_d2 = make(compiled[1]), make(compiled[2])
        self.expr = expr
        if derivative is not None:
            if not callable(derivative):
                raise ParameterError(f"{owner}: derivative must be a callable phi'(r), got {derivative!r}")
            self.derivative = lambda x: _broadcast_values(derivative(x), x.shape[0], "derivative")
        elif expr is not None:
            self.derivative = exact_d1
        else:
            warnings.warn(
                f"{owner}: the potential {getattr(potential, '__name__', potential)!r} cannot be traced with sympy "
                "and has no derivative=: using central differences; pass derivative= or a sympy expression",
                ShapeOptWarning, stacklevel=4)
            self.derivative = lambda x: self._central(self.value, x)
        if second_derivative is not None:
            self.second = lambda x: _broadcast_values(second_derivative(x), x.shape[0], "second derivative")
        elif expr is not None and derivative is None:
            self.second = exact_d2
        else:
            self.second = lambda x: self._central(self.derivative, x)

    @staticmethod
    def _central(f, r):
        h = _EPS ** (1 / 3) * np.maximum(1.0, np.abs(r))
        return (f(r + h) - f(r - h)) / (2 * h)

    @staticmethod
    def _trace(fn):
        import sympy

        r = sympy.Symbol("r", positive=True)
        try:
            with np.errstate(all="ignore"), warnings.catch_warnings():
                warnings.simplefilter("ignore")
                expr = sympy.sympify(fn(r))
            if not isinstance(expr, sympy.Expr) or expr.free_symbols - {r}:
                return None
            f = sympy.lambdify([r], expr, modules=["scipy", "numpy"])
            test = np.array([0.37, 0.81, 1.3, 2.9])
            with np.errstate(all="ignore"):
                expected = np.broadcast_to(np.asarray(fn(test), dtype=float), test.shape)
                got = np.broadcast_to(np.asarray(f(test), dtype=float), test.shape)
        except Exception:  # not traceable: the caller falls back to differences
            return None
        if not np.allclose(expected, got, rtol=1e-10, atol=1e-12, equal_nan=True):
            return None
        return expr.xreplace({r: sympy.Symbol("r")})


class PairwisePotential(Functional):
    """``sum over vertex pairs i < j of phi(|x_i - x_j|)``.

    Parameters
    ----------
    potential : callable or sympy expression
        ``phi(r)``, vectorized over an array of distances, or a sympy expression in one
        symbol (e.g. ``1/r``).
    derivative : callable, optional
        ``phi'(r)``.  Default: exact via sympy (expressions, traceable callables), else
        central differences with a warning.
    cutoff : float, optional
        Only pairs closer than ``cutoff`` interact (found with ``scipy.spatial.cKDTree``);
        the potential is truncated, not shifted, so the energy jumps where a pair crosses the
        cutoff — pick a cutoff where ``phi`` is negligible.  Default: all pairs (memory
        ``O(N^2)``: fine up to a few thousand vertices).
    second_derivative : callable, optional
        ``phi''(r)`` for the Hessian (default as for ``derivative``).

    Notes
    -----
    The integrand gives each vertex half of the energy of each pair it belongs to.  With a
    selection only pairs of selected vertices count.  Coincident vertices give ``phi(0)``
    (``inf`` for ``1/r``) and a NaN gradient.
    """

    grade = 0

    def __init__(
        self,
        potential: Any,
        derivative: Callable[[Any], Any] | None = None,
        cutoff: float | None = None,
        second_derivative: Callable[[Any], Any] | None = None,
    ) -> None:
        super().__init__()
        if not (callable(potential) or symbolic.is_expression(potential) or isinstance(potential, str)):
            raise ParameterError(f"PairwisePotential needs a callable phi(r) or a sympy expression, got {potential!r}")
        if cutoff is not None:
            try:
                cutoff = float(cutoff)
            except (TypeError, ValueError):
                raise ParameterError(f"PairwisePotential cutoff must be a number > 0, got {cutoff!r}") from None
            if not (np.isfinite(cutoff) and cutoff > 0):
                raise ParameterError(f"PairwisePotential cutoff must be a finite number > 0, got {cutoff!r}")
        self.potential = potential
        self.cutoff = cutoff
        self.radial = _RadialFunction(potential, derivative, second_derivative, "PairwisePotential")

    # -- pairs ------------------------------------------------------------------------------
    def _vertex_ids(self, mesh, selection):
        if selection is None:
            return np.arange(mesh.nv)
        if selection.mesh is not mesh and selection.mesh.nv != mesh.nv:
            raise SelectionError("the selection belongs to a different mesh")
        return np.asarray(selection.ids(0))

    def pairs(self, mesh: Mesh, selection: Selection | None = None) -> NDArray[np.int_]:
        """Interacting vertex pairs ``(m, 2)`` (vertex ids, ``i < j``)."""
        ids = self._vertex_ids(mesh, selection)
        if self.cutoff is None:
            i, j = np.triu_indices(ids.size, k=1)
        else:
            from scipy.spatial import cKDTree

            found = cKDTree(mesh.vertices[ids]).query_pairs(self.cutoff, output_type="ndarray")
            found = found.reshape(-1, 2)
            i, j = found[:, 0], found[:, 1]
        return np.stack([ids[i], ids[j]], axis=1)

    def _geometry(self, mesh, selection):
        pairs = self.pairs(mesh, selection)
        D = mesh.vertices[pairs[:, 0]] - mesh.vertices[pairs[:, 1]]
        r = np.sqrt(np.einsum("pi,pi->p", D, D))
        return pairs, D, r

    # -- public API (not an element sum) ---------------------------------------------------------
    # The pairs are assembled as two-vertex elements (m, 2): gradients (m, 2, dim) and Hessian
    # blocks (m, 2, dim, 2, dim) go through the one scatter in shapeopt.functionals.assemble.
    def integrand(self, mesh: Mesh, selection: Selection | None = None) -> NDArray[np.float64]:
        """Per vertex: half the energy of every pair it belongs to, shape ``(nv,)``."""
        pairs, _, r = self._geometry(mesh, selection)
        with np.errstate(all="ignore"):
            e = 0.5 * self.radial.value(r)
        return assemble.scatter_values(pairs, np.repeat(e[:, None], 2, axis=1), mesh.nv)

    def total(self, mesh: Mesh, selection: Selection | None = None) -> float:
        _, _, r = self._geometry(mesh, selection)
        with np.errstate(all="ignore"):
            return float(np.sum(self.radial.value(r)))

    def value_and_gradient(self, mesh: Mesh, selection: Selection | None = None) -> tuple[float, NDArray[np.float64]]:
        pairs, D, r = self._geometry(mesh, selection)
        with np.errstate(all="ignore"):
            value = float(np.sum(self.radial.value(r)))
            force = (self.radial.derivative(r) / r)[:, None] * D  # phi'(r) r_hat, on vertex i
        g = assemble.scatter_gradient(pairs, np.stack([force, -force], axis=1), mesh.nv, by_slot=True)
        return value, g

    def gradient(self, mesh: Mesh, selection: Selection | None = None) -> NDArray[np.float64]:
        return self.value_and_gradient(mesh, selection)[1]

    def hessian(self, mesh: Mesh, selection: Selection | None = None, psd: bool = False) -> sp.csr_matrix:
        """Sparse ``(nv*dim, nv*dim)``: per pair the block
        ``K = phi'' r_hat r_hat^T + (phi'/r) (I - r_hat r_hat^T)`` at (i,i) and (j,j), ``-K`` at
        (i,j) and (j,i).  ``psd=True`` clips the two eigenvalues ``phi''`` and ``phi'/r`` of each
        pair's block at zero (the pair block's eigenvalues are twice those of ``K``)."""
        pairs, D, r = self._geometry(mesh, selection)
        dim = mesh.dim
        with np.errstate(all="ignore"):
            u = D / r[:, None]
            d1 = self.radial.derivative(r)
            d2 = self.radial.second(r)
            if psd:
                d1 = np.where(d1 / r > 0, d1, 0.0)
                d2 = np.maximum(d2, 0.0)
            uu = u[:, :, None] * u[:, None, :]
            K = d2[:, None, None] * uu + (d1 / r)[:, None, None] * (np.eye(dim)[None] - uu)
        blocks = np.empty((K.shape[0], 2, dim, 2, dim))
        blocks[:, 0, :, 0] = blocks[:, 1, :, 1] = K
        blocks[:, 0, :, 1] = blocks[:, 1, :, 0] = -K
        return assemble.scatter_hessian(pairs, blocks, mesh.nv, by_slot=True)

    def element_gradients(self, el):
        raise FunctionalError("PairwisePotential is a sum over pairs, not elements: use value_and_gradient")

    def __repr__(self):
        return f"PairwisePotential({self.potential!r}, cutoff={self.cutoff!r})"
