"""Derivative checks for functionals, shipped for users as well as for our own tests.

Both checks compare against central differences and return the maximum error relative to the
largest entry of the analytic result, so ``1e-6`` means six correct digits everywhere.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from .field import Field
    from .functionals.base import Functional
    from .mesh import Mesh
    from .optimize.driver import Optimizer
    from .selection import Selection

__all__ = ["check_gradient", "check_hessian", "check_field_gradient", "check_field_hessian",
           "check_problem_derivatives", "random_perturbation"]


def _coordinates(mesh, n_coords, rng):
    total = mesh.nv * mesh.dim
    if n_coords is None or n_coords >= total:
        return np.arange(total)
    return np.sort(rng.choice(total, size=n_coords, replace=False))


def _relative(numeric, analytic):
    scale = max(float(np.max(np.abs(analytic))) if analytic.size else 0.0, float(np.max(np.abs(numeric))) if numeric.size else 0.0)
    if scale == 0.0:
        return 0.0
    return float(np.max(np.abs(numeric - analytic)) / scale)


def check_gradient(
    functional: Functional, mesh: Mesh, selection: Selection | None = None, h: float = 1e-6, n_coords: int | None = None, seed: int = 0
) -> float:
    """Max relative error of ``functional.gradient`` against central differences of ``total``.

    ``n_coords`` limits the check to that many randomly chosen coordinates (large meshes).
    The mesh is restored exactly afterwards.
    """
    rng = np.random.default_rng(seed)
    analytic = np.asarray(functional.gradient(mesh, selection)).ravel()
    coords = _coordinates(mesh, n_coords, rng)
    numeric = np.empty(coords.size)
    original = mesh.vertices.copy()
    flat = mesh.vertices.reshape(-1)
    try:
        for i, c in enumerate(coords):
            x0 = flat[c]
            flat[c] = x0 + h
            plus = functional.total(mesh, selection)
            flat[c] = x0 - h
            minus = functional.total(mesh, selection)
            flat[c] = x0
            numeric[i] = (plus - minus) / (2 * h)
    finally:
        mesh.vertices[...] = original
    return _relative(numeric, analytic[coords])


def check_hessian(
    functional: Functional, mesh: Mesh, selection: Selection | None = None, h: float = 1e-6, n_coords: int | None = None, seed: int = 0
) -> float:
    """Max relative error of ``functional.hessian`` against central differences of the
    gradient (columns of the chosen coordinates)."""
    rng = np.random.default_rng(seed)
    H = functional.hessian(mesh, selection).tocsc()
    coords = _coordinates(mesh, n_coords, rng)
    original = mesh.vertices.copy()
    flat = mesh.vertices.reshape(-1)
    numeric = np.empty((flat.size, coords.size))
    try:
        for i, c in enumerate(coords):
            x0 = flat[c]
            flat[c] = x0 + h
            gp = np.asarray(functional.gradient(mesh, selection)).ravel()
            flat[c] = x0 - h
            gm = np.asarray(functional.gradient(mesh, selection)).ravel()
            flat[c] = x0
            numeric[:, i] = (gp - gm) / (2 * h)
    finally:
        mesh.vertices[...] = original
    analytic = H[:, coords].toarray()
    return _relative(numeric, analytic)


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
    rng = np.random.default_rng(seed)
    analytic = np.asarray(functional.field_gradient(mesh, field, selection)).ravel()
    flat = field.values.reshape(-1)
    idx = np.arange(flat.size) if n_values is None or n_values >= flat.size else np.sort(
        rng.choice(flat.size, size=n_values, replace=False))
    numeric = np.empty(idx.size)
    original = field.values.copy()
    try:
        for i, c in enumerate(idx):
            v0 = flat[c]
            flat[c] = v0 + h
            plus = functional.total(mesh, selection)
            flat[c] = v0 - h
            minus = functional.total(mesh, selection)
            flat[c] = v0
            numeric[i] = (plus - minus) / (2 * h)
    finally:
        field.values[...] = original
    return _relative(numeric, analytic[idx])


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
    rng = np.random.default_rng(seed)
    H = functional.field_hessian(mesh, field, selection).tocsc()
    flat = field.values.reshape(-1)
    idx = np.arange(flat.size) if n_values is None or n_values >= flat.size else np.sort(
        rng.choice(flat.size, size=n_values, replace=False))
    numeric = np.empty((flat.size, idx.size))
    original = field.values.copy()
    try:
        for i, c in enumerate(idx):
            v0 = flat[c]
            flat[c] = v0 + h
            gp = np.asarray(functional.field_gradient(mesh, field, selection)).ravel()
            flat[c] = v0 - h
            gm = np.asarray(functional.field_gradient(mesh, field, selection)).ravel()
            flat[c] = v0
            numeric[:, i] = (gp - gm) / (2 * h)
    finally:
        field.values[...] = original
    return _relative(numeric, H[:, idx].toarray())


def check_problem_derivatives(
    optimizer: Optimizer, h: float = 1e-6, n_coords: int | None = None, seed: int = 0
) -> tuple[float, float | None]:
    """``(gradient_error, hessian_error)`` of a whole problem over all the optimizer's
    unknowns (vertices, fields, extra unknowns, mixed blocks) at its current point, against
    central differences of the total energy and of its gradient.  ``hessian_error`` is None
    when some term has no Hessian.  The unknowns are restored afterwards."""
    rng = np.random.default_rng(seed)
    target = optimizer.target
    x = target.get()
    coords = np.arange(x.size) if n_coords is None or n_coords >= x.size else np.sort(
        rng.choice(x.size, size=n_coords, replace=False))
    try:
        g = target.energy_and_gradient(x)[1]
        H = target.hessian(x).tocsc() if target.has_hessian else None
        dg = np.empty(coords.size)
        dH = np.empty((x.size, coords.size))
        for i, c in enumerate(coords):
            xp, xm = x.copy(), x.copy()
            xp[c] += h
            xm[c] -= h
            (ep, gp), (em, gm) = target.energy_and_gradient(xp), target.energy_and_gradient(xm)
            dg[i] = (ep - em) / (2 * h)
            dH[:, i] = (gp - gm) / (2 * h)
    finally:
        target.commit(x)
    hessian_error = None if H is None else _relative(dH, H[:, coords].toarray())
    return _relative(dg, g[coords]), hessian_error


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
