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

Derivatives with respect to vertex positions (the fields hold vertex values, which do not
move with the vertices):

    dE/dX_ai   = m sum_q w_q f_i(x_q) lambda_qa + (sum_q w_q f(x_q)) dm/dX_ai
    d2E/dX dX  = m sum_q w_q f_ij lambda_qa lambda_qb + dm_ai S_bj + S_ai dm_bj + F d2m
    dE/dphi_a  = m sum_q w_q df/dphi(x_q) lambda_qa

with ``S_ai = sum_q w_q f_i(x_q) lambda_qa`` and ``F = sum_q w_q f(x_q)``.
"""

import warnings

import numpy as np

from .. import symbolic
from ..errors import FieldError, FunctionalError, ParameterError, ShapeOptWarning
from ..field import Field
from ..mesh import measure as _m
from ..quadrature import simplex_rule
from .base import Functional

__all__ = ["LineIntegral", "AreaIntegral", "VolumeIntegral"]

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

    def __init__(self, f, fields=(), order=4, gradient=None, hessian=None, field_gradient=None):
        super().__init__()
        if int(order) != order or order < 0:
            raise ParameterError(f"order must be a non-negative integer (the polynomial degree integrated exactly), got {order!r}")
        self.order = int(order)
        self.fields, groups = self._read_fields(fields)
        self._models = {}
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
    def has_hessian(self):
        """Whether exact Hessians w.r.t. positions are available."""
        if self.expression is not None or self._traceable:
            return True
        return self._callable[2] is not None

    # -- kernels ------------------------------------------------------------------------
    def _quadrature(self, el):
        """Rule, points ``(n*nq, dim)`` and interpolated fields ``(n*nq, *shape)``."""
        n, kp1, dim = el.X.shape
        bary, weights = simplex_rule(el.grade, self.order)
        nq = weights.size
        points = np.einsum("qa,nad->nqd", bary, el.X).reshape(n * nq, dim)
        values = []
        for field, gathered in zip(self.fields, el.fields):
            if field.grade == 0:
                at_points = np.einsum("qa,na...->nq...", bary, gathered)
            elif field.grade == el.grade:
                at_points = np.broadcast_to(gathered[:, None], (n, nq) + gathered.shape[1:])
            else:
                raise FieldError(f"a grade-{field.grade} field cannot be used on grade-{el.grade} elements")
            values.append(np.ascontiguousarray(at_points).reshape((n * nq,) + field.shape))
        return bary, weights, points, values

    def element_values(self, el):
        n = el.X.shape[0]
        _, weights, points, values = self._quadrature(el)
        f = self._model(el.X.shape[2]).value(points, values).reshape(n, -1)
        return _m.measure(el.X) * (f @ weights)

    def _first_order(self, el):
        n, kp1, dim = el.X.shape
        bary, weights, points, values = self._quadrature(el)
        model = self._model(dim)
        f = model.value(points, values).reshape(n, -1)
        df = model.gradient(points, values).reshape(n, -1, dim)
        m, dm = _m.measure_gradient(el.X)
        F = f @ weights
        S = np.einsum("q,qa,nqi->nai", weights, bary, df)
        return bary, weights, points, values, model, m, dm, F, S

    def element_gradients(self, el):
        *_, m, dm, F, S = self._first_order(el)
        return m * F, m[:, None, None] * S + F[:, None, None] * dm

    def element_hessians(self, el):
        n, kp1, dim = el.X.shape
        bary, weights, points, values, model, m, dm, F, S = self._first_order(el)
        d2f = model.hessian(points, values).reshape(n, -1, dim, dim)
        H = np.einsum("q,qa,qb,nqij->naibj", weights, bary, bary, d2f) * m[:, None, None, None, None]
        H += np.einsum("nai,nbj->naibj", dm, S) + np.einsum("nai,nbj->naibj", S, dm)
        H += F[:, None, None, None, None] * _m.measure_hessian(el.X)
        return H

    def element_field_gradients(self, el):
        n = el.X.shape[0]
        bary, weights, points, values = self._quadrature(el)
        m = _m.measure(el.X)
        grads = self._model(el.X.shape[2]).field_gradients(points, values)
        out = []
        for field, g in zip(self.fields, grads):
            g = np.asarray(g).reshape((n, weights.size) + field.shape)
            if field.grade == 0:
                out.append(np.einsum("q,qa,nq...->na...", weights, bary, g) * m.reshape((n, 1) + (1,) * len(field.shape)))
            else:
                out.append(np.einsum("q,nq...->n...", weights, g) * m.reshape((n,) + (1,) * len(field.shape)))
        return tuple(out)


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
    order : int
        Polynomial degree the quadrature integrates exactly on each element (default 4).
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
