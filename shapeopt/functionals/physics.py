"""Physical energies built from geometry: surface tension and gravity."""

from __future__ import annotations

import numbers
from typing import TYPE_CHECKING

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike

from .._typing import FloatArray

from ..errors import FunctionalError, ParameterError
from ..mesh import measure as _m
from .base import Functional

if TYPE_CHECKING:
    from ..mesh.mesh import Mesh

__all__ = ["SurfaceTension", "Gravity"]


def _finite(name, value):
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a number, got {value!r}") from None
    if not np.isfinite(v):
        raise ParameterError(f"{name} must be finite, got {value!r}")
    return v


class SurfaceTension(Functional):
    """``sigma`` times the measure of the boundary (area of a body's surface in 3D, perimeter
    of a region in 2D).

    Acts on the faces of the top grade; without a selection it takes the boundary faces,
    so ``prob.add_energy(SurfaceTension(0.1))`` on a tetrahedral gel is its surface energy.
    """

    def __init__(self, sigma: float = 1.0) -> None:
        self.sigma: float = _finite("sigma", sigma)

    def element_grade(self, mesh):
        return max(mesh.max_grade - 1, 0)

    def prepare(self, mesh, grade):
        """The boundary selection, the default one."""
        from ..selection import Selection

        return {"boundary": Selection(mesh, boundary=True)}

    def default_selection(self, mesh):
        return self.prepared(mesh)["boundary"]

    def element_values(self, el):
        return self.sigma * _m.measure_T(el.scratch_XT())

    def element_gradients(self, el):
        value, GT = _m.measure_gradient_T(el.scratch_XT())
        return self.sigma * value, (self.sigma * GT).transpose(2, 1, 0)

    def element_hessians(self, el):
        return self.sigma * _m.measure_hessian(el.X)


class Gravity(Functional):
    """Gravitational potential energy of a body, ``integral of g . x dm`` over the top grade.

    A deforming body's mass is fixed by its undeformed state, so by default ``density`` is
    mass per *reference* measure: each element carries the mass ``density * |e|_reference``
    of its element in ``reference`` (a mesh with the same topology, the undeformed state),
    wherever and however large it is now.  The energy is then linear in the vertex
    positions, and translating the body changes it by a constant only: where the origin is
    does not change the answer.  A swelling gel that takes up a neutrally buoyant solvent
    keeps its (buoyant) weight this way.

    ``per="current"`` makes ``density`` mass per *current* measure instead (a fluid region
    whose elements are not material, such as a droplet at fixed volume): the mass of an
    element then changes with its measure, so on a body whose measure changes the energy
    also charges growth in proportion to height, and the answer depends on where the origin
    is.  Use it only where the measure is held fixed or the mass really follows it.

    Parameters
    ----------
    density : float or array_like
        Mass per unit measure (volume in 3D, area in 2D), of the reference (default) or of
        the current state.  With ``per="reference"`` it may be one number per top-grade
        element (a graded body: a gel's polymer fraction times the polymer's buoyant
        density, say).
    g : float or array_like
        A number is the strength of gravity pulling towards -x_last (the energy is
        ``mass * g * height``).  A vector is the gravitational acceleration itself
        (e.g. ``(0, 0, -9.81)``) and the energy is ``-mass * g . x``.
    reference : Mesh, optional
        The undeformed state whose element measures give the masses; required with
        ``per="reference"`` (the default).
    per : {"reference", "current"}
        Which measure ``density`` is per.

    Raises
    ------
    ParameterError
        If ``per="reference"`` comes without a reference, or the density or ``g`` is not
        finite.
    """

    def __init__(self, density: float | ArrayLike = 1.0, g: float | ArrayLike = 9.81, *,
                 reference: Mesh | None = None, per: str = "reference") -> None:
        if per not in ("reference", "current"):
            raise ParameterError(f"per must be 'reference' or 'current', got {per!r}")
        self.per: str = per
        self.g: float | FloatArray
        self._up: FloatArray | None
        self.density: float | FloatArray
        if np.ndim(density) == 0:
            self.density = _finite("density", density)
        elif per == "current":
            raise ParameterError("a density per element needs per='reference' (element masses of a reference); "
                                 "with per='current' give one number")
        else:
            self.density = np.asarray(density, dtype=float)
            if self.density.ndim != 1 or not np.all(np.isfinite(self.density)):
                raise ParameterError("density must be a finite number or one finite number per element")
        if isinstance(g, numbers.Number):
            self.g = _finite("g", g)
            self._up = None
        else:
            vec = np.asarray(g, dtype=float)
            if vec.ndim != 1 or not np.all(np.isfinite(vec)):
                raise ParameterError(f"g must be a number or a finite vector, got {g!r}")
            self.g = vec
            self._up = -vec
        self.reference: Mesh | None = None
        self._mass: FloatArray | None = None
        if per == "reference":
            if reference is None:
                raise ParameterError(
                    "Gravity's density is mass per reference measure (a deforming body's mass is fixed by its "
                    "undeformed state): pass reference=<the undeformed mesh>, e.g. Gravity(density, g, "
                    "reference=mesh.copy()), or per='current' for a density per current measure (a fluid)")
            self._set_reference(reference)

    def _set_reference(self, reference):
        if not hasattr(reference, "cells") or not hasattr(reference, "vertices"):
            raise ParameterError(f"reference must be a shapeopt.Mesh, got {type(reference).__name__}")
        k = reference.max_grade if self.grade is None else int(self.grade)
        measures = _m.measure(reference.vertices[reference.cells(k)])
        density = np.asarray(self.density, dtype=float)
        if density.ndim == 1 and density.shape[0] != measures.shape[0]:
            raise ParameterError(f"density has {density.shape[0]} values, the reference has "
                                 f"{measures.shape[0]} grade-{k} elements: give one per element")
        self.reference = reference
        self._mass = density * measures

    @property
    def mass(self) -> float:
        """The total mass: fixed with ``per="reference"``, the current one's is not known here."""
        if self._mass is None:
            raise ParameterError("with per='current' the mass follows the current measure: "
                                 "evaluate density * measure on the mesh")
        return float(self._mass.sum())

    def _weight(self, dim):
        """The vector w with energy density ``w . x`` per unit mass."""
        if self._up is None:
            w = np.zeros(dim)
            w[-1] = self.g
            return w
        if self._up.shape[0] != dim:
            raise ParameterError(f"g has {self._up.shape[0]} components, the mesh is {dim}D")
        return self._up

    def element_data(self, mesh, grade):
        if self._mass is None:
            return {}
        if mesh.count(grade) != self._mass.shape[0]:
            raise FunctionalError(
                f"Gravity was built on a reference with {self._mass.shape[0]} grade-{grade} elements; this mesh "
                f"has {mesh.count(grade)}: evaluate it on meshes with the reference's topology")
        return {"mass": self._mass}

    def element_values(self, el):
        w = self._weight(el.X.shape[2])
        height = el.X.mean(axis=1) @ w
        if self._mass is not None:
            return el.data["mass"] * height
        return self.density * _m.measure(el.X) * height

    def element_gradients(self, el):
        w = self._weight(el.X.shape[2])
        kp1 = el.X.shape[1]
        height = el.X.mean(axis=1) @ w
        if self._mass is not None:
            mass = el.data["mass"]
            grad = np.broadcast_to((mass / kp1)[:, None, None] * w[None, None, :], el.X.shape).copy()
            return mass * height, grad
        m, dm = _m.measure_gradient(el.X)
        m, dm = self.density * m, self.density * dm
        grad = dm * height[:, None, None] + (m / kp1)[:, None, None] * w[None, None, :]
        return m * height, grad

    def hessian(self, mesh, selection=None, psd=False):
        if self._mass is None:
            return super().hessian(mesh, selection, psd)
        n = mesh.nv * mesh.dim  # linear in the positions: no blocks to assemble
        return sp.csr_matrix((n, n))

    def element_hessians(self, el):
        n, kp1, dim = el.X.shape
        if self._mass is not None:  # linear in the positions
            return np.zeros((n, kp1, dim, kp1, dim))
        w = self.density * self._weight(dim)
        _, dm = _m.measure_gradient(el.X)
        height = el.X.mean(axis=1) @ w
        H = _m.measure_hessian(el.X) * height[:, None, None, None, None]
        # d2(m h) = h d2m + dm (x) dh + dh (x) dm, with dh/dx_bj = w_j / (k+1) for every b
        H += np.einsum("nai,j->naij", dm, w / kp1)[:, :, :, None, :]
        H += np.einsum("i,nbj->nibj", w / kp1, dm)[:, None, :, :, :]
        return H
