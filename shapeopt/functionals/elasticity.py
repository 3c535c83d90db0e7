"""Linear elasticity relative to a reference mesh, with exact gradient and Hessian.

Morpho's definition (``src/geometry/functionals/elasticity.c`` and the ``LinearElasticity``
entry of ``help/functionals.md``), ported one-to-one.  For each grade-k element let ``E``
(``k x dim``) hold the current edge vectors ``x_a - x_0`` and ``E0`` the reference ones; their
Gram matrices are ``G = E E^T`` (current) and ``G0 = E0 E0^T`` (reference).  With
``A = G0^-1`` the Cauchy-Green strain is

    C = (A G - I) / 2

(Morpho multiplies ``G G0^-1``; both products have the same traces, which is all the energy
uses), and the element energy, for unit Young's modulus, is

    W = V0 [mu tr(C^2) + lambda/2 tr(C)^2],   mu = 1/(2(1+nu)),  lambda = nu/((1+nu)(1-2nu))

with ``V0`` the element's reference measure.  ``W`` is a quartic polynomial in the current
positions, so its derivatives are exact and cheap.  Treating the entries of ``G`` as
independent, ``Q = dW/dG = V0 [mu/2 (A G A - A) + lambda/4 (tr(A G) - k) A]`` (symmetric) and

    dW/dE = 2 Q E
    d2W / dE_ci dE_dj = 2 Q_cd delta_ij + V0 [mu (A_cd R_ij + P_cj P_di) + lambda P_ci P_dj]

with ``P = A E`` (``k x dim``) and ``R = E^T A E`` (``dim x dim``).  Edge-vector derivatives
become vertex derivatives through ``E = D X``, ``D = [-1 | I]``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..errors import FunctionalError, MeshError, ParameterError
from ..mesh import measure as _m
from .base import Functional

if TYPE_CHECKING:
    from ..mesh.mesh import Mesh

__all__ = ["LinearElasticity", "lame_parameters"]

# A reference element whose Gram determinant is this small relative to the product of its
# squared edge lengths (a squared sine of its angles) has no well-defined strain.
_DEGENERATE_RATIO = 1e-12


def lame_parameters(poisson_ratio: float) -> tuple[float, float]:
    """Lamé parameters ``(mu, lambda)`` for unit Young's modulus, as in Morpho.

    Parameters
    ----------
    poisson_ratio : float
        Poisson's ratio ``nu`` in ``(-1, 1/2)``.

    Returns
    -------
    mu, lam : float
        ``1/(2(1+nu))`` and ``nu/((1+nu)(1-2nu))``.
    """
    nu = _check_poisson(poisson_ratio)
    return 0.5 / (1.0 + nu), nu / ((1.0 + nu) * (1.0 - 2.0 * nu))


def _check_poisson(value):
    try:
        nu = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"poisson_ratio must be a number, got {value!r}") from None
    if not np.isfinite(nu) or not -1.0 < nu < 0.5:
        raise ParameterError(
            f"poisson_ratio must lie strictly between -1 and 0.5 (the Lamé parameters diverge at "
            f"the ends), got {value!r}"
        )
    return nu


def _is_integer(value):
    return isinstance(value, (int, np.integer)) and not isinstance(value, bool) or (
        isinstance(value, (float, np.floating)) and float(value).is_integer()
    )


def _edge_to_vertex_matrix(k):
    """``D`` with ``E = D X``: shape ``(k, k+1)``."""
    D = np.zeros((k, k + 1))
    D[:, 0] = -1.0
    D[:, 1:] = np.eye(k)
    return D


class LinearElasticity(Functional):
    """Linear elastic energy of a mesh relative to a reference configuration (Morpho's
    ``LinearElasticity``), with exact gradient and Hessian.

    Parameters
    ----------
    reference : Mesh
        The undeformed mesh; the mesh passed to ``total``/``gradient``/... must have the same
        elements of the functional's grade.  Its inverse Gram matrices and element measures are
        computed once here.  Call :meth:`update` after changing the reference.
    poisson_ratio : float
        Poisson's ratio ``nu`` in ``(-1, 1/2)``; Morpho's default 0.3.  Young's modulus is 1:
        scale with a prefactor.
    grade : int, optional
        Grade of the elastic elements (1 edges, 2 triangles, 3 tetrahedra); defaults to the
        reference mesh's top grade, as in Morpho.  Elements may be embedded in a higher
        dimension (triangles in 3D, edges in 2D/3D).

    Raises
    ------
    ParameterError
        For a Poisson ratio outside ``(-1, 1/2)`` or a bad grade.
    MeshError
        If a reference element is degenerate (zero length, area or volume); the message names
        the element.

    Notes
    -----
    ``C = (G0^-1 G - I)/2`` is the discrete Green-Lagrange strain: for an affine map
    ``x -> L x`` of a full-dimensional element it equals ``(L^T L - I)/2`` exactly, so the
    energy of a uniform deformation is the continuum density times the reference measure.
    """

    grade: int
    reference: Mesh

    def __init__(self, reference: Mesh, poisson_ratio: float = 0.3, grade: int | None = None) -> None:
        if not hasattr(reference, "cells") or not hasattr(reference, "vertices"):
            raise ParameterError(f"reference must be a shapeopt.Mesh, got {type(reference).__name__}")
        if grade is None:
            grade = reference.max_grade
        if not _is_integer(grade) or not 1 <= int(grade) <= reference.max_grade:
            raise ParameterError(
                f"grade must be an integer between 1 and the reference mesh's top grade "
                f"{reference.max_grade}, got {grade!r}"
            )
        self.grade = int(grade)
        self.poisson_ratio = poisson_ratio
        self.update(reference)

    # -- parameters -----------------------------------------------------------------------
    @property
    def poisson_ratio(self) -> float:
        """Poisson's ratio; setting it updates the Lamé parameters (Morpho's ``poissonratio``)."""
        return self._poisson_ratio

    @poisson_ratio.setter
    def poisson_ratio(self, value: float) -> None:
        self._poisson_ratio = _check_poisson(value)
        self._mu, self._lambda = lame_parameters(self._poisson_ratio)

    @property
    def mu(self) -> float:
        """Shear modulus (first Lamé parameter for unit Young's modulus)."""
        return self._mu

    @property
    def lam(self) -> float:
        """Lamé's lambda for unit Young's modulus."""
        return self._lambda

    def update(self, reference: Mesh | None = None) -> None:
        """Recompute the cached reference data, optionally from a new reference mesh.

        Morpho's ``update()`` / ``update(newref)``.
        """
        if reference is None:
            reference = self.reference
        k = self.grade
        if k > reference.max_grade:
            raise ParameterError(f"the reference mesh has no grade-{k} elements (top grade {reference.max_grade})")
        cells = reference.cells(k)
        if cells.shape[0] == 0:
            raise MeshError(f"the reference mesh has no grade-{k} elements")
        E0 = _m.edge_vectors(reference.vertices[cells])
        G0 = np.einsum("nai,nbi->nab", E0, E0)
        diag = np.einsum("naa->na", G0)
        scale = np.prod(diag, axis=1)
        det = np.linalg.det(G0)
        with np.errstate(invalid="ignore", divide="ignore"):
            ratio = np.where(scale > 0, det / scale, 0.0)
        bad = np.flatnonzero(~(ratio > _DEGENERATE_RATIO))
        if bad.size:
            e = int(bad[0])
            raise MeshError(
                f"reference grade-{k} element {e} {cells[e].tolist()} is degenerate (zero "
                f"{['', 'length', 'area', 'volume'][k]}; {bad.size} such element(s)): linear "
                "elasticity needs a non-degenerate reference state"
            )
        self.reference = reference
        self._reference_cells = cells
        self._inverse_gram = np.linalg.inv(G0)
        self._reference_measure = _m.measure(reference.vertices[cells])

    # -- protocol -------------------------------------------------------------------------
    def element_data(self, mesh, grade):
        cells = mesh.cells(grade)
        ref = self._reference_cells
        if cells is not ref and (cells.shape != ref.shape or not np.array_equal(cells, ref)):
            raise FunctionalError(
                f"LinearElasticity: the mesh's grade-{grade} elements differ from the reference "
                f"mesh's ({cells.shape[0]} vs {ref.shape[0]}): deform the reference mesh's "
                "vertices without changing its topology, or call update(new_reference)"
            )
        return {"inverse_gram": self._inverse_gram, "reference_measure": self._reference_measure}

    def _strain_terms(self, el):
        E = _m.edge_vectors(el.X)
        A = el.data["inverse_gram"]
        G = np.einsum("nai,nbi->nab", E, E)
        AG = A @ G
        k = E.shape[1]
        tr = np.einsum("naa->n", AG) - k  # tr(AG) - k = 2 tr C
        return E, A, AG, tr, k

    def element_values(self, el):
        _, _, AG, tr, k = self._strain_terms(el)
        C = 0.5 * (AG - np.eye(k))
        trCC = np.einsum("nab,nba->n", C, C)
        return el.data["reference_measure"] * (self._mu * trCC + 0.125 * self._lambda * tr**2)

    def _dW_dG(self, el, A, AG, tr):
        # Q = V0 [mu/2 (A G A - A) + lambda/4 (tr(AG) - k) A]
        V0 = el.data["reference_measure"][:, None, None]
        AGA = AG @ A
        return V0 * (0.5 * self._mu * (AGA - A) + 0.25 * self._lambda * tr[:, None, None] * A)

    def element_gradients(self, el):
        E, A, AG, tr, k = self._strain_terms(el)
        C = 0.5 * (AG - np.eye(k))
        trCC = np.einsum("nab,nba->n", C, C)
        values = el.data["reference_measure"] * (self._mu * trCC + 0.125 * self._lambda * tr**2)
        Q = self._dW_dG(el, A, AG, tr)
        dE = 2.0 * Q @ E
        D = _edge_to_vertex_matrix(k)
        return values, np.einsum("ca,nci->nai", D, dE)

    def element_hessians(self, el):
        E, A, AG, tr, k = self._strain_terms(el)
        Q = self._dW_dG(el, A, AG, tr)
        V0 = el.data["reference_measure"]
        P = A @ E  # (n, k, dim)
        R = np.einsum("nci,ncj->nij", E, P)  # E^T A E, (n, dim, dim)
        dim = E.shape[2]
        # Every term of d2W/dE2 factorizes into an edge-pair part and a coordinate-pair part,
        # so the vertex Hessian D^T (d2W/dE2) D is built from D^T Q D, D^T A D and D^T P.
        D = _edge_to_vertex_matrix(k)
        Qv = D.T @ Q @ D
        Av = (D.T @ A @ D) * (self._mu * V0)[:, None, None]
        Pv = D.T @ P  # (n, k+1, dim)
        Pw = Pv * np.sqrt(V0)[:, None, None]  # V0 >= 0: split it between both factors
        outer = Pw[:, :, :, None, None] * Pw[:, None, None, :, :]  # V0 Pv_ai Pv_bj
        H = self._lambda * outer
        H += self._mu * outer.transpose(0, 1, 4, 3, 2)  # mu V0 Pv_aj Pv_bi
        H += Av[:, :, None, :, None] * R[:, None, :, None, :]  # mu A_ab R_ij
        H += (2.0 * Qv)[:, :, None, :, None] * np.eye(dim)[None, None, :, None, :]  # 2 Q_ab delta_ij
        return H

    def __repr__(self):
        return f"LinearElasticity(poisson_ratio={self._poisson_ratio!r}, grade={self.grade})"
