"""The contract of a functional, checked by :func:`check_functional` (see
:mod:`shapeopt.testing.report` for what the contract checks return)."""

from __future__ import annotations

import pickle
from typing import TYPE_CHECKING

import numpy as np

from .derivatives import _relative, check_field_gradient, check_field_hessian, check_gradient, check_hessian
from .report import DENSE_EIGENVALUES_UP_TO, ContractReport, pickling_failure, record_matrix

if TYPE_CHECKING:
    from ..functionals.base import Functional
    from ..mesh import Mesh
    from ..selection import Selection

__all__ = ["check_functional"]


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
    h : float
        Step of the central differences.
    n_coords : int or None
        How many coordinates (field values) they check at most, chosen at random with
        ``seed`` (None: all).
    seed : int
        The seed of that choice.
    gradient_tol : float
        Largest relative error accepted of the gradients.
    hessian_tol : float
        Of the Hessians.
    sum_tol : float
        Of the integrand's sum.
    symmetry_tol : float
        Of a Hessian's asymmetry.
    psd_tol : float
        Of the convex model's most negative eigenvalue (relative to its largest).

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
    if not record_matrix(report, "hessian", f.hessian(mesh), n, symmetry_tol):
        return
    report.error_below("hessian vs central differences", check_hessian(f, mesh, h=h, n_coords=n_coords, seed=seed),
                       tol)
    convex = f.hessian(mesh, psd=True)
    if not record_matrix(report, "hessian(psd=True)", convex, n, symmetry_tol):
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
    if record_matrix(report, f"{name} hessian", f.field_hessian(mesh, fld), fld.values.size, symmetry_tol):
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
        report.fail(name, f"{type(f).__name__} {pickling_failure('functional', exc)}")
        return
    with report.guard(name):
        total, again = float(f.total(mesh)), float(copy.total(mesh))
        report.require(name, abs(again - total) <= sum_tol * max(abs(total), np.finfo(float).tiny),
                       f"the unpickled copy's total is {again!r}, the original's {total!r}")


# -- constraints ----------------------------------------------------------------------------
