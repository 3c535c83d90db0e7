"""What the vertex potentials share: a user's callable or expression turned into point
functions ``f(points)`` on ``(n, dim)`` arrays, their outputs checked for shape, and central
differences where no exact derivative is known."""

from __future__ import annotations

import numpy as np

from shapeopt import symbolic
from shapeopt.errors import FunctionalError, ParameterError

__all__ = ["EPS", "takes_points", "as_points_function", "broadcast_values", "vector_components",
           "matrix_components", "quiet", "NumericPoint", "is_number"]

EPS = np.finfo(float).eps


def takes_points(fn):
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


def as_points_function(fn):
    """A user callable as a function of points ``(n, dim)``: ``f(points)`` as is,
    ``f(x, y, z)`` with one coordinate array per argument."""
    if takes_points(fn):
        return fn
    return lambda P: fn(*(P[:, i] for i in range(P.shape[1])))


def broadcast_values(out, n, what):
    arr = np.asarray(out, dtype=float)
    if arr.shape == (n,):
        return arr
    if arr.ndim == 0:
        return np.full(n, float(arr))
    arr = arr.reshape(-1) if arr.size == n else arr
    if arr.shape != (n,):
        raise FunctionalError(f"the {what} returned shape {np.shape(out)}; expected ({n},) for {n} points")
    return arr


def vector_components(out, n, dim, what):
    """A user gradient's output as ``(n, dim)``: a sequence of ``dim`` components (each an
    array or a number), or an array ``(n, dim)`` (or ``(dim, n)``)."""
    if isinstance(out, (list, tuple)):
        if len(out) != dim:
            raise FunctionalError(f"the {what} returned {len(out)} components; the mesh is {dim}-dimensional")
        return np.stack([broadcast_values(c, n, what) for c in out], axis=1)
    arr = np.asarray(out, dtype=float)
    if arr.shape == (n, dim):
        return arr
    if arr.shape == (dim, n):
        return arr.T.copy()
    if arr.shape == (dim,):
        return np.broadcast_to(arr, (n, dim)).copy()
    raise FunctionalError(f"the {what} returned shape {arr.shape}; expected ({n}, {dim}) or {dim} components")


def matrix_components(out, n, dim):
    """A user Hessian's output as ``(n, dim, dim)``."""
    arr = np.asarray(out, dtype=float)
    if arr.shape == (n, dim, dim):
        return arr
    return arr.reshape(n, dim, dim)


def quiet(fn):
    """``fn`` with floating-point warnings silenced.  Line searches evaluate a traced or
    differenced potential outside its domain; the optimizer rejects such steps on the NaN,
    so the warnings say nothing.  Point functions given in full run as given."""

    def quiet(P):
        with np.errstate(all="ignore"):
            return fn(P)

    return quiet


class NumericPoint:
    """Value, gradient and Hessian of a point function by central differences."""

    def __init__(self, value):
        self.value = value

    @staticmethod
    def _steps(P, power):
        return (EPS ** power) * np.maximum(1.0, np.abs(P))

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


def is_number(obj):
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
