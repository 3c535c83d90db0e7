"""Test-only stand-ins for the plugin's ScalarPotential and PairwisePotential.

They follow the plugin's documented semantics (DESIGN.md section 5) so the optimizer tests
do not depend on another module's schedule; the Thomson example uses the plugin's own
functionals when ``shapeopt_hydrogel.potentials`` is importable.
"""

import numpy as np

import shapeopt as so


class ScalarPotential(so.Functional):
    """Grade 0: the integrand is ``potential(x)`` at each vertex (level set / obstacle)."""

    grade = 0

    def __init__(self, potential, gradient, hessian=None):
        super().__init__()
        self.potential, self.grad, self.hess = potential, gradient, hessian

    def element_values(self, el):
        return self.potential(el.X[:, 0])

    def element_gradients(self, el):
        x = el.X[:, 0]
        return self.potential(x), self.grad(x)[:, None, :]

    def element_hessians(self, el):
        return self.hess(el.X[:, 0])[:, None, :, None, :]


def sphere_level_set(radius=1.0):
    """``|x|^2 - radius^2`` with its gradient and Hessian."""
    return ScalarPotential(
        lambda x: np.einsum("ij,ij->i", x, x) - radius**2,
        lambda x: 2.0 * x,
        lambda x: np.broadcast_to(2.0 * np.eye(x.shape[1]), (x.shape[0], x.shape[1], x.shape[1])).copy(),
    )


class CoulombPairs(so.Functional):
    """``sum_{i<j} 1 / |x_i - x_j|`` over all vertex pairs, with exact Hessian."""

    grade = 0

    def _pairs(self, mesh):
        i, j = np.triu_indices(mesh.nv, 1)
        return i, j, mesh.vertices[i] - mesh.vertices[j]

    def integrand(self, mesh, selection=None):
        i, j, d = self._pairs(mesh)
        inv = 1.0 / np.linalg.norm(d, axis=1)
        return 0.5 * (np.bincount(i, inv, mesh.nv) + np.bincount(j, inv, mesh.nv))

    def total(self, mesh, selection=None):
        _, _, d = self._pairs(mesh)
        return float(np.sum(1.0 / np.linalg.norm(d, axis=1)))

    def value_and_gradient(self, mesh, selection=None):
        i, j, d = self._pairs(mesh)
        r = np.linalg.norm(d, axis=1)
        f = -d / r[:, None] ** 3  # d(1/r)/dx_i
        g = np.zeros_like(mesh.vertices)
        np.add.at(g, i, f)
        np.add.at(g, j, -f)
        return float(np.sum(1.0 / r)), g

    def hessian(self, mesh, selection=None):
        i, j, d = self._pairs(mesh)
        dim = mesh.dim
        r = np.linalg.norm(d, axis=1)
        u = d / r[:, None]
        # d2(1/r)/dx_i dx_i = (3 u u^T - I) / r^3
        B = (3 * np.einsum("na,nb->nab", u, u) - np.eye(dim)) / r[:, None, None] ** 3
        blocks = np.zeros((r.size, 2, dim, 2, dim))
        blocks[:, 0, :, 0, :] = B
        blocks[:, 1, :, 1, :] = B
        blocks[:, 0, :, 1, :] = -B
        blocks[:, 1, :, 0, :] = -B
        return so.functionals.assemble.scatter_hessian(np.c_[i, j], blocks, mesh.nv)


