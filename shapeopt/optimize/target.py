"""Adapters between a problem and the flat vectors the algorithms work on.

A target knows how to turn a flat vector ``x`` into the object being optimized (vertex
positions of a mesh, or the values of a field), and evaluates the problem's energy,
gradient, Hessian and constraint rows there.  The algorithms never see meshes.
"""

import numpy as np
import scipy.sparse as sp

from ..constraints import ConstraintRows, local_constraint_curvature, local_constraint_rows
from ..errors import FieldError, FunctionalError, OptimizationError
from ..functionals.base import Functional

__all__ = ["ShapeTarget", "FieldTarget"]


class _Target:
    """Shared bookkeeping: evaluation counters and the free-dof mask."""

    def __init__(self, problem):
        self.problem = problem
        self.n_energy = 0
        self.n_gradient = 0
        self.n_hessian = 0

    def reset_counters(self):
        self.n_energy = self.n_gradient = self.n_hessian = 0

    @property
    def n_global(self):
        return len(self.problem.constraints)

    def energy(self, x):
        """The problem's total energy at ``x``."""
        m = self.at(x)
        self.n_energy += 1
        return float(sum(e.prefactor * e.functional.total(m, e.selection) for e in self.problem.energies))


class ShapeTarget(_Target):
    """Optimize the vertex positions of ``mesh``; ``x`` is ``mesh.vertices.ravel()``.

    Trial points are evaluated on a private copy of the mesh (same topology and cache), so
    the user's mesh only ever holds accepted vertex positions.
    """

    kind = "shape"

    def __init__(self, problem, mesh):
        super().__init__(problem)
        self.mesh = mesh
        self._work = mesh.with_vertices(mesh.vertices)
        self.shape = mesh.vertices.shape
        self.n = mesh.vertices.size
        problem.freeze_targets(mesh)
        free = np.ones(self.shape, dtype=bool)
        free[problem.fixed_vertices(mesh)] = False
        self.free = free.ravel()
        self._reference_orientation = None
        self._collapse = None
        self._normal_check = mesh.max_grade == 2 and mesh.dim == 3

    # -- state --------------------------------------------------------------------------
    def get(self):
        return self.mesh.vertices.ravel().copy()

    def commit(self, x):
        """Write an accepted point to the user's mesh."""
        self.mesh.vertices = x.reshape(self.shape)

    def at(self, x):
        self._work.vertices = x.reshape(self.shape)
        return self._work

    def displacement(self, dx):
        """Largest vertex displacement of a step ``dx``."""
        d = dx.reshape(self.shape)
        return float(np.max(np.sqrt(np.einsum("ij,ij->i", d, d)))) if d.size else 0.0

    # -- energy -------------------------------------------------------------------------
    def energy_and_gradient(self, x):
        m = self.at(x)
        self.n_energy += 1
        self.n_gradient += 1
        total = 0.0
        grad = np.zeros(self.n)
        for e in self.problem.energies:
            value, g = e.value_and_gradient(m)
            total += value
            grad += g.ravel()
        return float(total), grad

    @property
    def has_hessian(self):
        return self.problem.has_hessians

    def hessian(self, x, psd=False):
        """Sparse Hessian of the energy; ``psd=True``: the sum of the energies' convex models."""
        m = self.at(x)
        self.n_hessian += 1
        H = None
        for e in self.problem.energies:
            He = e.hessian(m, psd=psd)
            H = He if H is None else H + He
        return sp.csr_matrix((self.n, self.n)) if H is None else H.tocsr()

    # -- constraints --------------------------------------------------------------------
    def constraint_rows(self, x):
        m = self.at(x)
        blocks = []
        if self.problem.constraints:
            residual = np.empty(len(self.problem.constraints))
            dense = np.empty((len(self.problem.constraints), self.n))
            for i, c in enumerate(self.problem.constraints):
                value, g = c.functional.value_and_gradient(m, c.selection)
                residual[i] = value - c.target
                dense[i] = g.ravel()
            blocks.append(ConstraintRows(residual, sp.csr_matrix(dense), np.zeros(residual.size, dtype=bool)))
        for lc in self.problem.local_constraints:
            blocks.append(local_constraint_rows(lc, m))
        return ConstraintRows.stack(blocks, self.n)

    def constraint_curvature(self, x, multipliers, active):
        """``sum_i lambda_i Hessian(c_i)`` over the active rows, or None if some row lacks one."""
        m = self.at(x)
        lam = np.zeros(active.shape[0])
        lam[active] = multipliers
        H = sp.csr_matrix((self.n, self.n))
        start = 0
        for c in self.problem.constraints:
            if lam[start] != 0.0:
                if not c.functional.has_hessian:
                    return None
                H = H + lam[start] * c.functional.hessian(m, c.selection)
            start += 1
        for lc in self.problem.local_constraints:
            count = local_row_count(lc, m)
            weights = lam[start:start + count]
            start += count
            if np.any(weights != 0.0):
                Hc = local_constraint_curvature(lc, m, weights)
                if Hc is None:
                    return None
                H = H + Hc
        return H.tocsr()

    # -- safety -------------------------------------------------------------------------
    def start(self, x):
        """Remember the orientation before optimization (inversion is a sign change)."""
        m = self.at(x)
        if m.max_grade >= 1 and m.max_grade == m.dim:
            self._reference_orientation = m.orientation()
        else:
            self._reference_orientation = None
        if m.max_grade >= 1:
            sizes = m.measures(m.max_grade)
            # an element shrunk to round-off size is as bad as an inverted one
            self._collapse = 1e-10 * float(np.mean(sizes)) if sizes.size else 0.0
        else:
            self._collapse = None

    def _normals(self, V):
        tri = self.mesh.cells(2)
        X = V.reshape(self.shape)[tri]
        return np.cross(X[:, 1] - X[:, 0], X[:, 2] - X[:, 0])

    def invalid_reason(self, x_new, x_old):
        """Why the point ``x_new`` may not be accepted (None if it may)."""
        m = self.at(x_new)
        if self._collapse is not None:
            small = m.measures(m.max_grade) <= self._collapse
            if small.any():
                return f"{int(small.sum())} element(s) would collapse"
        if self._reference_orientation is not None:
            now = m.orientation()
            bad = (now != self._reference_orientation) | (now == 0)
            if bad.any():
                return f"{int(bad.sum())} element(s) would be inverted"
        elif self._normal_check:
            # a surface in 3D has no sign of its own: a step must not flip a triangle's normal
            dots = np.einsum("ij,ij->i", self._normals(x_new), self._normals(x_old))
            if np.any(dots <= 0):
                return f"{int(np.sum(dots <= 0))} triangle(s) would be flipped or collapsed"
        return None


def local_row_count(record, mesh):
    f = record.functional
    k = f.element_grade(mesh)
    sel = record.selection if record.selection is not None else f.default_selection(mesh)
    return mesh.count(k) if sel is None else sel.ids(k).shape[0]


class FieldTarget(_Target):
    """Optimize the values of ``field`` on a fixed mesh; ``x`` is ``field.values.ravel()``.

    Trial values are written into the field (functionals read it); the driver restores the
    last accepted values when a run ends for any reason.
    """

    kind = "field"

    def __init__(self, problem, field, mesh=None):
        super().__init__(problem)
        self.field = field
        self.mesh = field.mesh if mesh is None else mesh
        self.shape = field.values.shape
        self.n = field.values.size
        problem.freeze_targets(self.mesh)
        free = np.ones(self.shape, dtype=bool)
        fixed = problem.fixed_vertices(self.mesh)
        if fixed.size:
            if field.grade != 0:
                raise FieldError("fix() selects vertices; it can only fix a vertex (grade-0) field")
            free[fixed] = False
        self.free = free.ravel()
        self._width = int(np.prod(self.shape[1:])) if len(self.shape) > 1 else 1

    def get(self):
        return self.field.values.ravel().copy()

    def commit(self, x):
        self.field.values[...] = x.reshape(self.shape)

    def at(self, x):
        self.field.values[...] = x.reshape(self.shape)
        return self.mesh

    def displacement(self, dx):
        return float(np.max(np.abs(dx))) if dx.size else 0.0

    def _depends(self, functional):
        return any(f is self.field for f in getattr(functional, "fields", ()))

    def energy_and_gradient(self, x):
        m = self.at(x)
        self.n_energy += 1
        self.n_gradient += 1
        total, grad = 0.0, np.zeros(self.n)
        for e in self.problem.energies:
            value, g = e.field_value_and_gradient(m, self.field)
            total += value
            grad += g.ravel()
        return float(total), grad

    has_hessian = False  # the functional protocol has no field Hessians

    def hessian(self, x):
        raise OptimizationError("field Hessians are not available; use lbfgs or conjugate_gradient")

    def constraint_rows(self, x):
        m = self.at(x)
        blocks = []
        if self.problem.constraints:
            residual = np.empty(len(self.problem.constraints))
            dense = np.zeros((len(self.problem.constraints), self.n))
            for i, c in enumerate(self.problem.constraints):
                residual[i] = c.functional.total(m, c.selection) - c.target
                if self._depends(c.functional):
                    dense[i] = c.functional.field_gradient(m, self.field, c.selection).ravel()
            blocks.append(ConstraintRows(residual, sp.csr_matrix(dense), np.zeros(residual.size, dtype=bool)))
        for lc in self.problem.local_constraints:
            blocks.append(self._local_rows(lc, m))
        return ConstraintRows.stack(blocks, self.n)

    def _local_rows(self, lc, m):
        f = lc.functional
        if not self._depends(f):
            raise FunctionalError(f"local constraint {f!r} does not depend on the field being optimized")
        if type(f).element_field_gradients is Functional.element_field_gradients:
            raise FunctionalError(f"{type(f).__name__} as a local field constraint needs element_field_gradients")
        index = next(i for i, g in enumerate(f.fields) if g is self.field)
        el = f.elements(m, lc.selection)
        values = f.element_values(el)
        grads = f.element_field_gradients(el)[index]
        w = self._width
        if self.field.grade == 0:
            cols = (el.cells[:, :, None] * w + np.arange(w)).reshape(el.n, -1)
        else:
            cols = (el.ids[:, None] * w + np.arange(w)).reshape(el.n, -1)
        rows = np.repeat(np.arange(el.n), cols.shape[1])
        J = sp.csr_matrix((grads.reshape(el.n, -1).ravel(), (rows, cols.ravel())), shape=(el.n, self.n))
        return ConstraintRows(values - lc.target, J, np.full(el.n, lc.onesided))

    def constraint_curvature(self, x, multipliers, active):
        return None

    def start(self, x):
        return None

    def invalid_reason(self, x_new, x_old):
        return None

