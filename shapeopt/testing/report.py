"""The contract every functional and every constraint keeps, checked by one call.

:func:`check_functional` and :func:`check_constraint` run, on a mesh you give, every check
shapeopt's own test of its registered functionals runs (derivatives against central
differences, shapes, symmetry, selections, pickling, the input left untouched), so a plugin's
test suite gets the same contract in one line::

    from shapeopt.testing import check_functional

    def test_the_contract():
        check_functional(MyEnergy(2.0), small_random_mesh())

Like numpy's ``assert_*`` functions they raise ``AssertionError`` when a check fails: one
error naming every failed check with its numbers, so the first run of a new functional shows
all that is wrong at once.  When every check passes they return the :class:`ContractReport`
of what was checked and measured (print it to see the numbers).  Tolerances are keyword
arguments.  Check on a small mesh with no symmetry (``random_perturbation``): errors cancel
on a symmetric one.
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass, field
from typing import Any, Iterator

import numpy as np

__all__ = ["ContractReport", "record_matrix", "pickling_failure", "DENSE_EIGENVALUES_UP_TO"]

#: the largest matrix whose eigenvalues the convex-model check computes densely
DENSE_EIGENVALUES_UP_TO = 3000


@dataclass
class ContractReport:
    """What a contract check measured.

    Attributes
    ----------
    subject : str
        The functional or constraint checked.
    checks : dict
        Name of each check that ran -> what it measured (a relative error, or True).
    problems : list of str
        One line per failed check, naming it, with its numbers.
    skipped : dict
        Name of each check that does not apply -> why (no Hessian, no fields...).
    """

    subject: str
    checks: dict[str, Any] = field(default_factory=dict)
    problems: list[str] = field(default_factory=list)
    skipped: dict[str, str] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        """Whether every check that ran passed."""
        return not self.problems

    def assert_ok(self) -> ContractReport:
        """Raise ``AssertionError`` listing the failed checks; returns the report otherwise."""
        if self.problems:
            lines = "\n".join(f"  - {problem}" for problem in self.problems)
            raise AssertionError(f"{self.subject} breaks the contract in {len(self.problems)} check(s):\n{lines}")
        return self

    def __str__(self) -> str:
        lines = [f"{self.subject}: {len(self.checks)} checks, {len(self.problems)} failed, {len(self.skipped)} skipped"]
        for name, value in self.checks.items():
            lines.append(f"  {name:<48} {value:.3g}" if isinstance(value, float) else f"  {name:<48} {value}")
        lines += [f"  - {problem}" for problem in self.problems]
        lines += [f"  skipped {name}: {why}" for name, why in self.skipped.items()]
        return "\n".join(lines)

    # -- recording ------------------------------------------------------------------------
    def fail(self, name: str, message: str) -> None:
        self.checks[name] = False
        self.problems.append(f"{name}: {message}")

    def require(self, name: str, condition: bool, message: str) -> None:
        """Record the check ``name``: passed when ``condition`` holds, else ``message``."""
        if condition:
            self.checks[name] = True
        else:
            self.fail(name, message)

    def error_below(self, name: str, error: float, tol: float) -> None:
        """Record a relative ``error`` that must not exceed ``tol``."""
        self.checks[name] = float(error)
        if not error <= tol:  # (NaN fails)
            self.problems.append(f"{name}: relative error {error:.3g} exceeds the tolerance {tol:g}")

    @contextlib.contextmanager
    def guard(self, name: str) -> Iterator[None]:
        """Run a check's code: an exception it raises fails the check, the others still run."""
        try:
            yield
        except Exception as exc:  # a broken kernel is a finding, reported with the rest
            self.fail(name, f"raised {type(exc).__name__}: {exc}")


def matrix_problems(H: Any, n: int, symmetry_tol: float) -> tuple[str | None, float]:
    """``(what is wrong with the shape, relative asymmetry)`` of a sparse ``(n, n)`` matrix."""
    import scipy.sparse as sp

    if not sp.issparse(H) or H.shape != (n, n):
        got = f"{type(H).__name__} {getattr(H, 'shape', '')}"
        return f"must be a scipy.sparse matrix of shape ({n}, {n}), got {got}", 0.0
    H = H.tocsr()
    scale = float(abs(H).max()) if H.nnz else 0.0
    asymmetry = float(abs(H - H.T).max()) / scale if scale > 0 else 0.0
    if not np.all(np.isfinite(H.data)):
        return "has entries that are not finite", asymmetry
    return None, asymmetry


def record_matrix(report: ContractReport, name: str, H: Any, n: int, symmetry_tol: float) -> bool:
    """Record the shape and symmetry checks of the matrix ``name``; whether its shape is right."""
    wrong, asymmetry = matrix_problems(H, n, symmetry_tol)
    report.require(f"{name} shape", wrong is None, f"{name} {wrong}")
    if wrong is None:
        report.error_below(f"{name} symmetric", asymmetry, symmetry_tol)
    return wrong is None


def pickling_failure(kind: str, exc: Exception) -> str:
    return (f"cannot be pickled ({type(exc).__name__}: {exc}); sweeps send {kind}s to worker processes, so define "
            f"its class and the callables it holds at module level (no lambdas, local functions or classes), or pass "
            f"picklable=False for a {kind} that never leaves its process")


# -- functionals ----------------------------------------------------------------------------
