"""Integrals of a user function over lines, areas and volumes: ``LineIntegral``,
``AreaIntegral``, ``VolumeIntegral``.

Each element contributes ``m * sum_q w_q f(x_q, phi(x_q))`` with a simplex quadrature rule
(:mod:`shapeopt.quadrature`), ``m`` the element's measure, ``x_q = sum_a lambda_qa X_a`` the
quadrature points and ``phi(x_q)`` the fields interpolated linearly from the element's
vertices (or, for a field on the integral's own grade, the element's value).

The integrand is either

* a sympy expression (or a number, or a string sympy can read) in ``x, y, z`` and the field
  symbols; its derivatives are exact (``shapeopt.symbolic``), Hessians included; or
* a numpy callable ``f(x, *fields)`` with ``x`` the points ``(N, dim)`` and one array
  ``(N, *shape)`` per field, returning ``(N,)``.  Its derivatives come from, in order of
  preference, the ``gradient=`` / ``hessian=`` / ``field_gradient=`` callables you pass,
  symbolic tracing of ``f`` (works when ``f`` uses only arithmetic, no ufuncs), or central
  differences of ``f`` (with a :class:`~shapeopt.ShapeOptWarning` at construction).

Which rule (``order=`` and ``tol=``):

* ``order=d`` given: one fixed rule exact for degree ``d`` on every element (the fast path).
* a polynomial integrand (a sympy polynomial, or a callable that traces to one): the rule
  of its total degree, chosen automatically; the result is exact up to rounding.
* anything else: adaptive quadrature to the relative accuracy ``tol`` (default
  :data:`DEFAULT_TOL`, 1e-10): each element climbs the ladder :data:`ADAPTIVE_ORDERS` until
  two successive rungs agree to ``tol`` times the integral of ``|f|`` over it, and the
  elements where the ladder fails are subdivided (:func:`~shapeopt.quadrature.simplex_children`)
  and climb again, piece by piece.

However the points are chosen, the kernels differentiate the discrete sum over *those*
points: gradients and Hessians are exact for the rule used.  The adaptive rule depends on
the positions only through which rung each piece stops at; a change of rung moves the
value by far less than ``tol``, which no optimizer notices.

Derivatives with respect to vertex positions (the fields hold vertex values, which do not
move with the vertices):

    dE/dX_ai   = m sum_q w_q f_i(x_q) lambda_qa + (sum_q w_q f(x_q)) dm/dX_ai
    d2E/dX dX  = m sum_q w_q f_ij lambda_qa lambda_qb + dm_ai S_bj + S_ai dm_bj + F d2m
    dE/dphi_a  = m sum_q w_q df/dphi(x_q) lambda_qa

with ``S_ai = sum_q w_q f_i(x_q) lambda_qa`` and ``F = sum_q w_q f(x_q)``.
"""

from __future__ import annotations

import warnings
from typing import Any, Callable, Mapping, Sequence

import numpy as np
from numpy.typing import ArrayLike

from .. import symbolic
from ..errors import FieldError, FunctionalError, ParameterError, ShapeOptWarning
from ..field import Field
from ..mesh import measure as _m
from ..quadrature import simplex_children, simplex_rule
from . import assemble
from .base import Functional

__all__ = ["LineIntegral", "AreaIntegral", "VolumeIntegral", "DEFAULT_TOL", "ADAPTIVE_ORDERS"]

#: Relative accuracy the adaptive quadrature aims at when neither ``order`` nor ``tol`` is given.
DEFAULT_TOL = 1e-10

#: The ladder of rule orders the adaptive quadrature climbs on each element (or piece of one):
#: 3, 4, 6, 9 and 13 Gauss points per direction.  The steps grow by about 1.5x, so the last
#: rung costs about as much as all the others together, and the first one is as cheap as the
#: old fixed order-4 rule (also 3 points per direction).
ADAPTIVE_ORDERS = (5, 7, 11, 17, 25)

# Subdivision levels after the ladder fails, by grade: 2^8 edge pieces, 4^4 triangle pieces,
# 8^3 tetrahedron pieces at most per element.  Only an integrand that is singular or
# discontinuous inside an element gets that far.
_MAX_DEPTH = {1: 8, 2: 4, 3: 3}

# central-difference step relative to max(1, |value|): balances truncation and round-off
_FD_STEP = float(np.finfo(float).eps) ** (1.0 / 3.0)


def _point_values(out, n, what="integrand"):
    """A callable's output as ``(n,)`` floats (constants broadcast)."""
    arr = np.asarray(out, dtype=float)
    if arr.shape == (n, 1):
        arr = arr[:, 0]
    if arr.ndim == 0:
        return np.full(n, float(arr))
    if arr.shape != (n,):
        raise FunctionalError(f"the {what} returned shape {arr.shape} for {n} points; it must return one value per point, shape ({n},)")
    return arr


def _central_difference(fn, arrays, index, n):
    """d fn / d arrays[index] by central differences: shape ``(n, *arrays[index].shape[1:])``."""
    base = np.asarray(arrays[index], dtype=float)
    flat = base.reshape(n, -1)
    out = np.empty_like(flat)
    for j in range(flat.shape[1]):
        h = _FD_STEP * np.maximum(1.0, np.abs(flat[:, j]))
        plus, minus = flat.copy(), flat.copy()
        plus[:, j] += h
        minus[:, j] -= h
        args_p = list(arrays)
        args_m = list(arrays)
        args_p[index] = plus.reshape(base.shape)
        args_m[index] = minus.reshape(base.shape)
        out[:, j] = (_point_values(fn(*args_p), n) - _point_values(fn(*args_m), n)) / (2.0 * h)
    return out.reshape(base.shape)


def _polynomial_degree(expr):
    """Total degree of ``expr`` as a polynomial in all its symbols, ``None`` if it is not one."""
    import sympy

    symbols = sorted(expr.free_symbols, key=lambda s: s.name)
    if not symbols:
        return 0
    if not expr.is_polynomial(*symbols):
        return None
    return int(sympy.Poly(expr, *symbols).total_degree())


class _PointGroup:
    """Quadrature points of some pieces of a batch's elements that share one rule size.

    ``owner`` ``(P,)`` is the element of each piece (``None``: piece p is element p, the whole
    batch on one rule); ``lam`` holds the points' barycentric coordinates in their element,
    ``(nq, k+1)`` when all pieces share them, else ``(P, nq, k+1)``; ``w`` the weights relative
    to the element's measure, ``(nq,)`` or ``(P, nq)``; ``f`` the integrand at the points,
    ``(P, nq)``, when the adaptive pass has already evaluated it.
    """

    def __init__(self, owner, lam, w, count, f=None):
        self.owner = owner
        self.lam = lam
        self.w = w
        self.f = f
        self.shape = (count, lam.shape[-2])
        per_piece = lam.ndim == 3
        self._L = "pqa" if per_piece else "qa"
        self._M = "pqb" if per_piece else "qb"
        self._W = "pq" if per_piece else "q"
        self._wlam = w[..., None] * lam

    @classmethod
    def uniform(cls, bary, weights, n):
        return cls(None, bary, weights, n)

    def select(self, mask, f):
        """The pieces where ``mask`` holds, with their integrand values ``f[mask]``."""
        if self.owner is None and mask.all():
            return _PointGroup(None, self.lam, self.w, self.shape[0], f)
        owner = np.flatnonzero(mask) if self.owner is None else self.owner[mask]
        per_piece = self.lam.ndim == 3
        lam = self.lam[mask] if per_piece else self.lam
        w = self.w[mask] if per_piece else self.w
        return _PointGroup(owner, lam, w, owner.size, f[mask])

    def inputs(self, el, fields):
        """The points ``(P*nq, dim)`` and the fields interpolated to them, one
        ``(P*nq, *shape)`` array each: the integrand's arguments."""
        X = el.X if self.owner is None else el.X[self.owner]
        points = np.einsum(f"{self._L},pad->pqd", self.lam, X).reshape(-1, X.shape[2])
        values = []
        for field, gathered in zip(fields, el.fields):
            local = gathered if self.owner is None else gathered[self.owner]
            if field.grade == 0:
                at_points = np.einsum(f"{self._L},pa...->pq...", self.lam, local)
            elif field.grade == el.grade:
                at_points = np.broadcast_to(local[:, None], self.shape + local.shape[1:])
            else:
                raise FieldError(f"a grade-{field.grade} field cannot be used on grade-{el.grade} elements")
            values.append(np.ascontiguousarray(at_points).reshape((-1,) + field.shape))
        return points, values

    def integrate(self, v):
        """``sum_q w_q v_q`` per piece: ``v`` ``(P, nq, *s)`` -> ``(P, *s)``."""
        return np.einsum(f"{self._W},pq...->p...", self.w, v)

    def moment(self, v):
        """``sum_q w_q lambda_qa v_q`` per piece: ``(P, nq, *s)`` -> ``(P, k+1, *s)``."""
        return np.einsum(f"{self._L},pq...->pa...", self._wlam, v)

    def second_moment(self, v):
        """``sum_q w_q lambda_qa lambda_qb v_qij``: ``(P, nq, dim, dim)`` -> ``(P, k+1, dim, k+1, dim)``."""
        return np.einsum(f"{self._L},{self._M},pqij->paibj", self._wlam, self.lam, v)

    def to_elements(self, per_piece, n):
        """Per-piece sums added up per element: ``(P, *s)`` -> ``(n, *s)``."""
        if self.owner is None:
            return per_piece
        return assemble.scatter_element_values(self.owner, per_piece, n)


def _adaptive_groups(el, fields, model, tol, name):
    """The adaptive rule of a batch: climb :data:`ADAPTIVE_ORDERS` on every element, and
    subdivide the elements (then the pieces) on which the ladder does not converge.

    A piece is done when two successive rungs agree to ``tol`` times the integral of ``|f|``
    over it; it keeps the higher rung's points.  Every rung is one vectorized evaluation of
    the integrand on all the pieces still open, so the integrand is called a few times per
    batch, never per element.  (Giving up on the ladder early where it converges slowly
    was tried: the children of a piece with a peak then need high rungs as well, and the
    total cost went up.)
    """
    k, n = el.grade, el.n
    if n == 0:
        return []
    n_children = 2**k
    owner = np.arange(n)
    corners = np.broadcast_to(np.eye(k + 1), (n, k + 1, k + 1))
    share = np.ones(n)  # each piece's measure relative to its element
    groups = []
    unconverged = 0
    depth_limit = _MAX_DEPTH[k]
    last_rung = len(ADAPTIVE_ORDERS) - 1
    for depth in range(depth_limit + 1):
        previous = None
        for rung, order in enumerate(ADAPTIVE_ORDERS):
            bary, weights = simplex_rule(k, order)
            if depth == 0:
                # whole elements: the points are shared, the open elements are a subset
                group = _PointGroup(None if owner.size == n else owner, bary, weights, owner.size)
            else:
                lam = np.einsum("qa,pab->pqb", bary, corners)
                group = _PointGroup(owner, lam, share[:, None] * weights, owner.size)
            with np.errstate(all="ignore"):
                f = model.value(*group.inputs(el, fields)).reshape(group.shape)
            estimate = group.integrate(f)
            if previous is None:
                previous = estimate
                continue
            target = tol * group.integrate(np.abs(f))
            # a NaN stays a NaN however fine the rule: give it back rather than subdivide
            converged = (np.abs(estimate - previous) <= target) | ~np.isfinite(estimate)
            if depth == depth_limit and rung == last_rung:
                unconverged = int(np.count_nonzero(~converged))
                converged[:] = True
            if converged.any():
                groups.append(group.select(converged, f))
            open_ = ~converged
            owner, corners, share, previous = owner[open_], corners[open_], share[open_], estimate[open_]
            if owner.size == 0:
                break
        if owner.size == 0:
            break
        corners = np.einsum("cab,pbd->pcad", simplex_children(k), corners).reshape(-1, k + 1, k + 1)
        owner = np.repeat(owner, n_children)
        share = np.repeat(share, n_children) / n_children
    if unconverged:
        warnings.warn(
            f"{name}: the adaptive quadrature did not reach tol={tol:g} on {unconverged} piece(s) after "
            f"{depth_limit} subdivisions of their elements: the integrand may be singular or discontinuous "
            f"there. Refine the mesh there, or pass order= for one fixed rule.",
            ShapeOptWarning,
            stacklevel=2,
        )
    return groups


class _SymbolicIntegrand:
    """Integrand model backed by a :class:`~shapeopt.symbolic.SymbolicFunction`."""

    has_hessian = True

    def __init__(self, function):
        self.function = function

    def value(self, points, fields):
        return self.function.value(points, *fields)

    def gradient(self, points, fields):
        return self.function.gradient(points, *fields)

    def hessian(self, points, fields):
        return self.function.hessian(points, *fields)

    def field_gradients(self, points, fields):
        return self.function.field_gradients(points, *fields)


class _CallableIntegrand:
    """Integrand model for a numpy callable with optional derivative callables; what is
    missing is done by central differences of the callable."""

    def __init__(self, fn, gradient=None, hessian=None, field_gradient=None):
        self.fn = fn
        self.gradient_fn = gradient
        self.hessian_fn = hessian
        self.field_gradient_fn = field_gradient
        self.has_hessian = hessian is not None

    def value(self, points, fields):
        return _point_values(self.fn(points, *fields), points.shape[0])

    def gradient(self, points, fields):
        n, dim = points.shape
        if self.gradient_fn is not None:
            g = np.asarray(self.gradient_fn(points, *fields), dtype=float)
            if g.shape != (n, dim):
                raise FunctionalError(f"the gradient callable returned shape {g.shape}; expected ({n}, {dim})")
            return g
        return _central_difference(self.fn, [points, *fields], 0, n)

    def hessian(self, points, fields):
        n, dim = points.shape
        if self.hessian_fn is None:
            raise FunctionalError(
                "this integrand has no Hessian: pass hessian=, or give the integrand as a sympy expression"
            )
        H = np.asarray(self.hessian_fn(points, *fields), dtype=float)
        if H.shape != (n, dim, dim):
            raise FunctionalError(f"the hessian callable returned shape {H.shape}; expected ({n}, {dim}, {dim})")
        return H

    def field_gradients(self, points, fields):
        n = points.shape[0]
        if self.field_gradient_fn is not None:
            out = self.field_gradient_fn(points, *fields)
            if len(fields) == 1 and not isinstance(out, (tuple, list)):
                out = (out,)
            out = tuple(np.asarray(g, dtype=float) for g in out)
            for g, f in zip(out, fields):
                if g.shape != np.shape(f):
                    raise FunctionalError(f"the field_gradient callable returned shape {g.shape}; expected {np.shape(f)}")
            return out
        args = [points, *fields]
        return tuple(_central_difference(self.fn, args, i + 1, n) for i in range(len(fields)))


class _QuadratureIntegral(Functional):
    """Shared machinery of the integral functionals (see the module docstring)."""

    def __init__(
        self,
        f: Any,
        fields: Field | Sequence[Field] | Mapping[Any, Field] = (),
        order: int | None = None,
        tol: float | None = None,
        gradient: Callable[..., ArrayLike] | None = None,
        hessian: Callable[..., ArrayLike] | None = None,
        field_gradient: Callable[..., Sequence[ArrayLike]] | None = None,
    ) -> None:
        if order is not None:
            if isinstance(order, bool) or not isinstance(order, (int, np.integer, float)) or int(order) != order or order < 0:
                raise ParameterError(f"order must be a non-negative integer (the polynomial degree integrated exactly), got {order!r}")
            if tol is not None:
                raise ParameterError("pass order= (one fixed rule of that degree) or tol= (adaptive quadrature), not both")
            order = int(order)
        elif tol is None:
            tol = DEFAULT_TOL
        if tol is not None and not (isinstance(tol, (int, float, np.floating)) and np.isfinite(tol) and tol > 0):
            raise ParameterError(f"tol must be a positive number (the relative accuracy of the adaptive quadrature), got {tol!r}")
        self.order = order
        self.tol = None if tol is None else float(tol)
        self._exact_orders: dict[Any, Any] = {}
        self.fields, groups = self._read_fields(fields)
        self._models: dict[Any, Any] = {}
        if callable(f) and not symbolic.is_expression(f):
            self._init_callable(f, gradient, hessian, field_gradient)
        else:
            if gradient is not None or hessian is not None or field_gradient is not None:
                raise ParameterError("gradient=, hessian= and field_gradient= are for numpy callables; a sympy integrand is differentiated exactly")
            self._init_expression(f, groups)

    # -- construction -------------------------------------------------------------------
    @staticmethod
    def _read_fields(fields):
        """Fields as a tuple, plus the sympy symbols naming them when given as a mapping."""
        if isinstance(fields, Field):
            fields = (fields,)
        if isinstance(fields, dict):
            groups = tuple(fields.keys())
            fields = tuple(fields.values())
        else:
            groups = None
            fields = tuple(fields)
        for f in fields:
            if not isinstance(f, Field):
                raise ParameterError(f"fields must be shapeopt.Field objects, got {type(f).__name__}")
        return fields, groups

    def _init_expression(self, f, groups):
        import sympy

        expr = symbolic.as_expression(f)
        if self.fields and groups is None:
            # one field and one non-coordinate symbol: unambiguous; otherwise ask for a mapping
            extra = sorted((s for s in expr.free_symbols if s.name not in ("x", "y", "z")), key=lambda s: s.name)
            if len(self.fields) == 1 and self.fields[0].shape == () and len(extra) == 1:
                groups = (extra[0],)
            else:
                raise ParameterError(
                    "with a sympy integrand, pass fields as a mapping from symbols to fields, "
                    "e.g. fields={phi: field} or {(nx, ny): vector_field}"
                )
        self.expression = expr
        self._groups = tuple(groups or ())
        for group, field in zip(self._groups, self.fields):
            n_symbols = 1 if isinstance(group, sympy.Symbol) else len(symbolic._flat_group(group))
            if n_symbols != max(1, int(np.prod(field.shape))):
                raise ParameterError(f"{group} names {n_symbols} components but its field has shape {field.shape}")
        self.function = expr
        self._traceable = True

    def _init_callable(self, fn, gradient, hessian, field_gradient):
        self.function = fn
        self.expression = None
        self._callable = (fn, gradient, hessian, field_gradient)
        needs_position = gradient is None
        needs_field = bool(self.fields) and field_gradient is None
        self._traced = {}
        self._traceable = False
        if needs_position or needs_field:
            for dim in (3, 2, 1):
                expr = symbolic.trace(fn, dim, [f.shape for f in self.fields])
                if expr is not None:
                    self._traced[dim] = expr
                    self._traceable = True
                    break
            if not self._traceable:
                missing = []
                if needs_position:
                    missing.append("positions")
                if needs_field:
                    missing.append("fields")
                warnings.warn(
                    f"{type(self).__name__}: the integrand {getattr(fn, '__name__', fn)!r} could not be traced "
                    f"symbolically and no derivative callable was given, so its derivatives with respect to "
                    f"{' and '.join(missing)} use central differences (about 8 digits). Pass gradient= "
                    f"(and field_gradient=) or a sympy expression for exact derivatives.",
                    ShapeOptWarning,
                    stacklevel=3,
                )

    def _model(self, dim):
        """The integrand with its derivatives for ``dim``-dimensional points (cached)."""
        if dim in self._models:
            return self._models[dim]
        if self.expression is not None:
            model = _SymbolicIntegrand(symbolic.SymbolicFunction(self.expression, dim, self._groups))
        elif self._traceable:
            model = _SymbolicIntegrand(self._traced_function(dim))
            fn, gradient, hessian, field_gradient = self._callable
            # derivative callables the user gave take precedence; f itself is always the user's
            if gradient is not None or hessian is not None or field_gradient is not None:
                model = self._mixed_model(model, dim)
        else:
            model = _CallableIntegrand(*self._callable)
        self._models[dim] = model
        return model

    def _traced_function(self, dim):
        groups = [symbolic.field_symbols(i, f.shape) for i, f in enumerate(self.fields)]
        for expr in self._traced.values():
            try:
                return symbolic.SymbolicFunction(expr, dim, groups)
            except FunctionalError:
                continue
        expr = symbolic.trace(self._callable[0], dim, [f.shape for f in self.fields])
        if expr is None:
            raise FunctionalError(
                f"{type(self).__name__}: the integrand could be traced in {sorted(self._traced)}D but not in "
                f"{dim}D; pass gradient= for this mesh"
            )
        self._traced[dim] = expr
        return symbolic.SymbolicFunction(expr, dim, groups)

    def _mixed_model(self, traced, dim):
        fn, gradient, hessian, field_gradient = self._callable
        user = _CallableIntegrand(fn, gradient, hessian, field_gradient)
        mixed = _CallableIntegrand(fn)
        mixed.gradient = user.gradient if gradient is not None else traced.gradient
        mixed.hessian = user.hessian if hessian is not None else traced.hessian
        mixed.field_gradients = user.field_gradients if field_gradient is not None else traced.field_gradients
        mixed.has_hessian = True
        return mixed

    def __getstate__(self):
        # the compiled integrand models are caches; they are rebuilt after unpickling
        state = self.__dict__.copy()
        state["_models"] = {}
        return state

    @property
    def has_hessian(self) -> bool:
        """Whether exact Hessians w.r.t. positions are available."""
        if self.expression is not None or self._traceable:
            return True
        return self._callable[2] is not None

    # -- the rule ---------------------------------------------------------------------
    def _exact_order(self, dim):
        """The order of the rule that integrates this integrand exactly, when it is a
        polynomial in the coordinates and the fields (which are linear on each element, so
        the total degree carries over to the barycentric coordinates); otherwise ``None``."""
        if dim not in self._exact_orders:
            if self.expression is not None:
                expressions = [self.expression]
            elif self._traceable:
                self._model(dim)  # traces for this dimension if needed
                expressions = list(self._traced.values())
            else:
                expressions = []
            degrees = [_polynomial_degree(e) for e in expressions]
            exact = None if not degrees or None in degrees else max(degrees)
            self._exact_orders[dim] = exact
        return self._exact_orders[dim]

    def _rule(self, el):
        """The quadrature of this batch as a list of :class:`_PointGroup`: one fixed rule for
        a declared ``order`` or a polynomial integrand, the adaptive rule otherwise."""
        dim = el.X.shape[2]
        order = self.order if self.order is not None else self._exact_order(dim)
        if order is not None:
            return [_PointGroup.uniform(*simplex_rule(el.grade, order), el.n)]
        return _adaptive_groups(el, self.fields, self._model(dim), self.tol, type(self).__name__)

    # -- kernels ------------------------------------------------------------------------
    def element_values(self, el):
        model = self._model(el.X.shape[2])
        total = np.zeros(el.n)
        for group in self._rule(el):
            f = group.f if group.f is not None else model.value(*group.inputs(el, self.fields)).reshape(group.shape)
            total += group.to_elements(group.integrate(f), el.n)
        return _m.measure(el.X) * total

    def _first_order(self, el):
        """Measure and its gradient, and per group the points' inputs and values, with
        ``F = sum_q w_q f`` and ``S_ai = sum_q w_q lambda_qa f_i`` per element."""
        n, kp1, dim = el.X.shape
        model = self._model(dim)
        m, dm = _m.measure_gradient(el.X)
        F = np.zeros(n)
        S = np.zeros((n, kp1, dim))
        groups = []
        for group in self._rule(el):
            inputs = group.inputs(el, self.fields)
            f = group.f if group.f is not None else model.value(*inputs).reshape(group.shape)
            df = model.gradient(*inputs).reshape(group.shape + (dim,))
            F += group.to_elements(group.integrate(f), n)
            S += group.to_elements(group.moment(df), n)
            groups.append((group, inputs))
        return model, groups, m, dm, F, S

    def element_gradients(self, el):
        _, _, m, dm, F, S = self._first_order(el)
        return m * F, m[:, None, None] * S + F[:, None, None] * dm

    def element_hessians(self, el):
        n, kp1, dim = el.X.shape
        model, groups, m, dm, F, S = self._first_order(el)
        H = np.zeros((n, kp1, dim, kp1, dim))
        for group, inputs in groups:
            d2f = model.hessian(*inputs).reshape(group.shape + (dim, dim))
            H += group.to_elements(group.second_moment(d2f), n)
        H *= m[:, None, None, None, None]
        H += np.einsum("nai,nbj->naibj", dm, S) + np.einsum("nai,nbj->naibj", S, dm)
        H += F[:, None, None, None, None] * _m.measure_hessian(el.X)
        return H

    def element_field_gradients(self, el):
        n = el.X.shape[0]
        model = self._model(el.X.shape[2])
        m = _m.measure(el.X)
        out = [np.zeros((n, el.grade + 1) + f.shape if f.grade == 0 else (n,) + f.shape) for f in self.fields]
        for group in self._rule(el):
            inputs = group.inputs(el, self.fields)
            grads = model.field_gradients(*inputs)
            for i, (field, g) in enumerate(zip(self.fields, grads)):
                g = np.asarray(g).reshape(group.shape + field.shape)
                per_piece = group.moment(g) if field.grade == 0 else group.integrate(g)
                out[i] += group.to_elements(per_piece, n)
        return tuple(o * m.reshape((n,) + (1,) * (o.ndim - 1)) for o in out)


class LineIntegral(_QuadratureIntegral):
    """Integral of a function along the edges (grade 1) of a mesh.

    Parameters
    ----------
    f : sympy expression, number, str or callable
        The integrand: a sympy expression in ``x, y, z`` (and field symbols), or a numpy
        callable ``f(x, *fields)`` on points ``(N, dim)`` returning ``(N,)``.
    fields : Field, sequence of Field, or dict
        Fields the integrand depends on, interpolated linearly to the quadrature points and
        passed to a callable in this order.  For a sympy integrand, a mapping from symbols
        (a tuple of symbols for a vector field) to fields.
    order : int, optional
        Use one fixed rule, exact for polynomials of this total degree, on every element: the
        cheapest choice when the integrand is (close to) a polynomial of known degree.
    tol : float, optional
        Relative accuracy of the adaptive quadrature (relative to the integral of ``|f|`` on
        each element).  Default ``1e-10``, so that a ported Morpho script gets values at least
        as accurate as Morpho's adaptive integrator gives; the cost is measured in
        ``docs/integrals.md``.  Not used when ``order`` is given, or when the integrand is a
        polynomial (its exact rule is used).
    gradient, hessian, field_gradient : callable, optional
        For a numpy callable: ``gradient(x, *fields) -> (N, dim)``,
        ``hessian(x, *fields) -> (N, dim, dim)``, ``field_gradient(x, *fields)`` -> one
        ``(N, *shape)`` array per field.
    """

    grade = 1


class AreaIntegral(_QuadratureIntegral):
    """Integral of a function over the triangles (grade 2) of a mesh; parameters as for
    :class:`LineIntegral`."""

    grade = 2


class VolumeIntegral(_QuadratureIntegral):
    """Integral of a function over the tetrahedra (grade 3) of a mesh; parameters as for
    :class:`LineIntegral`."""

    grade = 3
