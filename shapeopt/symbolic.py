"""Sympy expressions as vectorized numpy functions with exact derivatives.

A small API shared by every functional that accepts a symbolic integrand or potential
(``LineIntegral``/``AreaIntegral``/``VolumeIntegral`` here, ``ScalarPotential`` and
``PairwisePotential`` in the hydrogel plugin):

``coordinates(dim=3)``
    The coordinate symbols ``x, y, z`` (the first ``dim`` of them).  Expressions may use any
    sympy symbols *named* ``x``, ``y``, ``z``; they are matched by name.
``is_expression(obj)``
    Whether ``obj`` is a sympy object (checked without importing sympy).
``as_expression(obj)``
    A scalar sympy expression from a sympy object, a number or a string such as ``"x**2"``.
``SymbolicFunction(expr, dim, fields=())``
    ``expr`` compiled with ``sympy.lambdify``.  ``fields`` lists one entry per field argument:
    a symbol for a scalar field, or a sequence (or sympy Matrix) of symbols, row-major, for a
    vector or matrix field.  Methods, all vectorized over ``n`` points ``(n, dim)`` and the
    field values at those points (one array ``(n, *shape)`` per field):

    - ``value(points, *fields)`` -> ``(n,)``
    - ``gradient(points, *fields)`` -> ``(n, dim)``, d/dx
    - ``hessian(points, *fields)`` -> ``(n, dim, dim)``, d2/dx2
    - ``field_gradients(points, *fields)`` -> tuple of ``(n, *shape)``, d/dfield

    Constant results (``f = 3``, or ``d/dx`` of a linear function) are broadcast to the
    right shape.  Derivatives are formed and compiled on first use only.
``trace(fn, dim, field_shapes=())``
    Try to turn a Python callable ``fn(x, *fields)`` written for ``(n, dim)`` arrays into a
    sympy expression by calling it on symbols.  Callables built from numpy ufuncs
    (``np.sin``...) cannot be traced: ``None`` is returned.  A traced expression is checked
    against ``fn`` at a few points before it is trusted.  Field arguments are traced with the
    symbols of ``field_symbols(index, shape)``.

sympy is imported inside these functions only, so ``import shapeopt`` does not load it.
"""

import warnings

import numpy as np

from .errors import FunctionalError, ParameterError

__all__ = ["coordinates", "is_expression", "as_expression", "field_symbols", "SymbolicFunction", "trace"]

_COORDINATE_NAMES = ("x", "y", "z")


def coordinates(dim=3):
    """The canonical coordinate symbols ``(x, y, z)[:dim]``."""
    import sympy

    return tuple(sympy.Symbol(name) for name in _COORDINATE_NAMES[:dim])


def is_expression(obj):
    """Whether ``obj`` is a sympy object (without importing sympy)."""
    return type(obj).__module__.split(".", 1)[0] == "sympy"


def as_expression(obj):
    """A scalar sympy expression from a sympy object, a number or a string."""
    import sympy

    try:
        expr = sympy.sympify(obj)
    except (sympy.SympifyError, TypeError, ValueError) as exc:
        raise ParameterError(f"cannot read {obj!r} as a sympy expression: {exc}") from None
    if isinstance(expr, sympy.MatrixBase) and expr.shape == (1, 1):
        expr = expr[0, 0]
    if not isinstance(expr, sympy.Expr):
        raise ParameterError(f"expected a scalar expression, got {expr!r} ({type(expr).__name__})")
    return expr


def field_symbols(index, shape=()):
    """Deterministic symbols for field argument ``index``: a symbol for a scalar field,
    a row-major tuple of symbols for a vector or matrix field."""
    import sympy

    shape = tuple(shape)
    if shape == ():
        return sympy.Symbol(f"_field{index}")
    size = int(np.prod(shape))
    return tuple(sympy.Symbol(f"_field{index}_{j}") for j in range(size))


def _flat_group(group):
    """Symbols of one field argument as a flat tuple."""
    import sympy

    if isinstance(group, sympy.Symbol):
        return (group,)
    if isinstance(group, sympy.MatrixBase):
        return tuple(group)
    flat = tuple(np.asarray(group, dtype=object).ravel())
    if not flat or not all(isinstance(s, sympy.Symbol) for s in flat):
        raise ParameterError(f"a field is named by a sympy Symbol or a sequence of Symbols, got {group!r}")
    return flat


def _broadcast_columns(results, n):
    """Stack lambdify outputs (arrays or Python scalars) into ``(n, len(results))``: column by
    column, each broadcast by the assignment (a constant component is a Python number)."""
    out = np.empty((n, len(results)))
    for j, r in enumerate(results):
        out[:, j] = r
    return out


class SymbolicFunction:
    """A sympy expression in ``x, y, z`` (and field symbols) as vectorized numpy functions.

    Parameters
    ----------
    expr : sympy expression, number or str
    dim : int
        Number of coordinates the points carry (1, 2 or 3).
    fields : sequence
        One entry per field argument: a Symbol (scalar field) or a sequence of Symbols
        (row-major components of a vector/matrix field).
    """

    def __init__(self, expr, dim, fields=()):
        import sympy

        self.dim = int(dim)
        if not 1 <= self.dim <= 3:
            raise ParameterError(f"points must have 1, 2 or 3 coordinates, got dim={dim!r}")
        self.field_groups = tuple(_flat_group(g) for g in fields)
        field_syms = [s for g in self.field_groups for s in g]
        if len(set(field_syms)) != len(field_syms):
            raise ParameterError("the same symbol names two field components")
        expr = as_expression(expr)
        taken = set(field_syms)
        # match coordinates by name, whatever assumptions the user's symbols carry
        rename = {s: sympy.Symbol(s.name) for s in expr.free_symbols if s.name in _COORDINATE_NAMES and s not in taken}
        expr = expr.xreplace(rename)
        self.coordinates = coordinates(self.dim)
        free = expr.free_symbols - taken
        beyond = sorted(s.name for s in free if s.name in _COORDINATE_NAMES[self.dim:])
        if beyond:
            raise FunctionalError(
                f"the expression {expr} uses {', '.join(beyond)}, but the points are {self.dim}-dimensional"
            )
        unknown = sorted(s.name for s in free - set(self.coordinates))
        if unknown:
            raise ParameterError(
                f"the expression {expr} has unknown symbols {', '.join(unknown)}; allowed are the "
                f"coordinates {', '.join(_COORDINATE_NAMES[:self.dim])} and the field symbols given"
            )
        self.expr = expr
        self._args = list(self.coordinates) + field_syms
        self._compiled = {}

    # -- compilation on first use -------------------------------------------------------
    def _function(self, key):
        if key not in self._compiled:
            import sympy

            exprs = self._expressions(key)
            self._compiled[key] = sympy.lambdify(self._args, exprs, modules=["scipy", "numpy"])
        return self._compiled[key]

    def _expressions(self, key):
        import sympy

        if key == "value":
            return [self.expr]
        if key == "gradient":
            return [sympy.diff(self.expr, c) for c in self.coordinates]
        if key == "hessian":
            return [sympy.diff(self.expr, a, b) for a in self.coordinates for b in self.coordinates]
        if key == "field_gradients":
            return [sympy.diff(self.expr, s) for g in self.field_groups for s in g]
        raise KeyError(key)

    def _columns(self, points, field_values):
        points = np.asarray(points, dtype=float)
        if points.ndim != 2 or points.shape[1] != self.dim:
            raise ParameterError(f"points must have shape (n, {self.dim}), got {points.shape}")
        n = points.shape[0]
        if len(field_values) != len(self.field_groups):
            raise ParameterError(f"expected {len(self.field_groups)} field arrays, got {len(field_values)}")
        cols = [points[:, i] for i in range(self.dim)]
        for group, values in zip(self.field_groups, field_values):
            flat = np.asarray(values, dtype=float).reshape(n, -1)
            if flat.shape[1] != len(group):
                raise ParameterError(f"a field named by {len(group)} symbols got {flat.shape[1]} components")
            cols.extend(flat[:, j] for j in range(flat.shape[1]))
        return n, cols

    def _evaluate(self, key, points, field_values):
        n, cols = self._columns(points, field_values)
        with np.errstate(all="ignore"):
            results = self._function(key)(*cols)
        return _broadcast_columns(results, n) if results else np.zeros((n, 0))

    # -- public evaluation --------------------------------------------------------------
    def value(self, points, *fields):
        """f at each point: ``(n,)``."""
        return self._evaluate("value", points, fields)[:, 0]

    def gradient(self, points, *fields):
        """df/dx at each point: ``(n, dim)``."""
        return self._evaluate("gradient", points, fields)

    def hessian(self, points, *fields):
        """d2f/dx2 at each point: ``(n, dim, dim)``."""
        H = self._evaluate("hessian", points, fields)
        return H.reshape(H.shape[0], self.dim, self.dim)

    def field_gradients(self, points, *fields):
        """df/dfield at each point: one ``(n, *shape)`` array per field argument."""
        flat = self._evaluate("field_gradients", points, fields)
        out, start = [], 0
        for group, values in zip(self.field_groups, fields):
            width = len(group)
            shape = np.shape(values)[1:]
            out.append(flat[:, start:start + width].reshape((flat.shape[0],) + tuple(shape)))
            start += width
        return tuple(out)

    def __getstate__(self):
        # compiled lambdas are rebuilt on demand: keep pickles (dask, multiprocessing) small and valid
        state = self.__dict__.copy()
        state["_compiled"] = {}
        return state

    def __repr__(self):
        return f"SymbolicFunction({self.expr}, dim={self.dim})"


def _symbolic_argument(symbols, shape):
    """An object array ``(1, *shape)`` of symbols: one symbolic 'point'."""
    arr = np.empty((1,) + tuple(shape), dtype=object)
    flat = arr.reshape(-1)
    for j, s in enumerate(symbols):
        flat[j] = s
    return arr


def trace(fn, dim, field_shapes=()):
    """A sympy expression equal to the callable ``fn(x, *fields)``, or ``None``.

    ``fn`` takes points ``(n, dim)`` (and field values ``(n, *shape)``) and returns ``(n,)``.
    It is called once with object arrays of sympy symbols; callables that use numpy ufuncs,
    comparisons or dtype conversions fail there and give ``None``.  The expression found is
    compared with ``fn`` at a few points and rejected if they differ.  Field arguments are
    represented by ``field_symbols(i, shape)``.
    """
    import sympy

    dim = int(dim)
    shapes = [tuple(s) for s in field_shapes]
    groups = [field_symbols(i, s) for i, s in enumerate(shapes)]
    x = _symbolic_argument(coordinates(dim), (dim,))
    args = [_symbolic_argument(_flat_group(g), s) for g, s in zip(groups, shapes)]
    try:
        with np.errstate(all="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore")
            out = np.asarray(fn(x, *args), dtype=object)
        if out.size != 1 or out.ndim > 1:
            return None
        expr = sympy.sympify(out.reshape(-1)[0])
        if not isinstance(expr, sympy.Expr):
            return None
        compiled = SymbolicFunction(expr, dim, groups)
    except Exception:  # any failure means "not traceable"; the caller falls back
        return None
    # trust, but verify at points away from common singularities (0, 1, negatives)
    rng = np.random.default_rng(20240601)
    points = rng.uniform(0.15, 0.85, size=(4, dim))
    values = [rng.uniform(0.15, 0.85, size=(4,) + s) for s in shapes]
    try:
        with np.errstate(all="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore")
            expected = np.broadcast_to(np.asarray(fn(points, *values), dtype=float), (4,))
            got = compiled.value(points, *values)
    except Exception:
        return None
    if not np.allclose(expected, got, rtol=1e-10, atol=1e-12, equal_nan=True):
        return None
    return expr
