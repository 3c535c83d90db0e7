"""``PairwisePotential``: a function of the distance between every pair of vertices."""

from __future__ import annotations

import warnings
from typing import TYPE_CHECKING, Any, Callable

import numpy as np
from numpy.typing import NDArray

from shapeopt import symbolic
from shapeopt.errors import FunctionalError, ParameterError, SelectionError, ShapeOptWarning
from shapeopt.functionals import assemble
from shapeopt.functionals.base import Functional
from shapeopt.resources import require_memory

from .callables import EPS, broadcast_values

if TYPE_CHECKING:
    import scipy.sparse as sp

    from shapeopt.mesh import Mesh
    from shapeopt.selection import Selection

__all__ = ["PairwisePotential"]


class _RadialFunction:
    """phi(r), phi'(r), phi''(r) from a callable or a one-symbol sympy expression."""

    def __init__(self, potential, derivative, second_derivative, owner):
        import sympy

        self.potential = potential
        expr = None
        if callable(potential) and not symbolic.is_expression(potential):
            expr = self._trace(potential)
            self.value = lambda r: broadcast_values(potential(r), r.shape[0], "potential")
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
            make = lambda f: (lambda x: broadcast_values(f(x), x.shape[0], "potential"))  # noqa: E731
            if not callable(potential) or symbolic.is_expression(potential):
                self.value = make(compiled[0])
            exact_d1, exact_d2 = make(compiled[1]), make(compiled[2])
        self.expr = expr
        if derivative is not None:
            if not callable(derivative):
                raise ParameterError(f"{owner}: derivative must be a callable phi'(r), got {derivative!r}")
            self.derivative = lambda x: broadcast_values(derivative(x), x.shape[0], "derivative")
        elif expr is not None:
            self.derivative = exact_d1
        else:
            warnings.warn(
                f"{owner}: the potential {getattr(potential, '__name__', potential)!r} cannot be traced with sympy "
                "and has no derivative=: using central differences; pass derivative= or a sympy expression",
                ShapeOptWarning, stacklevel=4)
            self.derivative = lambda x: self._central(self.value, x)
        if second_derivative is not None:
            self.second = lambda x: broadcast_values(second_derivative(x), x.shape[0], "second derivative")
        elif expr is not None and derivative is None:
            self.second = exact_d2
        else:
            self.second = lambda x: self._central(self.derivative, x)

    @staticmethod
    def _central(f, r):
        h = EPS ** (1 / 3) * np.maximum(1.0, np.abs(r))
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


#: bytes per pair of the pair list and its geometry (ids, difference vector, distance, the
#: energy or force), an upper estimate
PAIR_BYTES = 150
#: peak bytes per pair while the Hessian is assembled in 3D (the 6 x 6 block, its sparse
#: triplets and their conversion), an upper estimate
HESSIAN_BYTES_PER_PAIR = 2200


def _upper_pairs(n):
    """``(i, j)`` of every pair ``i < j < n`` in row order, in memory linear in the pairs
    (``np.triu_indices`` builds an ``n x n`` mask first)."""
    counts = np.arange(n - 1, -1, -1, dtype=np.int64)  # row i has n - 1 - i partners
    i = np.repeat(np.arange(n, dtype=np.int64), counts)
    starts = np.cumsum(counts) - counts
    j = np.arange(i.size, dtype=np.int64) - np.repeat(starts, counts) + i + 1
    return i, j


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
        cutoff — pick a cutoff where ``phi`` is negligible, or shift it yourself.  Default:
        all pairs (memory ``O(N^2)``, about 150 bytes per pair and 2.2 kB per pair while the
        Hessian is assembled: fine up to a few thousand vertices; a size this machine cannot
        hold raises :class:`~shapeopt.errors.InsufficientMemoryError` with the estimate before
        allocating).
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
            n = ids.size
            require_memory(n * (n - 1) / 2 * PAIR_BYTES, f"PairwisePotential on all pairs of {n:,} vertices",
                           "give a cutoff (PairwisePotential(phi, cutoff=...): pairs found with a KD-tree), "
                           "or fewer vertices")
            i, j = _upper_pairs(n)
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
        require_memory(r.size * HESSIAN_BYTES_PER_PAIR * (dim / 3) ** 2,
                       f"PairwisePotential's Hessian of {r.size:,} pairs",
                       "give a smaller cutoff, fewer vertices, or a method without Hessians (lbfgs)")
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
