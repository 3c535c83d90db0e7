"""Derivative checks against central differences: of a functional's gradient and Hessian,
of its field gradient and field Hessian, and of a whole problem's.

Each returns the maximum error relative to the largest entry of the analytic result (or of
the differences, if larger), so ``1e-6`` means six correct digits everywhere.
"""

from __future__ import annotations

import contextlib
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from ..field import Field
    from ..functionals.base import Functional
    from ..mesh import Mesh
    from ..optimize.driver import Optimizer
    from ..selection import Selection

__all__ = ["check_gradient", "check_hessian", "check_field_gradient", "check_field_hessian",
           "check_problem_derivatives", "random_perturbation"]


def _sample(size, n, rng):
    """``n`` indices of ``range(size)`` chosen at random, ascending (all of them when ``n`` is
    None or at least ``size``)."""
    if n is None or n >= size:
        return np.arange(size)
    return np.sort(rng.choice(size, size=n, replace=False))


def _relative(numeric, analytic):
    scale = max(float(np.max(np.abs(analytic))) if analytic.size else 0.0, float(np.max(np.abs(numeric))) if numeric.size else 0.0)
    if scale == 0.0:
        return 0.0
    return float(np.max(np.abs(numeric - analytic)) / scale)


@contextlib.contextmanager
def _restored(values):
    """``values`` (an array the caller perturbs in place), put back exactly afterwards."""
    original = values.copy()
    try:
        yield values
    finally:
        values[...] = original


def _central_differences(values, entries, evaluate, h):
    """Central differences of ``evaluate()`` (a number or an array) with respect to the
    ``entries`` of the contiguous array ``values``, perturbed in place one at a time:
    ``(evaluate().size, len(entries))``, row 0 for a number."""
    flat = values.reshape(-1)
    columns = []
    for c in entries:
        v0 = flat[c]
        flat[c] = v0 + h
        plus = np.asarray(evaluate(), dtype=float).ravel()
        flat[c] = v0 - h
        minus = np.asarray(evaluate(), dtype=float).ravel()
        flat[c] = v0
        columns.append((plus - minus) / (2 * h))
    return np.asarray(columns).reshape(len(entries), -1).T


def check_gradient(
    functional: Functional, mesh: Mesh, selection: Selection | None = None, h: float = 1e-6, n_coords: int | None = None, seed: int = 0
) -> float:
    """Max relative error of ``functional.gradient`` against central differences of ``total``.

    ``n_coords`` limits the check to that many randomly chosen coordinates (large meshes).
    The mesh is restored exactly afterwards.
    """
    analytic = np.asarray(functional.gradient(mesh, selection)).ravel()
    coords = _sample(analytic.size, n_coords, np.random.default_rng(seed))
    with _restored(mesh.vertices) as vertices:
        numeric = _central_differences(vertices, coords, lambda: functional.total(mesh, selection), h)
    return _relative(numeric[0], analytic[coords])


def check_hessian(
    functional: Functional, mesh: Mesh, selection: Selection | None = None, h: float = 1e-6, n_coords: int | None = None, seed: int = 0
) -> float:
    """Max relative error of ``functional.hessian`` against central differences of the
    gradient (columns of the chosen coordinates)."""
    H = functional.hessian(mesh, selection).tocsc()
    coords = _sample(mesh.vertices.size, n_coords, np.random.default_rng(seed))
    with _restored(mesh.vertices) as vertices:
        numeric = _central_differences(vertices, coords, lambda: functional.gradient(mesh, selection), h)
    return _relative(numeric, H[:, coords].toarray())


def check_field_gradient(
    functional: Functional,
    mesh: Mesh,
    field: Field,
    selection: Selection | None = None,
    h: float = 1e-6,
    n_values: int | None = None,
    seed: int = 0,
) -> float:
    """Max relative error of ``functional.field_gradient`` against central differences."""
    analytic = np.asarray(functional.field_gradient(mesh, field, selection)).ravel()
    entries = _sample(field.values.size, n_values, np.random.default_rng(seed))
    with _restored(field.values) as values:
        numeric = _central_differences(values, entries, lambda: functional.total(mesh, selection), h)
    return _relative(numeric[0], analytic[entries])


def check_field_hessian(
    functional: Functional,
    mesh: Mesh,
    field: Field,
    selection: Selection | None = None,
    h: float = 1e-6,
    n_values: int | None = None,
    seed: int = 0,
) -> float:
    """Max relative error of ``functional.field_hessian`` against central differences of
    ``field_gradient`` (columns of the chosen field values)."""
    H = functional.field_hessian(mesh, field, selection).tocsc()
    entries = _sample(field.values.size, n_values, np.random.default_rng(seed))
    with _restored(field.values) as values:
        numeric = _central_differences(values, entries, lambda: functional.field_gradient(mesh, field, selection), h)
    return _relative(numeric, H[:, entries].toarray())


def check_problem_derivatives(
    optimizer: Optimizer, h: float = 1e-6, n_coords: int | None = None, seed: int = 0
) -> tuple[float, float | None]:
    """``(gradient_error, hessian_error)`` of a whole problem over all the optimizer's
    unknowns (vertices, fields, extra unknowns, mixed blocks) at its current point, against
    central differences of the total energy and of its gradient.  ``hessian_error`` is None
    when some term has no Hessian.  The unknowns are restored afterwards."""
    target = optimizer.target
    x = target.get()
    coords = _sample(x.size, n_coords, np.random.default_rng(seed))
    y = x.copy()

    def energy_and_gradient():
        energy, gradient = target.energy_and_gradient(y)
        return np.concatenate([[energy], gradient])

    try:
        g = target.energy_and_gradient(x)[1]
        H = target.hessian(x).tocsc() if target.has_hessian else None
        numeric = _central_differences(y, coords, energy_and_gradient, h)
    finally:
        target.commit(x)
    hessian_error = None if H is None else _relative(numeric[1:], H[:, coords].toarray())
    return _relative(numeric[0], g[coords]), hessian_error


def random_perturbation(mesh: Mesh, scale: float = 0.05, seed: int = 0) -> Mesh:
    """A copy of ``mesh`` with every vertex moved randomly by up to ``scale`` times the mean
    edge length: a generic, non-symmetric mesh for derivative tests."""
    rng = np.random.default_rng(seed)
    new = mesh.copy()
    if mesh.max_grade > 0:
        h = float(np.mean(mesh.measures(1)))
    else:
        h = 1.0
    new.vertices = mesh.vertices + scale * h * rng.uniform(-1, 1, size=mesh.vertices.shape)
    return new
