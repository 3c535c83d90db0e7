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
import pickle
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Iterator, Sequence

import numpy as np

from .derivatives import (
    _central_differences,
    _relative,
    _sample,
    check_field_gradient,
    check_field_hessian,
    check_gradient,
    check_hessian,
)

if TYPE_CHECKING:
    from ..constraints.base import Constraint
    from ..dofs import Unknowns
    from ..functionals.base import Functional
    from ..mesh import Mesh
    from ..selection import Selection

__all__ = ["ContractReport", "check_functional", "check_constraint"]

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


def _matrix_problems(H: Any, n: int, symmetry_tol: float) -> tuple[str | None, float]:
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


def _record_matrix(report: ContractReport, name: str, H: Any, n: int, symmetry_tol: float) -> bool:
    """Record the shape and symmetry checks of the matrix ``name``; whether its shape is right."""
    wrong, asymmetry = _matrix_problems(H, n, symmetry_tol)
    report.require(f"{name} shape", wrong is None, f"{name} {wrong}")
    if wrong is None:
        report.error_below(f"{name} symmetric", asymmetry, symmetry_tol)
    return wrong is None


def _half_selection(mesh: Mesh) -> Selection:
    """The vertices below the median of the first coordinate (and the elements they span)."""
    from ..selection import Selection

    x = mesh.vertices[:, 0]
    return Selection(mesh, lambda points: points[:, 0] < np.median(x))


def _rigid_motion(dim: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """A random proper rotation ``(dim, dim)`` and translation ``(dim,)``."""
    q, _ = np.linalg.qr(rng.normal(size=(dim, dim)))
    if np.linalg.det(q) < 0:
        q[:, 0] = -q[:, 0]
    return q, rng.uniform(-0.5, 0.5, size=dim)


def _pickling_failure(kind: str, exc: Exception) -> str:
    return (f"cannot be pickled ({type(exc).__name__}: {exc}); sweeps send {kind}s to worker processes, so define "
            f"its class and the callables it holds at module level (no lambdas, local functions or classes), or pass "
            f"picklable=False for a {kind} that never leaves its process")


# -- functionals ----------------------------------------------------------------------------
def check_functional(
    functional: Functional,
    mesh: Mesh,
    selection: Selection | None = None,
    *,
    invariant: bool = False,
    picklable: bool = True,
    h: float = 1e-6,
    n_coords: int | None = 60,
    gradient_tol: float = 1e-6,
    hessian_tol: float = 1e-5,
    sum_tol: float = 1e-12,
    symmetry_tol: float = 1e-10,
    psd_tol: float = 1e-9,
    seed: int = 0,
) -> ContractReport:
    """Check that ``functional`` keeps the functional contract on ``mesh``.

    The checks: the integrand has one finite value per element of the functional's grade and
    sums to ``total``; ``gradient`` has the shape of ``mesh.vertices``, agrees with
    ``value_and_gradient`` and with central differences of ``total``; where ``has_hessian``,
    the Hessian is a symmetric sparse ``(nv*dim, nv*dim)`` matrix that matches central
    differences of the gradient, and ``hessian(psd=True)`` is positive semidefinite; a
    selection (``selection``, default the vertices below the median of the first coordinate)
    zeroes the integrand outside its elements and its total's gradient matches central
    differences; for each field in ``functional.fields``, the field gradient (shape of the
    field's values) and, where ``has_field_hessian``, the field Hessian match central
    differences; with ``invariant``, a rigid motion leaves the total unchanged and turns the
    gradient with the body; with ``picklable``, the functional survives a pickle round trip
    with the same total; and the mesh's vertices and the fields' values are bitwise unchanged
    afterwards.

    Parameters
    ----------
    functional : Functional
    mesh : Mesh
        A small mesh (up to a few hundred vertices) with no symmetry.
    selection : Selection, optional
        The selection the selection checks use.
    invariant : bool
        The energy is invariant under rigid motions (False: only checked to stay finite).
    picklable : bool
        Check the pickle round trip (False for a functional that never leaves its process).
    h, n_coords, seed
        Step of the central differences; how many coordinates (field values) they check at
        most, chosen at random with ``seed`` (None: all).
    gradient_tol, hessian_tol, sum_tol, symmetry_tol, psd_tol
        Largest relative errors accepted: of the gradients, of the Hessians, of the
        integrand's sum, of a Hessian's asymmetry, of the convex model's most negative
        eigenvalue (relative to its largest).

    Returns
    -------
    ContractReport
        When every check passes.

    Raises
    ------
    AssertionError
        Naming every failed check with its numbers.
    """
    report = ContractReport(repr(functional))
    vertices = mesh.vertices.copy()
    field_values = [f.values.copy() for f in functional.fields]
    with report.guard("grade"):
        grade = functional.element_grade(mesh)
        _check_values(report, functional, mesh, grade, sum_tol)
    with report.guard("gradient"):
        _check_gradient(report, functional, mesh, h, n_coords, seed, gradient_tol, sum_tol)
    if functional.has_hessian:
        with report.guard("hessian"):
            _check_hessian(report, functional, mesh, h, n_coords, seed, hessian_tol, symmetry_tol, psd_tol)
    else:
        report.skipped["hessian"] = "has_hessian is False"
    with report.guard("selection"):
        sel = _half_selection(mesh) if selection is None else selection
        _check_selection(report, functional, mesh, functional.element_grade(mesh), sel, h, n_coords, seed,
                         gradient_tol, sum_tol)
    if functional.fields:
        for index, f in enumerate(functional.fields):
            with report.guard(f"field {index}"):
                _check_field(report, functional, mesh, f, index, h, n_coords, seed, gradient_tol, hessian_tol,
                             symmetry_tol)
    else:
        report.skipped["field derivatives"] = "the functional has no fields"
    if invariant:
        with report.guard("rigid motion"):
            _check_rigid_motion(report, functional, mesh, seed)
    else:
        report.skipped["rigid motion"] = "not invariant (invariant=False)"
    if picklable:
        _check_pickle(report, functional, mesh, sum_tol)
    else:
        report.skipped["pickle round trip"] = "picklable=False"
    report.require("input untouched", np.array_equal(vertices, mesh.vertices)
                   and all(np.array_equal(v, f.values) for v, f in zip(field_values, functional.fields)),
                   "the mesh's vertices or the fields' values changed: a functional must not write to its input")
    return report.assert_ok()


def _check_values(report, f, mesh, grade, sum_tol):
    integrand = np.asarray(f.integrand(mesh))
    expected = (mesh.count(grade),)
    report.require("integrand shape", integrand.shape == expected,
                   f"integrand has shape {integrand.shape}, must be one value per grade-{grade} element {expected}")
    report.require("integrand finite", bool(np.all(np.isfinite(integrand))), "integrand has values that are not finite")
    total = float(f.total(mesh))
    scale = max(float(np.sum(np.abs(integrand))), abs(total), np.finfo(float).tiny)
    report.error_below("integrand sums to total", abs(float(np.sum(integrand)) - total) / scale, sum_tol)


def _check_gradient(report, f, mesh, h, n_coords, seed, tol, sum_tol):
    g = np.asarray(f.gradient(mesh))
    report.require("gradient shape", g.shape == mesh.vertices.shape,
                   f"gradient has shape {g.shape}, must be that of mesh.vertices {mesh.vertices.shape}")
    report.require("gradient finite", bool(np.all(np.isfinite(g))), "gradient has entries that are not finite")
    value, g2 = f.value_and_gradient(mesh)
    total = float(f.total(mesh))
    agree = abs(value - total) <= sum_tol * max(abs(total), np.finfo(float).tiny) and np.allclose(g2, g, rtol=1e-12,
                                                                                                   atol=0.0)
    report.require("value_and_gradient agrees with total and gradient", bool(agree),
                   f"value_and_gradient gives ({value!r}, ...), total {total!r}, or its gradient differs from "
                   "gradient()")
    report.error_below("gradient vs central differences", check_gradient(f, mesh, h=h, n_coords=n_coords, seed=seed),
                       tol)


def _check_hessian(report, f, mesh, h, n_coords, seed, tol, symmetry_tol, psd_tol):
    n = mesh.nv * mesh.dim
    if not _record_matrix(report, "hessian", f.hessian(mesh), n, symmetry_tol):
        return
    report.error_below("hessian vs central differences", check_hessian(f, mesh, h=h, n_coords=n_coords, seed=seed),
                       tol)
    convex = f.hessian(mesh, psd=True)
    if not _record_matrix(report, "hessian(psd=True)", convex, n, symmetry_tol):
        return
    if n > DENSE_EIGENVALUES_UP_TO:
        report.skipped["hessian(psd=True) positive semidefinite"] = f"{n} unknowns: check on a smaller mesh"
        return
    dense = convex.toarray()
    w = np.linalg.eigvalsh(0.5 * (dense + dense.T))
    scale = max(float(np.max(np.abs(w))), 1.0)
    report.error_below("hessian(psd=True) positive semidefinite", max(-float(w.min()), 0.0) / scale, psd_tol)


def _check_selection(report, f, mesh, grade, sel, h, n_coords, seed, tol, sum_tol):
    values = np.asarray(f.integrand(mesh, sel))
    outside = ~sel.mask(grade)
    stray = np.flatnonzero(outside & (values != 0))
    report.require("selection: integrand zero outside it", stray.size == 0,
                   f"integrand is nonzero on {stray.size} grade-{grade} element(s) outside the selection "
                   f"(largest {float(np.max(np.abs(values[stray]), initial=0.0)):.3g}, e.g. element "
                   f"{stray[:1].tolist()})")
    total = float(f.total(mesh, sel))
    scale = max(float(np.sum(np.abs(values))), abs(total), np.finfo(float).tiny)
    report.error_below("selection: integrand sums to total", abs(float(np.sum(values)) - total) / scale, sum_tol)
    report.error_below("selection: gradient vs central differences",
                       check_gradient(f, mesh, sel, h=h, n_coords=n_coords, seed=seed), tol)


def _check_field(report, f, mesh, fld, index, h, n_coords, seed, gradient_tol, hessian_tol, symmetry_tol):
    name = f"field {index}"
    g = np.asarray(f.field_gradient(mesh, fld))
    report.require(f"{name} gradient shape", g.shape == fld.values.shape,
                   f"field_gradient has shape {g.shape}, must be that of the field's values {fld.values.shape}")
    report.error_below(f"{name} gradient vs central differences",
                       check_field_gradient(f, mesh, fld, h=h, n_values=n_coords, seed=seed), gradient_tol)
    if not f.has_field_hessian:
        report.skipped[f"{name} hessian"] = "has_field_hessian is False"
        return
    if _record_matrix(report, f"{name} hessian", f.field_hessian(mesh, fld), fld.values.size, symmetry_tol):
        report.error_below(f"{name} hessian vs central differences",
                           check_field_hessian(f, mesh, fld, h=h, n_values=n_coords, seed=seed), hessian_tol)


def _check_rigid_motion(report, f, mesh, seed):
    q, shift = _rigid_motion(mesh.dim, np.random.default_rng(seed))
    moved = mesh.with_vertices(mesh.vertices @ q.T + shift)
    total, moved_total = float(f.total(mesh)), float(f.total(moved))
    scale = max(float(np.sum(np.abs(f.integrand(mesh)))), abs(total), np.finfo(float).tiny)
    report.error_below("rigid motion: total unchanged", abs(moved_total - total) / scale, 1e-10)
    turned = np.asarray(f.gradient(mesh)) @ q.T
    report.error_below("rigid motion: gradient turns with the body", _relative(np.asarray(f.gradient(moved)), turned),
                       1e-8)


def _check_pickle(report, f, mesh, sum_tol):
    name = "pickle round trip"
    try:
        copy = pickle.loads(pickle.dumps(f))
    except Exception as exc:  # what cannot be pickled raises anything from TypeError to AttributeError
        report.fail(name, f"{type(f).__name__} {_pickling_failure('functional', exc)}")
        return
    with report.guard(name):
        total, again = float(f.total(mesh)), float(copy.total(mesh))
        report.require(name, abs(again - total) <= sum_tol * max(abs(total), np.finfo(float).tiny),
                       f"the unpickled copy's total is {again!r}, the original's {total!r}")


# -- constraints ----------------------------------------------------------------------------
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
    gap, stiffness
        The barrier's range (in the residual's units) and energy scale.
    picklable : bool
        Check the pickle round trip.
    h, n_coords, seed
        As for :func:`check_functional` (coordinates of all the unknowns).
    jacobian_tol, curvature_tol, barrier_tol, symmetry_tol
        Largest relative errors accepted.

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
    if not _record_matrix(report, "curvature", C, target.n, symmetry_tol):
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
        report.fail(name, f"{type(constraint).__name__} {_pickling_failure('constraint', exc)}")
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
