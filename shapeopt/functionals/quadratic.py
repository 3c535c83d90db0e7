"""Functionals integrated over isoparametric quadratic tetrahedra, point by point.

A :class:`QuadraticFunctional` is an integral ``sum_e sum_q W(G_eq)`` over the quadrature
points of :class:`~shapeopt.mesh.quadratic.QuadraticTetrahedra`, where ``G = dx/dxi`` is the
current state's Jacobian at the point.  A subclass writes the point kernels

* ``point_values(G)`` -> ``(n, q)``
* ``point_gradients(G)`` -> ``(values (n, q), dW/dG (n, q, 3, 3))``
* ``point_hessians(G)`` -> ``d2W / dG_ij dG_kl`` ``(n, q, 3, 3, 3, 3)``

and the base class maps them through the shape functions' gradients onto the ten nodes of
each element and scatters them to the vertices: the exact gradient and Hessian of the
discrete energy, on the vertices of the refined mesh the optimizer moves.  Selections are
not supported (the functional covers every element).
"""

from __future__ import annotations

from abc import ABCMeta, abstractmethod
from typing import TYPE_CHECKING

import numpy as np
import scipy.sparse as sp

from ..errors import FunctionalError
from .._typing import FloatArray
from ..mesh.quadratic import QuadraticTetrahedra, cofactor3, det3, det3_hessian
from .base import Functional, psd_blocks

if TYPE_CHECKING:
    from ..mesh.mesh import Mesh
    from ..selection import Selection

__all__ = ["QuadraticFunctional", "QuadraticVolume"]


class QuadraticFunctional(Functional, metaclass=ABCMeta):
    """Base class of a functional summed over the quadrature points of quadratic tetrahedra
    (see the module docstring).

    Parameters
    ----------
    elements : QuadraticTetrahedra
        The elements, on the vertices of the meshes the functional is evaluated on.
    """

    grade = 3

    def __init__(self, elements: QuadraticTetrahedra) -> None:
        if not isinstance(elements, QuadraticTetrahedra):
            raise FunctionalError(f"{type(self).__name__} needs QuadraticTetrahedra, got {type(elements).__name__}")
        self.quadratic = elements

    # -- the kernels a subclass writes --------------------------------------------------
    def point_values(self, G: FloatArray) -> FloatArray:
        """``W (n, q)``; by default the values of :meth:`point_gradients`."""
        return self.point_gradients(G)[0]

    @abstractmethod
    def point_gradients(self, G: FloatArray) -> tuple[FloatArray, FloatArray]:
        """``(W (n, q), dW/dG (n, q, 3, 3))`` at the points' Jacobians ``G``."""

    @abstractmethod
    def point_hessians(self, G: FloatArray) -> FloatArray:
        """``d2W / dG_ij dG_kl`` ``(n, q, 3, 3, 3, 3)`` at the points' Jacobians ``G``."""

    # -- the functional -------------------------------------------------------------------
    def _jacobians(self, mesh: Mesh, selection: Selection | None) -> FloatArray:
        if selection is not None:
            raise FunctionalError(f"{type(self).__name__} covers every quadratic element: it takes no selection")
        return self.quadratic.jacobians(self.quadratic.check_vertices(mesh.vertices))

    def total(self, mesh: Mesh, selection: Selection | None = None) -> float:
        return float(np.sum(self.point_values(self._jacobians(mesh, selection))))

    def value_and_gradient(self, mesh: Mesh, selection: Selection | None = None) -> tuple[float, FloatArray]:
        W, dW = self.point_gradients(self._jacobians(mesh, selection))
        return float(np.sum(W)), self.quadratic.scatter_gradient(dW)

    def gradient(self, mesh: Mesh, selection: Selection | None = None) -> FloatArray:
        return self.value_and_gradient(mesh, selection)[1]

    def element_hessians_at(self, mesh: Mesh) -> FloatArray:
        """The exact element blocks ``(n, 10, 3, 10, 3)`` at ``mesh``'s state."""
        return self.quadratic.element_hessians(self.point_hessians(self._jacobians(mesh, None)))

    def hessian(self, mesh: Mesh, selection: Selection | None = None, psd: bool = False) -> sp.csr_matrix:
        """The exact Hessian; ``psd=True``: each element's 30 x 30 block projected onto the
        positive semidefinite cone first (the convex model Newton falls back on)."""
        blocks = self.quadratic.element_hessians(self.point_hessians(self._jacobians(mesh, selection)))
        if psd:
            blocks = psd_blocks(blocks)
        return self.quadratic.scatter_hessian(blocks)

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.quadratic.n} quadratic tetrahedra, quadrature order {self.quadratic.order})"


class QuadraticVolume(QuadraticFunctional):
    """The volume enclosed by quadratic tetrahedra, ``sum_q weight * sign * det G`` (exact with
    the default quadrature: the Jacobian's determinant is cubic in ``xi``)."""

    def point_gradients(self, G):
        w = self.quadratic.weights * self.quadratic.sign[:, None]  # (n, q)
        return w * det3(G), w[:, :, None, None] * cofactor3(G)

    def point_hessians(self, G):
        w = self.quadratic.weights * self.quadratic.sign[:, None]
        return w[:, :, None, None, None, None] * det3_hessian(G)
