"""Per-element Cauchy–Green strain between two states of one mesh (the paper's §3).

The paper compares the confined equilibrium with the unconfined one element by element.  For
an element with vertices ``v_0 .. v_k`` the edge vectors ``s_i = v_i - v_0`` give the Gram
matrix ``G_ij = s_i . s_j`` (``k x k``); with ``G`` from the deformed (confined) state and
``G_ref`` from the reference (unconfined) state,

    CG = G_ref^-1 G.

If ``S`` and ``S_ref`` are the ``(dim, k)`` edge matrices and ``F`` the element's deformation
gradient (``S = F S_ref``), then ``CG = (S_ref^T S_ref)^-1 S_ref^T F^T F S_ref``, which is
similar to the right Cauchy–Green tensor ``F^T F`` restricted to the element.  Its
invariants (trace, determinant, second invariant) are therefore those of ``F^T F``:
independent of the vertex numbering and of rigid motions of either state.
"""

from typing import NamedTuple

import numpy as np

from shapeopt.errors import MeshError

__all__ = ["cauchy_green", "invariants", "strain_invariants", "gram_matrices", "StrainInvariants"]


class StrainInvariants(NamedTuple):
    """The three principal invariants of a stack of Cauchy–Green tensors, one value per element.

    Attributes
    ----------
    I1 : ndarray (n,)
        ``tr CG`` (3 for no strain in 3D).
    I2 : ndarray (n,)
        ``(tr(CG)^2 - tr(CG^2)) / 2`` (3 for no strain in 3D).
    I3 : ndarray (n,)
        ``det CG``, the squared local volume ratio (1 for no volume change).
    """

    I1: np.ndarray
    I2: np.ndarray
    I3: np.ndarray


def gram_matrices(X):
    """Gram matrices ``G_ij = s_i . s_j`` of stacked element coordinates.

    Parameters
    ----------
    X : ndarray (n, k+1, dim)
        Vertex coordinates of ``n`` grade-k elements.

    Returns
    -------
    ndarray (n, k, k)
    """
    S = X[:, 1:, :] - X[:, :1, :]
    return np.einsum("nid,njd->nij", S, S)


def _grade_cells(mesh, grade):
    grade = mesh.max_grade if grade is None else int(grade)
    if grade < 1 or grade > mesh.max_grade:
        raise MeshError(f"grade must be between 1 and the mesh's top grade {mesh.max_grade}, got {grade}")
    return grade, mesh.cells(grade)


def cauchy_green(reference_mesh, deformed_mesh, grade=None):
    """Cauchy–Green tensor ``CG = G_ref^-1 G`` of every element of two states of one mesh.

    Parameters
    ----------
    reference_mesh : shapeopt.Mesh
        The reference state (in the paper: the unconfined swollen gel).
    deformed_mesh : shapeopt.Mesh
        The deformed state (the confined gel); the same vertices and elements, moved.
    grade : int, optional
        Element grade (default: the top grade, tetrahedra in 3D).

    Returns
    -------
    ndarray (n, k, k)
        One ``k x k`` tensor per grade-k element, in the order of ``mesh.cells(grade)``.

    Raises
    ------
    MeshError
        If the meshes do not share their topology (vertex count, dimension, elements), or if
        a reference element is degenerate (zero measure), which makes ``G_ref`` singular.

    Examples
    --------
    >>> import numpy as np, shapeopt as so
    >>> m = so.meshgen.ball(1.0, h=0.4)
    >>> stretched = m.with_vertices(m.vertices * [2.0, 1.0, 1.0])
    >>> CG = cauchy_green(m, stretched)
    >>> np.allclose(invariants(CG).I1, 6.0)
    True
    """
    if reference_mesh.nv != deformed_mesh.nv or reference_mesh.dim != deformed_mesh.dim:
        raise MeshError(
            "the reference and deformed meshes must have the same vertices: got "
            f"{reference_mesh.nv} vertices in {reference_mesh.dim}D and "
            f"{deformed_mesh.nv} vertices in {deformed_mesh.dim}D"
        )
    grade, cells = _grade_cells(reference_mesh, grade)
    if deformed_mesh.max_grade < grade:
        raise MeshError(f"the deformed mesh has no grade-{grade} elements")
    other = deformed_mesh.cells(grade)
    if cells.shape != other.shape or not np.array_equal(cells, other):
        raise MeshError(
            f"the reference and deformed meshes have different grade-{grade} elements; the "
            "Cauchy–Green tensor needs one mesh topology in two states (refine or re-mesh "
            "both states together)"
        )
    G_ref = gram_matrices(reference_mesh.vertices[cells])
    G = gram_matrices(deformed_mesh.vertices[cells])
    # a degenerate reference element has a singular Gram matrix: name it instead of dividing by 0
    det_ref = np.linalg.det(G_ref)
    scale = np.einsum("nii->n", G_ref) ** grade
    bad = np.flatnonzero(~(det_ref > 1e-14 * scale))
    if bad.size:
        raise MeshError(
            f"reference element {int(bad[0])} (vertices {cells[bad[0]].tolist()}) is degenerate; "
            f"{bad.size} reference element(s) have zero measure, so their strain is undefined"
        )
    return np.linalg.solve(G_ref, G)


def invariants(CG):
    """Principal invariants ``I1 = tr CG``, ``I2``, ``I3 = det CG`` of a stack of tensors.

    Parameters
    ----------
    CG : array_like (n, k, k)
        E.g. the output of :func:`cauchy_green`.

    Returns
    -------
    StrainInvariants
        Named tuple ``(I1, I2, I3)`` of ``(n,)`` arrays.

    Examples
    --------
    >>> import numpy as np
    >>> inv = invariants(np.eye(3)[None] * 4.0)
    >>> float(inv.I1[0]), float(inv.I2[0]), float(inv.I3[0])
    (12.0, 48.0, 64.0)
    """
    C = np.asarray(CG, dtype=float)
    if C.ndim == 2:
        C = C[None]
    if C.ndim != 3 or C.shape[1] != C.shape[2]:
        raise MeshError(f"CG must be a stack of square matrices (n, k, k), got shape {np.shape(CG)}")
    I1 = np.einsum("nii->n", C)
    trace_of_square = np.einsum("nij,nji->n", C, C)
    I2 = 0.5 * (I1 * I1 - trace_of_square)
    I3 = np.linalg.det(C)
    return StrainInvariants(I1, I2, I3)


def strain_invariants(reference_mesh, deformed_mesh, grade=None):
    """``invariants(cauchy_green(reference_mesh, deformed_mesh, grade))`` in one call."""
    return invariants(cauchy_green(reference_mesh, deformed_mesh, grade))
