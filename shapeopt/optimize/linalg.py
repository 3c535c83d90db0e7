"""Linear-solver backends: the factorizations Newton preconditions its Krylov solves with.

A backend is a :class:`LinearSolver`: ``setup(A, low_rank=None)`` factors the symmetric
matrix ``A + rho U^T U`` — ``A`` sparse, ``low_rank = (U, rho)`` a few dense rows (the global
constraints' augmented-Lagrangian term, which would fill the sparse factor if formed) — and
returns a :class:`Factorization`: ``apply(r)`` solves with it, ``positive_definite`` says
whether the whole matrix is (``None``: the backend cannot tell), ``ok`` whether the
factorization succeeded.

Backends are looked up by name in :data:`LINEAR_SOLVERS` (``NewtonOptions.linear_solver``);
:func:`register_linear_solver` adds one, e.g. an algebraic-multigrid preconditioner or a
sparse Cholesky, without touching Newton::

    class MySolver(LinearSolver):
        name = "mine"

        def setup(self, A, low_rank=None):
            ...
            return Factorization(apply, positive_definite=None, size=A.shape[0])

    register_linear_solver(MySolver())
"""

from __future__ import annotations

import contextlib
import platform
import threading
import warnings
from typing import TYPE_CHECKING, Callable, ContextManager

import numpy as np
import scipy.linalg as sla
import scipy.sparse.linalg as spla

from ..errors import ParameterError

if TYPE_CHECKING:
    import scipy.sparse as sp

    from .._typing import FloatArray

__all__ = ["Factorization", "LinearSolver", "SuperLU", "Pardiso", "Auto", "AMG", "DenseSolver", "LINEAR_SOLVERS",
           "register_linear_solver", "get_linear_solver", "with_low_rank"]


class Factorization:
    """A factored matrix: ``apply(r)`` (also ``self(r)``) returns ``M^-1 r``.

    Attributes
    ----------
    ok : bool
        False when the backend could not factor the matrix (then ``apply`` must not be used).
    positive_definite : bool or None
        Whether the factored matrix is positive definite; None when the backend cannot tell.
    size : int
        Its order.
    """

    def __init__(
        self,
        apply: Callable[[FloatArray], FloatArray] | None = None,
        positive_definite: bool | None = None,
        size: int = 0,
        ok: bool = True,
    ) -> None:
        self._apply = apply
        self.positive_definite: bool | None = positive_definite
        self.size: int = int(size)
        self.ok: bool = bool(ok) and apply is not None

    def apply(self, r: FloatArray) -> FloatArray:
        return self._apply(r)  # type: ignore[misc]  # only called when ok

    def __call__(self, r: FloatArray) -> FloatArray:
        return self._apply(r)  # type: ignore[misc]

    @classmethod
    def failed(cls, size: int) -> Factorization:
        return cls(None, False, size, ok=False)


_openblas = None  # threadpoolctl's view of the loaded OpenBLAS libraries, found once


def openblas_on_one_thread() -> ContextManager[object]:
    """A context in which numpy's and scipy's OpenBLAS compute on one thread.  Newton's own
    BLAS work (dots, small batched products, SuperLU's triangular kernels) is no faster on
    more, and on a machine whose cores are busy an OpenBLAS pool of two threads made the
    draft confined solve 2.5 times slower (docs/speed-accuracy.md, *What MKL costs the
    install, and what it buys*).  Finding the libraries has a cost of its own, so it is done
    once (numpy's OpenBLAS is loaded before any solver exists)."""
    global _openblas
    if _openblas is None:
        from threadpoolctl import ThreadpoolController

        _openblas = ThreadpoolController().select(internal_api="openblas")
    return _openblas.limit(limits=1)


class LinearSolver:
    """Base of the backends: subclasses set ``name`` and implement :meth:`setup`."""

    name: str = "linear solver"

    def setup(self, A: sp.spmatrix, low_rank: tuple[FloatArray, float] | None = None) -> Factorization:
        """Factor ``A + rho U^T U`` (``low_rank = (U, rho)``, ``U`` dense ``(m, n)``);
        returns a :class:`Factorization`."""
        raise ParameterError(f"{type(self).__name__} does not implement setup(A, low_rank)")

    def threads(self) -> ContextManager[object]:
        """A context the solves with this backend's factorizations run best in (Newton
        enters it for each step): none by default."""
        return contextlib.nullcontext()

    def for_system(self, size: int, penalized_rows: int = 0) -> LinearSolver:
        """The backend that factors a Newton matrix of order ``size`` in which
        ``penalized_rows`` constraint rows are held by a large penalty: this one
        (:class:`Auto` chooses by both)."""
        return self

    def __repr__(self) -> str:
        return f"{type(self).__name__}()"


class SuperLU(LinearSolver):
    """Sparse LU (SuperLU, symmetric mode: a symmetric fill-reducing ordering, diagonal
    pivots) with the low-rank rows added exactly by the Woodbury identity (``m`` extra
    solves at factorization time).

    Definiteness: with diagonal pivots in a symmetric ordering, the signs of U's diagonal
    are the sparse part's inertia (:func:`with_low_rank` accounts for the low-rank rows).
    """

    name = "superlu"

    @staticmethod
    def _factorize(A):
        A = A.tocsc()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", spla.MatrixRankWarning)
            try:
                return spla.splu(A, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                                 options={"SymmetricMode": True})
            except RuntimeError:
                try:
                    return spla.splu(A)
                except RuntimeError:
                    return None

    def setup(self, A, low_rank=None):
        size = A.shape[0]
        lu = self._factorize(A)
        if lu is None:
            return Factorization.failed(size)
        symmetric_pivots = np.array_equal(lu.perm_r, lu.perm_c)
        pivots = lu.U.diagonal()
        negative = int(np.sum(pivots <= 0)) if np.all(np.isfinite(pivots)) else size
        # without symmetric pivots U's diagonal says nothing of the inertia: claim no definiteness
        return with_low_rank(lu.solve, negative if symmetric_pivots else max(negative, 1), size, low_rank)

    def threads(self):
        """numpy's and scipy's OpenBLAS held to one thread (:func:`openblas_on_one_thread`):
        SuperLU itself is single-threaded, and on busy cores a pool of two OpenBLAS threads
        cost the draft confined solve 13 s against 5 s."""
        return openblas_on_one_thread()


def with_low_rank(solve, negative, size, low_rank):
    """The :class:`Factorization` of ``A + rho U^T U`` from a solver of ``A`` (``solve``)
    and ``A``'s count of negative eigenvalues (``negative``; None: unknown), by the Woodbury
    identity (``m`` solves now, two small products per application).

    Definiteness follows from Haynsworth's inertia additivity:
    ``neg(A + rho U^T U) = neg(A) + neg(-I/rho - U A^-1 U^T) - m``.
    """
    if low_rank is None or not low_rank[0].shape[0]:
        return Factorization(solve, None if negative is None else negative == 0, size)
    U, rho = low_rank
    m = U.shape[0]
    W = solve(np.ascontiguousarray(U.T))
    S = np.eye(m) / rho + U @ W
    try:
        S_inv = np.linalg.inv(S)
    except np.linalg.LinAlgError:
        return Factorization.failed(size)
    if negative is not None:
        negative += int(np.sum(np.linalg.eigvalsh(-0.5 * (S + S.T)) < 0)) - m

    def apply(r):
        y = solve(r)
        return y - W @ (S_inv @ (U @ y))

    return Factorization(apply, None if negative is None else negative == 0, size)


class Pardiso(LinearSolver):
    """Intel MKL PARDISO (:mod:`shapeopt.optimize.pardiso`): supernodal symmetric-indefinite
    LDL^T with a nested-dissection ordering, multithreaded; its pivots give the inertia
    (definiteness is exact); low-rank rows by Woodbury as for :class:`SuperLU`.  Registered
    only where the MKL runtime loads (the ``mkl`` wheel), twice: ``"pardiso"`` in double
    precision and ``"pardiso-single"`` (``single=True``), which factors and solves in single
    precision: a solve costs less, and conjugate gradients correct its ~1e-6 relative error
    in an iteration or two, but on the confined study Newton took many more iterations with
    it, so it is an option, not the default (docs/optimization.md, docs/speed-accuracy.md)."""

    name = "pardiso"

    def __init__(self, single: bool = False) -> None:
        self.single = bool(single)
        self.name = "pardiso-single" if self.single else "pardiso"
        # PARDISO's analysis of the last pattern factored, per thread: two solves in threads
        # (a dask worker's) must not share one PARDISO handle
        self._local = threading.local()

    def setup(self, A, low_rank=None):
        from .pardiso import PardisoFactor

        size = A.shape[0]
        if not np.all(np.isfinite(A.data)):
            return Factorization.failed(size)
        # the last pattern's analysis is reused while matrices keep its pattern
        factor = PardisoFactor(A, single=self.single, analysis=getattr(self._local, "analysis", None))
        self._local.analysis = factor.analysis
        if not factor.ok:
            return Factorization.failed(size)
        # a perturbed (numerically zero) pivot is counted as negative: not definite
        negative = factor.negative + factor.perturbed
        return with_low_rank(factor.solve, negative, size, low_rank)

    def threads(self):
        """OpenBLAS (numpy's BLAS) held to one thread.  After a call, MKL's OpenMP threads and
        OpenBLAS's threads both keep spinning for a while; in a Krylov loop, which
        alternates PARDISO solves with numpy vector work, each pool then waits for cores
        the other is spinning on, and on two cores a solve took much longer.
        numpy's BLAS work in a Newton step (dots, small batched products) is no slower on
        one thread (:func:`openblas_on_one_thread`; the measurements: docs/speed-accuracy.md)."""
        return openblas_on_one_thread()


class Auto(LinearSolver):
    """The default: :class:`SuperLU` below :attr:`threshold` unknowns (where factoring costs
    less than PARDISO's analysis and threads; ``benchmarks/bench_linear_solvers.py``),
    :class:`Pardiso` from there where it is installed, and :class:`AMG` from
    :attr:`multigrid_threshold` where pyamg is.  Inside Newton on the default confined case
    PARDISO's exact factor is the cheaper preconditioner on the smaller meshes, multigrid on
    the larger ones (in less memory), and only multigrid solved the finest ones, where
    PARDISO's fill outgrew the memory (the measurements: docs/speed-accuracy.md).

    A Newton matrix with constraint rows held by a large penalty (contacts on faces and
    edges: ``rho J^T J``, ``rho`` about 1e6 times the Hessian's scale) is factored by PARDISO
    up to :attr:`penalized_multigrid_threshold` unknowns instead (:meth:`for_system`): a
    multigrid V-cycle of such a matrix is no approximate inverse (on the nested level 2 of
    the 6-bead scene with surface contact, ``|A M r - r| / |r|`` was 5 for random ``r``), and
    Newton's CG then stops at its cap every step and the solve crawls."""

    name = "auto"
    threshold = 3000
    large = "pardiso"  # the backend from the threshold up, where it is registered
    multigrid_threshold = 40_000
    multigrid = "amg"  # the backend from multigrid_threshold up, where it is registered
    #: where a matrix with penalized rows goes to multigrid after all: PARDISO's run would
    #: need some 8 GB there (1.8 GB peak measured at 5·10^4 unknowns, and a nested-dissection
    #: factor of a 3D mesh grows like unknowns^(4/3))
    penalized_multigrid_threshold = 150_000
    _warned_penalized = False  # the multigrid warning of for_system is given once per Auto instance

    def choose(self, size):
        """The backend used for a matrix of order ``size``.  Where the one this size calls
        for is missing though shapeopt depends on it here (pyamg; the mkl wheel on x86-64),
        the next one down is used and a :class:`~shapeopt.ShapeOptWarning` says so, once."""
        if size >= self.multigrid_threshold:
            if self.multigrid in LINEAR_SOLVERS:
                return LINEAR_SOLVERS[self.multigrid]
            _missing_backend(self.multigrid, size)
        if size >= self.threshold:
            if self.large in LINEAR_SOLVERS:
                return LINEAR_SOLVERS[self.large]
            _missing_backend(self.large, size)
        return LINEAR_SOLVERS["superlu"]

    def setup(self, A, low_rank=None):
        return self.choose(A.shape[0]).setup(A, low_rank)

    def for_system(self, size, penalized_rows=0):
        """:meth:`choose`, except that a matrix with penalized rows is factored by PARDISO
        below :attr:`penalized_multigrid_threshold` where it is registered; above, multigrid
        is used and a :class:`~shapeopt.ShapeOptWarning` says, once, what that costs."""
        backend = self.choose(size)
        if not penalized_rows or backend is not LINEAR_SOLVERS.get(self.multigrid):
            return backend
        if size < self.penalized_multigrid_threshold and self.large in LINEAR_SOLVERS:
            return LINEAR_SOLVERS[self.large]
        if not self._warned_penalized:
            self._warned_penalized = True
            from .fallbacks import warn_fallback

            warn_fallback(f"linear_solver='auto' preconditions a Newton matrix of {size} unknowns with "
                          f"{penalized_rows} penalized constraint rows (contacts on faces or edges) by multigrid, "
                          f"whose V-cycles approximate such a matrix poorly: Newton may take many more iterations. "
                          f"To avoid this, hold contacts at vertices (contact='vertices'), use a coarser mesh, or "
                          f"choose linear_solver='pardiso' if the machine has the memory for its factor")
        return backend

    def threads(self):
        """numpy's and scipy's OpenBLAS held to one thread (:func:`openblas_on_one_thread`),
        as PARDISO and SuperLU hold it, whether MKL is installed or not."""
        return openblas_on_one_thread()


#: backend name -> (the package that provides it, whether shapeopt depends on it on this machine)
_BACKEND_PACKAGES = {
    "amg": ("pyamg", True),
    "pardiso": ("the mkl wheel", platform.machine().lower() in ("x86_64", "amd64")),
}
_announced_missing: set[str] = set()


def _missing_backend(name, size):
    """Warn, once per backend, that ``"auto"`` could not use ``name`` for ``size`` unknowns
    because its package is missing where it should be installed (elsewhere it is no fault:
    ``"auto"`` documents that it uses what is installed)."""
    package, expected = _BACKEND_PACKAGES.get(name, (None, True))
    if not expected or name in _announced_missing:
        return
    _announced_missing.add(name)
    from .fallbacks import warn_fallback

    where = f"install {package}" if package else f"register a backend named {name!r}"
    registered = ", ".join(repr(n) for n in LINEAR_SOLVERS if n != "auto")
    warn_fallback(f"linear_solver='auto' would factor systems of {size} unknowns with {name!r}, which is not "
                  f"available here, and uses a slower backend instead. To avoid this, {where}, or choose a "
                  f"backend yourself (linear_solver= one of {registered})")


class AMG(LinearSolver):
    """Algebraic multigrid (pyamg's smoothed aggregation) as the preconditioner: one V-cycle
    per application instead of a factorization.  Its setup and each cycle cost time and memory
    in proportion to the matrix, where a sparse factorization of a 3D mesh's matrix fills in
    (PARDISO's time and memory grow faster than the matrix: docs/speed-accuracy.md).

    The unknowns are aggregated in blocks of ``block_size``: the coordinates of one vertex in
    shapeopt's vertex-major layout.  ``None`` (the default) finds it from the matrix: 3 or 2
    when nearly every stored entry lies in full blocks of that size (each vertex's coordinates
    couple with each other's), else 1.  On a swollen gel's matrix CG then converges in about
    as many iterations on every mesh size, and in a fraction of those of scalar aggregation
    (docs/speed-accuracy.md).  With its symmetric smoothing a V-cycle is a symmetric positive
    definite operator for a positive definite matrix, so CG may use it; it says nothing of the
    inertia (``positive_definite`` is None: Newton's CG finds negative curvature itself).
    Low-rank rows by Woodbury, as for :class:`SuperLU`.  Registered where ``pyamg`` imports (a
    dependency of shapeopt)."""

    name = "amg"

    def __init__(self, block_size: int | None = None, max_coarse: int = 500) -> None:
        self.block_size = None if block_size is None else int(block_size)
        self.max_coarse = int(max_coarse)

    @staticmethod
    def blocked(A, block_size=None):
        """``A`` as the matrix pyamg aggregates: BSR in blocks of ``block_size`` (found from
        the pattern when None) or CSR."""
        size = A.shape[0]
        for b in (3, 2) if block_size is None else (block_size,):
            if b > 1 and size % b == 0:
                bsr = A.tobsr(blocksize=(b, b))
                if block_size is not None or bsr.data.size <= 1.1 * A.nnz:
                    return bsr
        return A

    def setup(self, A, low_rank=None):
        import pyamg

        size = A.shape[0]
        A = A.tocsr()
        if not np.all(np.isfinite(A.data)):
            return Factorization.failed(size)
        matrix = self.blocked(A, self.block_size)
        try:
            hierarchy = pyamg.smoothed_aggregation_solver(matrix, symmetry="symmetric", max_coarse=self.max_coarse)
        except (ValueError, np.linalg.LinAlgError):
            return Factorization.failed(size)
        cycle = hierarchy.aspreconditioner(cycle="V")
        return with_low_rank(lambda r: cycle @ r, None, size, low_rank)  # (@: one cycle per column)

    def __repr__(self) -> str:
        return f"AMG(block_size={self.block_size}, max_coarse={self.max_coarse})"


class DenseSolver(LinearSolver):
    """Dense Cholesky (LU where the matrix is indefinite) of the whole matrix: exact
    definiteness, no fill-in worries, ``O(n^3)`` — for small systems and for checking
    the sparse backends against."""

    name = "dense"

    @staticmethod
    def _cholesky(M):
        """The Cholesky factor, or None where ``M`` is not positive definite."""
        try:
            return sla.cho_factor(M)
        except np.linalg.LinAlgError:
            return None

    def setup(self, A, low_rank=None):
        M = A.toarray() if hasattr(A, "toarray") else np.array(A, dtype=float)
        if low_rank is not None and low_rank[0].shape[0]:
            U, rho = low_rank
            M = M + rho * (U.T @ U)
        size = M.shape[0]
        if not np.all(np.isfinite(M)):
            return Factorization.failed(size)
        cholesky = self._cholesky(M)
        if cholesky is not None:
            return Factorization(lambda r: sla.cho_solve(cholesky, r), True, size)
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", sla.LinAlgWarning)
                factor = sla.lu_factor(M)
        except (ValueError, np.linalg.LinAlgError):
            return Factorization.failed(size)
        if not np.all(np.isfinite(factor[0])) or np.any(np.diag(factor[0]) == 0):
            return Factorization.failed(size)
        return Factorization(lambda r: sla.lu_solve(factor, r), False, size)


#: name -> backend instance
LINEAR_SOLVERS: dict[str, LinearSolver] = {}


def register_linear_solver(solver: LinearSolver) -> LinearSolver:
    """Make a :class:`LinearSolver` instance available by its ``name``; returns it."""
    if not isinstance(solver, LinearSolver):
        raise ParameterError(f"register_linear_solver needs a LinearSolver instance, got {type(solver).__name__}")
    LINEAR_SOLVERS[solver.name] = solver
    return solver


#: backends shapeopt registers only where their package is installed: name -> how to install it
_OPTIONAL_BACKENDS = {
    "pardiso": "the MKL runtime: pip install mkl (x86-64 only)",
    "pardiso-single": "the MKL runtime: pip install mkl (x86-64 only)",
    "amg": "pyamg: pip install pyamg",
}


def get_linear_solver(solver: str | LinearSolver) -> LinearSolver:
    """A backend from its name or itself.  A backend asked for by name whose package is not
    installed here (``"pardiso"`` without MKL) is an error that says how to install it: it is
    never replaced by another one."""
    if isinstance(solver, LinearSolver):
        return solver
    try:
        return LINEAR_SOLVERS[solver]
    except (KeyError, TypeError):
        registered = ", ".join(n for n in LINEAR_SOLVERS)
        if isinstance(solver, str) and solver in _OPTIONAL_BACKENDS:
            raise ParameterError(f"linear solver {solver!r} is not available here: it needs "
                                 f"{_OPTIONAL_BACKENDS[solver]}. Install that, or choose one of the registered "
                                 f"backends: {registered}") from None
        raise ParameterError(f"unknown linear solver {solver!r}; registered: {registered} "
                             "(or pass a LinearSolver instance)") from None


register_linear_solver(SuperLU())
register_linear_solver(DenseSolver())
register_linear_solver(Auto())


def _register_pardiso():
    from .pardiso import load_mkl

    if load_mkl() is not None:
        register_linear_solver(Pardiso())
        register_linear_solver(Pardiso(single=True))


def _register_amg():
    try:
        import pyamg  # noqa: F401
    except ImportError:
        return
    register_linear_solver(AMG())


_register_pardiso()
_register_amg()
