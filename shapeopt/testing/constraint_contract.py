"""The contract of a constraint, checked by :func:`check_constraint` (see
:mod:`shapeopt.testing.report` for what the contract checks return)."""

from __future__ import annotations

import pickle
from typing import TYPE_CHECKING, Sequence

import numpy as np

from .derivatives import _central_differences, _relative, _sample
from .report import ContractReport, pickling_failure, record_matrix

if TYPE_CHECKING:
    from ..constraints.base import Constraint
    from ..dofs import Unknowns
    from ..mesh import Mesh

__all__ = ["check_constraint"]


def check_constraint(
    constraint: Constraint,
    mesh: Mesh,
    *,
    unknowns: Sequence[Unknowns] = (),
    gap: float | None = None,
    stiffness: float = 1.0,
    picklable: bool = True,
    h: float = 1e-6,
    n_coords: int | None = 60,
    jacobian_tol: float = 1e-6,
    curvature_tol: float = 1e-5,
    barrier_tol: float = 1e-5,
    symmetry_tol: float = 1e-10,
    seed: int = 0,
) -> ContractReport:
    """Check that ``constraint`` keeps the constraint protocol on ``mesh``.

    The constraint is added to a problem on ``mesh`` (with the extra ``unknowns`` it reads)
    and seen through a :class:`~shapeopt.ShapeOptimizer`, as an optimizer sees it.  The
    checks: its rows have a finite residual ``(m,)``, a finite sparse Jacobian
    ``(m, layout.n)`` and one-sided flags ``(m,)`` that all equal ``constraint.onesided``,
    and name the constraint as their owner; the Jacobian matches central differences of the
    residuals; ``has_curvature`` is True exactly when ``curvature`` returns a matrix, which
    is then symmetric, ``(layout.n, layout.n)``, and matches central differences of
    ``J^T w`` for random weights ``w``; a one-sided constraint, at a point where every row
    holds strictly, has no penetration and nothing ``through`` its bound, and its
    ``barrier(gap, stiffness)`` (``gap`` default: twice the largest residual, so every row
    is inside it) is finite, has a gradient (and, where it has one, a Hessian) that matches
    central differences, and accepts a step that goes nowhere; with ``picklable``, the
    constraint (with the mesh and unknowns) survives a pickle round trip with the same
    residuals; and the vertices and unknowns are bitwise unchanged afterwards.

    Parameters
    ----------
    constraint : Constraint
    mesh : Mesh
        A small mesh with no symmetry (the constraint is added to a problem on it, which
        freezes a target left open).
    unknowns : sequence of Unknowns
        Extra unknowns the constraint reads (movable bead centres, say).
    gap : float, optional
        The barrier's range (in the residual's units).
    stiffness : float
        The barrier's energy scale.
    picklable : bool
        Check the pickle round trip.
    h : float
        Step of the central differences.
    n_coords : int or None
        How many coordinates (of all the unknowns) they check at most, chosen at random
        with ``seed`` (None: all).
    seed : int
        The seed of that choice.
    jacobian_tol : float
        Largest relative error accepted of the Jacobian.
    curvature_tol : float
        Of the rows' curvature.
    barrier_tol : float
        Of the barrier's derivatives.
    symmetry_tol : float
        Of a matrix's asymmetry.

    Returns
    -------
    ContractReport
        When every check passes.

    Raises
    ------
    AssertionError
        Naming every failed check with its numbers.
    """
    from ..optimize import ShapeOptimizer
    from ..optimize.target import describe_constraint
    from ..problem import OptimizationProblem

    problem = OptimizationProblem(mesh)
    for u in unknowns:
        problem.add_unknowns(u)
    problem.add_constraint(constraint)
    optimizer = ShapeOptimizer(problem, mesh)
    target = optimizer.target
    report = ContractReport(describe_constraint(constraint))
    x = target.get()
    try:
        usable = False
        with report.guard("rows"):
            rows = constraint.rows(target.state(x), target.layout)
            usable = _check_rows(report, constraint, rows, target.n)
        if usable:
            with report.guard("jacobian"):
                _check_jacobian(report, target, x, rows, h, n_coords, seed, jacobian_tol)
            with report.guard("curvature"):
                _check_curvature(report, constraint, target, x, rows, h, n_coords, seed, curvature_tol, symmetry_tol)
            if constraint.onesided:
                with report.guard("barrier"):
                    _check_barrier(report, constraint, optimizer, x, rows, gap, stiffness, h, n_coords, seed,
                                   barrier_tol)
            else:
                report.skipped["barrier"] = "an equality constraint has none"
        if picklable:
            _check_constraint_pickle(report, constraint, mesh, unknowns, target, x)
        else:
            report.skipped["pickle round trip"] = "picklable=False"
    finally:
        unchanged = np.array_equal(target.get(), x)
        target.commit(x)
    report.require("input untouched", unchanged, "the vertices or unknowns changed: a constraint must not write to "
                   "the state it reads")
    return report.assert_ok()


def _check_rows(report, constraint, rows, n):
    """Shape, finiteness, flags and owner of the rows; whether the derivative checks can run."""
    import scipy.sparse as sp

    residual, J, flags = np.asarray(rows.residual), rows.jacobian, np.asarray(rows.onesided)
    m = residual.shape[0] if residual.ndim == 1 else -1
    shapes = (residual.ndim == 1 and sp.issparse(J) and J.shape == (m, n) and flags.shape == (m,)
              and flags.dtype == bool)
    report.require("rows shapes", shapes,
                   f"rows must have a residual (m,), a scipy.sparse Jacobian (m, {n}) and boolean one-sided flags "
                   f"(m,); got {residual.shape}, {type(J).__name__} {getattr(J, 'shape', '')}, {flags.dtype} "
                   f"{flags.shape}")
    if not shapes:
        return False
    report.require("rows finite", bool(np.all(np.isfinite(residual)) and np.all(np.isfinite(J.data))),
                   "the residual or the Jacobian has entries that are not finite")
    report.require("one-sided flags", bool(np.all(flags == bool(constraint.onesided))),
                   f"every row's flag must equal the constraint's onesided ({bool(constraint.onesided)}); "
                   f"{int(np.count_nonzero(flags != bool(constraint.onesided)))} of {m} differ")
    owned = [(lo, hi) for owner, lo, hi in rows.owners if owner is constraint]
    report.require("rows owned by the constraint", owned == [(0, m)],
                   "rows must name the constraint as the owner of all of them (build them with "
                   "ConstraintRows.of(self, ...)): Newton asks the owner for their curvature")
    if m == 0:
        report.skipped["jacobian, curvature and barrier"] = "the constraint has no rows on this mesh"
        return False
    return True


def _differences(fun, x, coords, h):
    """Central differences of the vector ``fun(x)`` along each coordinate of ``coords``:
    ``(len(fun(x)), len(coords))``."""
    y = x.copy()
    return _central_differences(y, coords, lambda: fun(y), h)


def _check_jacobian(report, target, x, rows, h, n_coords, seed, tol):
    coords = _sample(target.n, n_coords, np.random.default_rng(seed))
    numeric = _differences(lambda y: target.constraint_rows(y).residual, x, coords, h)
    analytic = rows.jacobian.tocsc()[:, coords].toarray()
    report.error_below("jacobian vs central differences", _relative(numeric, analytic), tol)


def _check_curvature(report, constraint, target, x, rows, h, n_coords, seed, tol, symmetry_tol):
    layout = target.layout
    weights = np.random.default_rng(seed + 1).normal(size=rows.residual.shape[0])
    promised = bool(constraint.has_curvature(layout))
    C = constraint.curvature(target.state(x), layout, weights)
    report.require("has_curvature agrees with curvature", promised == (C is not None),
                   f"has_curvature is {promised} but curvature returned {'None' if C is None else 'a matrix'}: "
                   + ("return the weighted Hessian of the rows" if promised else
                      "let has_curvature be derived (remove the override) or make it True here"))
    if C is None:
        report.skipped["curvature vs central differences"] = "the constraint has no curvature here"
        return
    if not record_matrix(report, "curvature", C, target.n, symmetry_tol):
        return
    coords = _sample(target.n, n_coords, np.random.default_rng(seed))
    numeric = _differences(lambda y: target.constraint_rows(y).jacobian.T @ weights, x, coords, h)
    report.error_below("curvature vs central differences of J^T w", _relative(numeric, C.tocsc()[:, coords].toarray()),
                       tol)


def _check_barrier(report, constraint, optimizer, x, rows, gap, stiffness, h, n_coords, seed, tol):
    from .derivatives import check_problem_derivatives

    target = optimizer.target
    state = target.state(x)
    residual = rows.residual
    if not np.all(residual > 0):
        report.fail("barrier", f"{int(np.count_nonzero(residual <= 0))} row(s) at or past their bound here: check a "
                    "one-sided constraint on a mesh where every row holds strictly")
        return
    penetration, through = np.asarray(constraint.penetration(state)), np.asarray(constraint.through(state))
    report.require("penetration and through where every row holds",
                   penetration.shape == residual.shape and through.shape == residual.shape
                   and bool(np.all(penetration == 0)) and not bool(np.any(through)),
                   f"penetration must be 0 and through False on every row where every row holds; got shapes "
                   f"{penetration.shape} and {through.shape}, largest penetration "
                   f"{float(np.max(penetration, initial=0.0)):.3g}, {int(np.count_nonzero(through))} row(s) through")
    gap = 2.0 * float(residual.max()) if gap is None else gap
    term = constraint.barrier(gap, stiffness)
    value = float(term.value(state))
    report.require("barrier finite", np.isfinite(value), f"the barrier is {value!r} where every row holds")
    report.require("barrier accepts a step that goes nowhere", term.check_step(lambda t: state) is None,
                   "check_step refused a step of length zero")
    barrier_problem = optimizer.problem.copy(constraints=[])
    barrier_problem.add_energy(term)
    gradient_error, hessian_error = check_problem_derivatives(optimizer.for_problem(barrier_problem), h=h,
                                                              n_coords=n_coords, seed=seed)
    report.error_below("barrier gradient vs central differences", gradient_error, tol)
    if hessian_error is None:
        report.skipped["barrier hessian"] = "the barrier has no Hessian (the constraint has no curvature)"
    else:
        report.error_below("barrier hessian vs central differences", hessian_error, tol)


def _check_constraint_pickle(report, constraint, mesh, unknowns, target, x):
    from ..optimize import ShapeOptimizer
    from ..problem import OptimizationProblem

    name = "pickle round trip"
    try:
        copy, mesh_copy, unknowns_copy = pickle.loads(pickle.dumps((constraint, mesh, tuple(unknowns))))
    except Exception as exc:  # what cannot be pickled raises anything from TypeError to AttributeError
        report.fail(name, f"{type(constraint).__name__} {pickling_failure('constraint', exc)}")
        return
    with report.guard(name):
        problem = OptimizationProblem(mesh_copy)
        for u in unknowns_copy:
            problem.add_unknowns(u)
        problem.add_constraint(copy)
        again = ShapeOptimizer(problem, mesh_copy).target
        residual, copied = target.constraint_rows(x).residual, again.constraint_rows(again.get()).residual
        report.require(name, copied.shape == residual.shape and bool(np.allclose(copied, residual, rtol=1e-12,
                                                                                    atol=0.0)),
                       "the unpickled copy's residuals differ from the original's")
