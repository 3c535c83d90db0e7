"""Holding a body's mean rotation relative to its reference: the gauge of a rotation-blind energy.

An isotropic energy on a reference that is itself rotationally symmetric (a ball) does not
change when the material is relabelled by a rotation, ``x(X) -> x(Q X)``: the deformed body
is the same, its points are named differently, and every constraint that acts on the deformed
body (an obstacle, an enclosed volume) holds as before.  The continuum's minimizers therefore
come in families, one per rotation ``Q``.  A mesh breaks that symmetry only by its
discreteness, so the discrete minimum lies in a valley of nearly equal energies whose floor the
mesh's facets set: the valley's directions are the softest modes of the Hessian, and soften
faster than the rest as the mesh is refined.  Newton crawls along such a valley, and which
point of it a run ends at depends on its path (the hydrogel study's answers ended turned
against their reference; its spectra and turns: docs/speed-accuracy.md).

:class:`MeanRotation` removes the valley: it holds the antisymmetric part of the body's
weighted moment ``M = sum_i w_i x_i (X_i - X_bar)^T`` at zero (three rows in 3D, one in 2D),
that is, the rotation of ``M``'s polar decomposition at the identity.  Every family of
relabelled minimizers meets that set once (choose ``Q`` from the polar decomposition of ``M``),
so on a symmetric reference the constraint changes nothing the continuum can tell, only which
member of the family the discrete solve is asked for; its multipliers are the torque the
mesh's facets exert along the valley, which vanishes as the mesh is refined.  On a reference
that is not rotationally symmetric (an ellipsoid, a cube), or with an energy that depends on
the reference position's direction, the relabelling is no symmetry and the constraint would
hold a real rotation: do not use it there.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.sparse as sp

from .._typing import ArrayLike, FloatArray
from ..errors import ParameterError
from .base import Constraint
from .rows import ConstraintRows

__all__ = ["MeanRotation"]


def _lumped_measures(mesh: Any, vertices: FloatArray) -> FloatArray:
    """Each vertex's share of the top-grade elements' measure, at ``vertices``."""
    k = mesh.max_grade
    cells = np.asarray(mesh.cells(k))
    measures = mesh.with_vertices(vertices).measures(k)
    shares = np.repeat(measures / cells.shape[1], cells.shape[1])
    return np.bincount(cells.ravel(), weights=shares, minlength=mesh.nv).astype(float)


class MeanRotation(Constraint):
    """The body's mean rotation against ``reference`` held at zero (module docstring).

    Parameters
    ----------
    reference : (nv, dim) array, optional
        The reference positions ``X`` of the mesh's vertices (default: the vertices when the
        constraint is added to a problem).  Pass it when the solve starts elsewhere (from a
        previous answer, say): the gauge is the reference's, not the start's.
    weights : (nv,) array, optional
        Positive weight of each vertex (default: its share of the reference's top-grade
        measure, so the rows approximate the integral ``int (X - X_bar) x x dX`` on any mesh).

    Examples
    --------
    >>> import numpy as np, shapeopt as so
    >>> ball = so.meshgen.ball(1.0, h=0.6)
    >>> hold = so.constraints.MeanRotation()
    >>> prob = so.OptimizationProblem(ball)
    >>> _ = prob.add_constraint(hold)
    >>> c, s = np.cos(0.1), np.sin(0.1)           # a rotation by 0.1 about z
    >>> turned = ball.with_vertices(ball.vertices @ np.array([[c, s, 0], [-s, c, 0], [0, 0, 1]]))
    >>> bool(np.allclose(hold.residual(ball), 0, atol=1e-14))
    True
    >>> int(np.argmax(np.abs(hold.residual(turned))))  # the turn shows about its own axis
    2
    """

    dense = True

    def __init__(self, reference: ArrayLike | None = None, weights: ArrayLike | None = None) -> None:
        self.reference = None if reference is None else np.array(reference, dtype=float)
        self.weights = None if weights is None else np.array(weights, dtype=float)
        if self.reference is not None and (self.reference.ndim != 2 or self.reference.shape[1] not in (2, 3)):
            raise ParameterError(f"MeanRotation's reference must be an (nv, 2) or (nv, 3) array of vertex positions, "
                                 f"got shape {self.reference.shape}")
        if self.weights is not None and not (self.weights.ndim == 1 and np.all(self.weights > 0)
                                             and np.all(np.isfinite(self.weights))):
            raise ParameterError("MeanRotation's weights must be one positive finite number per vertex")
        self._jacobian: sp.csr_matrix | None = None
        self._target: FloatArray | None = None

    # -- set-up -------------------------------------------------------------------------
    def freeze(self, mesh: Any) -> None:
        if self.reference is None:
            self.reference = mesh.vertices.copy()
        X = self.reference
        if X.shape != mesh.vertices.shape:
            raise ParameterError(f"MeanRotation's reference has shape {X.shape}, the mesh's vertices "
                                 f"{mesh.vertices.shape}: pass the reference positions of this mesh's vertices")
        w = _lumped_measures(mesh, X) if self.weights is None else self.weights
        if w.shape != (mesh.nv,) or not np.all(w > 0):
            raise ParameterError("MeanRotation needs one positive weight per vertex (a vertex in no element has "
                                 "none: remove it, or pass weights)")
        w = w / w.sum()
        a = X - w @ X  # about the weighted centroid: translations do not rotate
        self._jacobian = _moment_jacobian(w[:, None] * a)
        self._target = self._jacobian @ X.ravel()

    def _rows_matrix(self) -> sp.csr_matrix:
        if self._jacobian is None:
            raise ParameterError("MeanRotation has not been added to a problem yet: add it with "
                                 "problem.add_constraint(constraint)")
        return self._jacobian

    @property
    def jacobian(self) -> sp.csr_matrix:
        """The rows' constant Jacobian over the vertex coordinates (vertex-major), ``(3, nv * 3)``
        in 3D, ``(1, nv * 2)`` in 2D."""
        return self._rows_matrix()

    def residual(self, mesh: Any) -> FloatArray:
        """The weighted mean rotation of ``mesh``'s vertices against the reference (its
        moment's antisymmetric part as an axial vector: ``(3,)`` in 3D, ``(1,)`` in 2D)."""
        return self._rows_matrix() @ np.asarray(mesh.vertices, dtype=float).ravel() - self._target

    # -- the constraint protocol ----------------------------------------------------------
    def rows(self, state: Any, layout: Any) -> ConstraintRows:
        J = self._rows_matrix()
        residual = J @ state.mesh.vertices.ravel() - self._target
        return ConstraintRows.of(self, residual, layout.place_columns([(layout.vertex_block, J)], J.shape[0]))

    def curvature(self, state: Any, layout: Any, weights: FloatArray) -> sp.spmatrix:
        return sp.csr_matrix((layout.n, layout.n))  # the rows are linear in the positions

    def __str__(self) -> str:
        return "constraint: the mean rotation against the reference held at zero"


def _moment_jacobian(wa: FloatArray) -> sp.csr_matrix:
    """The rows ``sum_i wa_i x x_i`` (3D: three, one per axis; 2D: one) as a sparse matrix over
    the vertex-major coordinates ``x.ravel()``."""
    nv, dim = wa.shape
    ids = np.arange(nv)
    if dim == 2:
        # (a x x)_z = a_x x_y - a_y x_x
        return sp.csr_matrix((np.concatenate([-wa[:, 1], wa[:, 0]]),
                              (np.zeros(2 * nv, dtype=int), np.concatenate([2 * ids, 2 * ids + 1]))), shape=(1, 2 * nv))
    rows, cols, vals = [], [], []
    # (a x x)_k = sum over (j, l) of eps_klj a_l x_j
    for k, j, l, sign in ((0, 2, 1, 1.0), (0, 1, 2, -1.0), (1, 0, 2, 1.0), (1, 2, 0, -1.0), (2, 1, 0, 1.0),
                          (2, 0, 1, -1.0)):
        rows.append(np.full(nv, k))
        cols.append(3 * ids + j)
        vals.append(sign * wa[:, l])
    return sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(3, 3 * nv))
