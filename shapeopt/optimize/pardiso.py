"""Intel MKL PARDISO as a linear-solver backend: a multithreaded supernodal LDL^T factorization
with a nested-dissection (METIS) ordering, whose pivots give the matrix's inertia.

The library comes from the ``mkl`` wheel (``pip install mkl``; a dependency of shapeopt on
x86-64), loaded with ctypes: no compiler, no system package.  Where it cannot be loaded,
:func:`load_mkl` returns None and :data:`~shapeopt.optimize.linalg.LINEAR_SOLVERS` has no
``"pardiso"``; ``"auto"`` then uses SuperLU (with a warning on x86-64, where the wheel should
be installed), and naming ``"pardiso"`` is an error that says to install it.

Why it is the default on large systems, and worth about half of an install (0.97 of 2.03 GB):
the Newton matrices of a tetrahedral mesh fill in like any 3D stiffness matrix; SuperLU's
minimum-degree ordering and single-threaded left-looking LU cost far more than PARDISO's
factorization, and the more the finer the mesh.  On the publication preset the confined solve
took 5.5 times as long with SuperLU, in 3.4 times the memory; multigrid, QDLDL and CHOLMOD
did worse or could not factor its matrices (``benchmarks/bench_linear_solvers.py``; the
figures in docs/speed-accuracy.md, *What MKL costs the install, and what it buys*).
"""

import ctypes
import ctypes.util
import glob
import os
import sys
import weakref

import numpy as np
import scipy.sparse as sp

__all__ = ["load_mkl", "PardisoAnalysis", "PardisoFactor"]

# matrix type: real symmetric indefinite (Bunch-Kaufman pivoting), so one factorization both
# solves and tells whether the matrix is positive definite
_REAL_SYMMETRIC_INDEFINITE = -2
_ANALYSIS, _FACTOR, _SOLVE, _RELEASE_FACTOR, _RELEASE = 11, 22, 33, 0, -1

_mkl = None
_tried = False


def _candidates():
    name = ctypes.util.find_library("mkl_rt")
    if os.environ.get("SHAPEOPT_MKL_RT"):
        yield os.environ["SHAPEOPT_MKL_RT"]
    if name:
        yield name
    for prefix in dict.fromkeys((sys.prefix, sys.base_prefix)):
        yield from sorted(glob.glob(os.path.join(prefix, "lib", "libmkl_rt.so*")), key=len)
        yield from sorted(glob.glob(os.path.join(prefix, "Library", "bin", "mkl_rt*.dll")), key=len)


def load_mkl():
    """The MKL runtime library (``mkl_rt``) with PARDISO, or None where it is not installed.
    ``SHAPEOPT_MKL_RT`` names a library file explicitly."""
    global _mkl, _tried
    if not _tried:
        _tried = True
        for path in _candidates():
            try:
                library = ctypes.CDLL(path)
                library.pardiso  # noqa: B018 (the symbol must exist)
            except (OSError, AttributeError):
                continue
            library.pardiso.restype = None
            _mkl = library
            break
    return _mkl


TWO_LEVEL_FROM = 30_000
"""Unknowns from which PARDISO factors with its two-level algorithm (``iparm[23] = 1``)."""


def _iparm(single=False, threads=1, n=0):
    """PARDISO's control parameters (1-based numbering in its manual; 0-based here) for an
    ``n x n`` matrix; ``threads``: the OpenMP threads its computation is fixed to (its CNR
    mode)."""
    iparm = np.zeros(64, dtype=np.int32)
    iparm[0] = 1  # these values, not the defaults
    iparm[1] = 2  # nested-dissection ordering (METIS)
    iparm[9] = 8  # perturb pivots smaller than 1e-8 * |A| (counted in iparm[13])
    iparm[10] = 0  # no scaling, no matching: symmetric pivoting keeps the inertia exact
    iparm[12] = 0
    iparm[17] = -1  # report the factor's non-zeros
    iparm[20] = 1  # Bunch-Kaufman 1x1 and 2x2 pivots
    iparm[27] = 1 if single else 0  # the matrix, right-hand sides and solutions in single precision
    # conditional numerical reproducibility on this many threads: without it the parallel
    # factorization sums in whatever order its threads finish, so a Newton solve's iterates,
    # iteration count and c differed from run to run; with it, every run is the same
    iparm[33] = max(int(threads), 1)
    # in that mode the classic factorization's solves slow down with size; inside Newton it
    # is still the faster below TWO_LEVEL_FROM unknowns, the two-level factorization above
    # (the measurements: docs/speed-accuracy.md)
    iparm[23] = 1 if n >= TWO_LEVEL_FROM else 0
    iparm[34] = 1  # zero-based indices
    return iparm


def _upper_storage(A):
    """The upper triangle of symmetric ``A`` as PARDISO stores it: CSR, sorted, every diagonal
    entry present (even a zero one)."""
    upper = sp.triu(sp.csr_matrix(A), format="csr")
    upper.sum_duplicates()
    upper.sort_indices()
    if np.any(upper.diagonal() == 0):
        upper = _with_explicit_diagonal(upper)
    return upper


def _pardiso(library, pt, maxfct, mnum, phase, n, data, indptr, indices, perm, nrhs, iparm, b, x):
    error = ctypes.c_int32(0)
    int_p = ctypes.POINTER(ctypes.c_int32)
    library.pardiso(
        pt.ctypes.data_as(ctypes.POINTER(ctypes.c_int64)),
        ctypes.byref(ctypes.c_int32(maxfct)), ctypes.byref(ctypes.c_int32(mnum)),
        ctypes.byref(ctypes.c_int32(_REAL_SYMMETRIC_INDEFINITE)), ctypes.byref(ctypes.c_int32(phase)),
        ctypes.byref(ctypes.c_int32(n)),
        ctypes.c_void_p(data.ctypes.data), indptr.ctypes.data_as(int_p), indices.ctypes.data_as(int_p),
        perm.ctypes.data_as(int_p), ctypes.byref(ctypes.c_int32(nrhs)), iparm.ctypes.data_as(int_p),
        ctypes.byref(ctypes.c_int32(0)),  # no messages
        ctypes.c_void_p(b.ctypes.data), ctypes.c_void_p(x.ctypes.data), ctypes.byref(error))
    return int(error.value)


class PardisoAnalysis:
    """PARDISO's fill-reducing ordering and symbolic factorization of one sparsity pattern,
    shared by up to :attr:`MAX_FACTORS` numerical factorizations of matrices with that pattern
    (PARDISO's ``maxfct`` / ``mnum``).

    Newton factors many matrices on one pattern (the exact Hessian and its convex model, point
    after point, while the held rows stay the same); the analysis was a large share of every
    factorization (docs/speed-accuracy.md) and is now done once per pattern.
    """

    #: numerical factorizations one analysis holds at once
    MAX_FACTORS = 4

    def __init__(self, upper, library=None, single=False):
        self._mkl = library or load_mkl()
        self.single = bool(single)
        self.dtype = np.float32 if single else np.float64
        self.n = n = upper.shape[0]
        self.indptr = np.ascontiguousarray(upper.indptr, dtype=np.int32)
        self.indices = np.ascontiguousarray(upper.indices, dtype=np.int32)
        self.pt = np.zeros(64, dtype=np.int64)
        self.iparm = _iparm(self.single, _max_threads(self._mkl), n)
        self.perm = np.zeros(max(n, 1), dtype=np.int32)
        self.free = list(range(1, self.MAX_FACTORS + 1))
        data = np.ascontiguousarray(upper.data, dtype=self.dtype)
        self.error = self.call(1, _ANALYSIS, data, np.zeros(max(n, 1), self.dtype),
                               np.zeros(max(n, 1), self.dtype), self.iparm)
        self.ok = self.error == 0
        # the analysis and every factor live in MKL's memory until released
        self._finalizer = weakref.finalize(self, _release, self._mkl, self.pt, self.iparm.copy(), n,
                                           self.MAX_FACTORS)

    def call(self, mnum, phase, data, b, x, iparm, nrhs=1):
        assert data.dtype == b.dtype == x.dtype == self.dtype
        return _pardiso(self._mkl, self.pt, self.MAX_FACTORS, mnum, phase, self.n, data, self.indptr,
                        self.indices, self.perm, nrhs, iparm, b, x)

    def matches(self, upper):
        """Whether ``upper`` (PARDISO's storage of a matrix) has this analysis's pattern."""
        return (upper.shape[0] == self.n and np.array_equal(upper.indptr, self.indptr)
                and np.array_equal(upper.indices, self.indices))

    def release_factor(self, mnum):
        """Free factor ``mnum``'s memory and its slot."""
        dummy = np.zeros(1, self.dtype)
        self.call(mnum, _RELEASE_FACTOR, dummy, dummy, dummy, self.iparm.copy())
        self.free.append(mnum)


class PardisoFactor:
    """The LDL^T factorization of one symmetric sparse matrix (its upper triangle is passed).

    ``analysis``: a :class:`PardisoAnalysis` to reuse when the matrix has its pattern and it
    has a free slot (a new one is made otherwise; :attr:`analysis` is the one used).

    Attributes
    ----------
    ok : bool
        Whether PARDISO factored it (``error`` holds its code otherwise).
    positive, negative, perturbed : int
        The inertia PARDISO reports: positive and negative pivots, and pivots it had to
        perturb (a numerically singular matrix).
    factor_nonzeros : int

    With ``single=True`` the factorization is computed and applied in single precision: half
    the memory traffic of a solve and about two thirds of the factorization's time, for
    solutions accurate to ~1e-6 relative (a preconditioner's job; the inertia still comes
    from its pivots).
    """

    def __init__(self, A, library=None, single=False, analysis=None):
        upper = _upper_storage(A)
        n = upper.shape[0]
        self.n = n
        self.single = bool(single)
        if not (analysis is not None and analysis.ok and analysis.single == self.single and analysis.free
                and analysis.matches(upper)):
            analysis = PardisoAnalysis(upper, library, single)
        self.analysis = analysis
        self._dtype = analysis.dtype
        self._data = np.ascontiguousarray(upper.data, dtype=self._dtype)
        self._iparm = analysis.iparm.copy()
        self.ok = analysis.ok
        self.error = analysis.error
        self.positive = self.negative = self.perturbed = self.factor_nonzeros = 0
        if not self.ok:
            return
        self._mnum = analysis.free.pop(0)
        zeros = np.zeros(max(n, 1), self._dtype)
        self.error = analysis.call(self._mnum, _FACTOR, self._data, zeros, zeros.copy(), self._iparm)
        self.ok = self.error == 0
        self.positive = int(self._iparm[21])
        self.negative = int(self._iparm[22])
        self.perturbed = int(self._iparm[13])
        self.factor_nonzeros = int(self._iparm[17])
        # the factor's memory and slot go back to the analysis with this object
        self._finalizer = weakref.finalize(self, analysis.release_factor, self._mnum)

    @property
    def positive_definite(self):
        return self.ok and self.negative == 0 and self.perturbed == 0 and self.positive == self.n

    def solve(self, r):
        """``A^-1 r`` for a vector ``(n,)`` or a block of columns ``(n, k)``."""
        r = np.asarray(r)
        b = np.asfortranarray(r, dtype=self._dtype)  # columns of a block are contiguous for PARDISO
        x = np.zeros_like(b)
        nrhs = 1 if r.ndim == 1 else r.shape[1]
        error = self.analysis.call(self._mnum, _SOLVE, self._data, b, x, self._iparm, nrhs)
        if error:
            raise ArithmeticError(f"PARDISO solve failed (error {error})")
        return np.ascontiguousarray(x, dtype=np.float64)


def _max_threads(library):
    """The OpenMP threads MKL computes on (``mkl_get_max_threads``; 1 if it cannot say)."""
    try:
        get = library.MKL_Get_Max_Threads
    except AttributeError:
        return 1
    get.restype = ctypes.c_int
    return max(int(get()), 1)


def _with_explicit_diagonal(upper):
    """``upper`` with a stored (possibly zero) entry on every diagonal position."""
    n = upper.shape[0]
    coo = upper.tocoo()
    has = np.zeros(n, dtype=bool)
    has[coo.row[coo.row == coo.col]] = True
    rows = np.concatenate([coo.row, np.flatnonzero(~has)])
    cols = np.concatenate([coo.col, np.flatnonzero(~has)])
    data = np.concatenate([coo.data, np.zeros(int((~has).sum()))])
    order = np.lexsort((cols, rows))
    indptr = np.zeros(n + 1, dtype=np.int64)
    np.add.at(indptr, rows + 1, 1)
    return sp.csr_matrix((data[order], cols[order], np.cumsum(indptr)), shape=(n, n))


def _release(library, pt, iparm, n, maxfct=1):
    if library is None or not np.any(pt):
        return
    dummy = np.zeros(1)
    ids = np.zeros(1, dtype=np.int32)
    _pardiso(library, pt, maxfct, 1, _RELEASE, n, dummy, ids, ids, ids, 1, iparm, dummy, dummy)
