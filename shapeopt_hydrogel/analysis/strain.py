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

The per-element values are piecewise constant, so a picture of them shows the mesh as much
as the strain.  :func:`vertex_average` turns them into a continuous piecewise-linear field
(each vertex gets the volume-weighted mean of the elements around it) and
:func:`slice_values` evaluates such a field on the corners of a planar cross-section, which
is how the strain slice is drawn smooth; :func:`slice_corner_average` does the same with
only the cross-section at hand.
"""

from typing import NamedTuple

import numpy as np

from shapeopt.errors import MeshError

__all__ = ["cauchy_green", "invariants", "strain_invariants", "gram_matrices", "StrainInvariants",
           "vertex_average", "slice_values", "slice_corner_average"]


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


def vertex_average(mesh, element_values, grade=None):
    """Per-element values averaged to the vertices, each element weighted by its measure.

    ``value[v] = sum_e |e| value_e / sum_e |e|`` over the grade-``grade`` elements ``e``
    holding vertex ``v`` (volumes of tetrahedra by default).  Interpolated linearly inside
    each element, the result is a continuous field; a field that is uniform over the
    elements stays that uniform value.  Vertices in no element get NaN.

    Parameters
    ----------
    mesh : shapeopt.Mesh
    element_values : array_like (n_elements,)
        One value per element, in the order of ``mesh.cells(grade)`` (e.g. ``I1``).
    grade : int, optional
        Element grade (default: the top grade).

    Returns
    -------
    ndarray (nv,)

    Examples
    --------
    >>> import numpy as np, shapeopt as so
    >>> m = so.meshgen.ball(1.0, h=0.4)
    >>> np.allclose(vertex_average(m, np.full(m.count(3), 3.0)), 3.0)
    True
    """
    grade, cells = _grade_cells(mesh, grade)
    values = np.asarray(element_values, dtype=float)
    if values.shape != (cells.shape[0],):
        raise MeshError(f"element_values must hold one value per grade-{grade} element ({cells.shape[0]}), "
                        f"got shape {values.shape}")
    weights = np.abs(mesh.measures(grade))
    k = cells.shape[1]
    total = np.bincount(cells.ravel(), weights=np.repeat(weights * values, k), minlength=mesh.nv)
    weight = np.bincount(cells.ravel(), weights=np.repeat(weights, k), minlength=mesh.nv)
    return np.divide(total, weight, out=np.full(mesh.nv, np.nan), where=weight > 0)


def slice_values(mesh, mesh_slice, vertex_values):
    """A per-vertex field interpolated linearly at the corners of a cross-section.

    Each corner of a slice triangle lies in the tetrahedron the triangle was cut from; its
    value is the linear (barycentric) interpolation of ``vertex_values`` at the tetrahedron's
    vertices.  A corner shared by neighbouring triangles lies on a shared face, where both
    tetrahedra interpolate the same three vertices, so the field drawn is continuous.

    Parameters
    ----------
    mesh : shapeopt.Mesh
        The tetrahedral mesh the slice was cut from
        (:func:`~shapeopt_hydrogel.analysis.slice_elements`).
    mesh_slice : MeshSlice
    vertex_values : array_like (nv,)
        E.g. :func:`vertex_average` of the element values.

    Returns
    -------
    ndarray (m, 3)
        The value at each corner of each slice triangle.
    """
    v = np.asarray(vertex_values, dtype=float)
    if v.shape != (mesh.nv,):
        raise MeshError(f"vertex_values must hold one value per vertex ({mesh.nv}), got shape {v.shape}")
    tets = mesh.cells(3)[mesh_slice.element_ids]
    X = mesh.vertices[tets]  # (m, 4, 3)
    E = np.transpose(X[:, 1:] - X[:, :1], (0, 2, 1))  # columns: the edge vectors
    rhs = np.transpose(mesh_slice.points - X[:, :1], (0, 2, 1))  # columns: the corners
    lam = np.linalg.solve(E, rhs)  # (m, 3 barycentrics 1..3, 3 corners)
    lam = np.concatenate([1.0 - lam.sum(axis=1, keepdims=True), lam], axis=1)  # (m, 4, 3)
    return np.einsum("mjc,mj->mc", lam, v[tets])


def slice_corner_average(mesh_slice, tolerance=1e-9):
    """The slice's per-triangle values averaged at the corners they share, weighted by the
    triangles' areas: a continuous field over the cross-section from the slice alone (where
    the mesh is not at hand for :func:`vertex_average` and :func:`slice_values`).

    Corners closer than ``tolerance`` times the slice's extent are one point (neighbouring
    triangles compute a shared corner from the same mesh edge).  A uniform value stays that
    value.

    Returns
    -------
    ndarray (m, 3)
        The value at each corner of each slice triangle.
    """
    values = np.asarray(mesh_slice.values, dtype=float)
    coords = np.asarray(mesh_slice.coords, dtype=float)
    if values.shape != coords.shape[:1]:
        raise MeshError(f"the slice needs one scalar per triangle, got values of shape {values.shape}")
    flat = coords.reshape(-1, 2)
    scale = float(np.ptp(flat, axis=0).max()) if flat.size else 1.0
    keys = np.round(flat / (tolerance * (scale or 1.0))).astype(np.int64)
    _, point = np.unique(keys, axis=0, return_inverse=True)
    point = point.ravel()
    e1, e2 = coords[:, 1] - coords[:, 0], coords[:, 2] - coords[:, 0]
    area = 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
    weight = np.repeat(area, 3)
    total = np.bincount(point, weights=weight * np.repeat(values, 3))
    norm = np.bincount(point, weights=weight)
    # a corner of degenerate (zero-area) triangles only: their plain mean
    plain = np.bincount(point, weights=np.repeat(values, 3)) / np.bincount(point)
    mean = np.divide(total, norm, out=plain.copy(), where=norm > 0)
    return mean[point].reshape(-1, 3)
