"""Element quality of simplicial meshes: radius ratios and angles.

The hydrogel energy divides by element volumes, so flat elements (slivers) make it stiff and
its optimizers slow.  :func:`quality` summarizes a mesh's top-grade elements in numbers a test
or a study log can check; :func:`radius_ratios` and :func:`min_angles` give the per-element
values behind it.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import combinations
from typing import TYPE_CHECKING

import numpy as np

from ..errors import MeshError
from . import measure as _measure

from .._typing import FloatArray

if TYPE_CHECKING:
    from .mesh import Mesh

__all__ = ["MeshQuality", "quality", "radius_ratios", "simplex_radius_ratios", "min_angles"]


@dataclass(frozen=True)
class MeshQuality:
    """Summary of the quality of a mesh's top-grade elements.

    Attributes
    ----------
    grade : int
        Grade of the elements summarized (the mesh's ``max_grade``).
    n_elements : int
        Number of those elements.
    min_radius_ratio, mean_radius_ratio : float
        Smallest and mean normalized radius ratio ``k * r_in / r_circ`` (1 for an equilateral
        simplex, 0 for a degenerate one; edges count as 1).
    min_angle : float
        Smallest angle in degrees: the dihedral angle between faces for tetrahedra, the
        corner angle for triangles (in 2D or on a surface), 180 for edges.
    volume : float
        Total (unsigned) measure of the elements: length, area or volume.
    """

    grade: int
    n_elements: int
    min_radius_ratio: float
    mean_radius_ratio: float
    min_angle: float
    volume: float

    @property
    def min_dihedral_angle(self) -> float:
        """Alias of :attr:`min_angle` (the dihedral angle for tetrahedral meshes)."""
        return self.min_angle


def _top_coordinates(mesh):
    k = mesh.max_grade
    if k == 0:
        raise MeshError("a point cloud has no elements whose quality could be measured")
    return k, mesh.element_coordinates(k)


def _triangle_radius_ratio(X):
    a = np.linalg.norm(X[:, 1] - X[:, 2], axis=1)
    b = np.linalg.norm(X[:, 2] - X[:, 0], axis=1)
    c = np.linalg.norm(X[:, 0] - X[:, 1], axis=1)
    # 2 r/R = 8 A^2 / (abc (a+b+c)) and 16 A^2 = (a+b+c)(-a+b+c)(a-b+c)(a+b-c) (Heron)
    s = a + b + c
    num = (b + c - a) * (c + a - b) * (a + b - c)
    den = a * b * c
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(den > 0, num / den, 0.0)
    return np.clip(ratio, 0.0, 1.0) if s.size else ratio


def _tetra_radius_ratio(X):
    E = X[:, 1:] - X[:, :1]  # (n, 3, 3)
    a, b, c = E[:, 0], E[:, 1], E[:, 2]
    bc, ca, ab = np.cross(b, c), np.cross(c, a), np.cross(a, b)
    det = np.einsum("ij,ij->i", a, bc)  # 6 V (signed)
    offset = (np.einsum("ij,ij->i", a, a)[:, None] * bc + np.einsum("ij,ij->i", b, b)[:, None] * ca
              + np.einsum("ij,ij->i", c, c)[:, None] * ab)
    # r_circ = |offset| / (2 |det|);  r_in = 3 V / (sum of face areas) = |det| / (2 sum areas)
    faces = np.stack([X[:, [1, 2, 3]], X[:, [0, 2, 3]], X[:, [0, 1, 3]], X[:, [0, 1, 2]]], axis=1)
    F = faces[:, :, 1:] - faces[:, :, :1]
    area2 = np.linalg.norm(np.cross(F[:, :, 0], F[:, :, 1]), axis=-1).sum(axis=1)  # 2 * sum of areas
    circ = np.linalg.norm(offset, axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        # 3 r_in / r_circ = 3 (|det| / area2) / (circ / (2 |det|)) = 6 det^2 / (area2 circ)
        ratio = np.where((area2 > 0) & (circ > 0), 6.0 * det**2 / (area2 * circ), 0.0)
    return np.clip(ratio, 0.0, 1.0)


def simplex_radius_ratios(X: FloatArray) -> FloatArray:
    """Normalized radius ratio ``k * r_in / r_circ`` of simplices given by their stacked
    coordinates ``X`` of shape ``(n, k+1, dim)``, ``k`` in 1..3: the kernel of
    :func:`radius_ratios`, for callers that hold coordinates rather than a :class:`Mesh`."""
    k = X.shape[1] - 1
    if k == 1:
        return (np.linalg.norm(X[:, 1] - X[:, 0], axis=1) > 0).astype(float)
    if k == 2:
        return _triangle_radius_ratio(X)
    return _tetra_radius_ratio(X)


def radius_ratios(mesh: Mesh) -> FloatArray:
    """Normalized radius ratio ``k * r_in / r_circ`` of every top-grade element.

    Equilateral simplices score 1, degenerate ones 0.  Edges score 1 (0 if degenerate).

    Parameters
    ----------
    mesh : Mesh

    Returns
    -------
    numpy.ndarray, shape (n_elements,)
    """
    _, X = _top_coordinates(mesh)
    return simplex_radius_ratios(X)


def _triangle_angles(X):
    """Corner angles (n, 3) in degrees of triangles in any dimension."""
    out = np.empty(X.shape[:2])
    for i in range(3):
        u = X[:, (i + 1) % 3] - X[:, i]
        v = X[:, (i + 2) % 3] - X[:, i]
        nu, nv = np.linalg.norm(u, axis=1), np.linalg.norm(v, axis=1)
        with np.errstate(divide="ignore", invalid="ignore"):
            cos = np.einsum("ij,ij->i", u, v) / (nu * nv)
        out[:, i] = np.degrees(np.arccos(np.clip(np.nan_to_num(cos, nan=1.0), -1.0, 1.0)))
    return out


def _tetra_dihedral_angles(X):
    """Dihedral angles (n, 6) in degrees of tetrahedra."""
    # outward normal of the face opposite vertex i (sign fixed by the vertex it excludes)
    normals = []
    for i in range(4):
        f = [j for j in range(4) if j != i]
        n = np.cross(X[:, f[1]] - X[:, f[0]], X[:, f[2]] - X[:, f[0]])
        inward = np.einsum("ij,ij->i", n, X[:, i] - X[:, f[0]])
        n = n * np.where(inward > 0, -1.0, 1.0)[:, None]
        length = np.linalg.norm(n, axis=1)
        with np.errstate(divide="ignore", invalid="ignore"):
            normals.append(n / length[:, None])
    angles = []
    for i, j in combinations(range(4), 2):
        cos = -np.einsum("ij,ij->i", normals[i], normals[j])
        angles.append(np.degrees(np.arccos(np.clip(np.nan_to_num(cos, nan=1.0), -1.0, 1.0))))
    return np.stack(angles, axis=1)


def min_angles(mesh: Mesh) -> FloatArray:
    """Smallest angle (degrees) of every top-grade element.

    Dihedral angles for tetrahedra, corner angles for triangles, 180 for edges.
    """
    k, X = _top_coordinates(mesh)
    if k == 1:
        return np.full(X.shape[0], 180.0)
    if k == 2:
        return _triangle_angles(X).min(axis=1)
    return _tetra_dihedral_angles(X).min(axis=1)


def quality(mesh: Mesh) -> MeshQuality:
    """Quality summary of the top-grade elements of ``mesh``.

    Parameters
    ----------
    mesh : Mesh

    Returns
    -------
    MeshQuality
        ``min_radius_ratio``, ``mean_radius_ratio``, ``min_angle`` (degrees; dihedral for
        tetrahedra), ``n_elements`` and ``volume`` (total measure).

    Examples
    --------
    >>> import shapeopt as so
    >>> q = so.meshgen.quality(so.meshgen.box([0, 0], [1, 1], h=0.5))
    >>> q.n_elements, round(q.volume, 12), round(q.min_angle, 6)
    (8, 1.0, 45.0)
    """
    k, X = _top_coordinates(mesh)
    ratios = radius_ratios(mesh)
    angles = min_angles(mesh)
    volume = float(_measure.measure(X).sum())
    n = X.shape[0]
    return MeshQuality(
        grade=k,
        n_elements=n,
        min_radius_ratio=float(ratios.min()) if n else float("nan"),
        mean_radius_ratio=float(ratios.mean()) if n else float("nan"),
        min_angle=float(angles.min()) if n else float("nan"),
        volume=volume,
    )
