"""Uniform (red) refinement of simplicial meshes: every edge halved, every element split into
``2^k`` children of its own shape.

A mesh refined ``r`` times is *nested* in the coarser ones: each coarse element is the union
of its children, so a quantity computed on the family ``mesh, refine(mesh), ...`` converges
with the mesh size along one sequence and can be extrapolated (Richardson), which separately
generated meshes of decreasing ``h`` do not allow.  Curved boundaries are followed by
``project``: the midpoints of boundary edges are moved onto the true surface (for a ball,
radially onto its sphere), so the volume converges to the body's and not to the coarse
polyhedron's.

Tetrahedra are split into four corner tetrahedra and an inner octahedron cut along its
shortest diagonal (the choice that keeps the children's shape closest to the parent's);
triangles into four, edges into two.
"""

from __future__ import annotations

from itertools import combinations
from typing import Any, Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import MeshError
from .._typing import FloatArray, IntArray
from .mesh import Mesh

__all__ = ["refine", "Refinement"]

# children of a triangle (0, 1, 2) with midpoints 3 = 01, 4 = 02, 5 = 12 (local numbering)
_TRIANGLE_CHILDREN = np.array([[0, 3, 4], [3, 1, 5], [4, 5, 2], [3, 5, 4]])
# a tetrahedron (0..3) with midpoints 4 = 01, 5 = 02, 6 = 03, 7 = 12, 8 = 13, 9 = 23
_TET_CORNERS = np.array([[0, 4, 5, 6], [4, 1, 7, 8], [5, 7, 2, 9], [6, 8, 9, 3]])
# the octahedron 4..9 split along one of its three diagonals (01-23, 02-13, 03-12): the
# diagonal's two ends and each of the four edges of the "equator" around it
_OCTAHEDRON = {
    (4, 9): np.array([[4, 9, 5, 7], [4, 9, 7, 8], [4, 9, 8, 6], [4, 9, 6, 5]]),
    (5, 8): np.array([[5, 8, 4, 7], [5, 8, 7, 9], [5, 8, 9, 6], [5, 8, 6, 4]]),
    (6, 7): np.array([[6, 7, 4, 5], [6, 7, 5, 9], [6, 7, 9, 8], [6, 7, 8, 4]]),
}
_LOCAL_EDGES = {k: list(combinations(range(k + 1), 2)) for k in (1, 2, 3)}


class Refinement:
    """What :func:`refine` did: the fine mesh and how it derives from the coarse one.

    Attributes
    ----------
    mesh : Mesh
        The refined mesh (the coarse vertices first, in their order, then one per edge).
    parents : dict
        Per grade given, ``(n_fine,)`` the coarse element each fine element lies in.
    edges : ndarray ``(m, 2)``
        The coarse edges, in the order of the new vertices ``coarse.nv + i``.
    nodes : dict
        Per grade given (2 or 3), ``(n_coarse, 6)`` or ``(n_coarse, 10)``: each coarse
        element's vertices, then the fine vertices at its edges' midpoints (for a
        tetrahedron in the order 01, 02, 03, 12, 13, 23): the nodes of its quadratic element
        (:mod:`shapeopt.mesh.quadratic`).
    """

    def __init__(self, mesh: Mesh, parents: dict[int, IntArray], edges: IntArray,
                 nodes: dict[int, IntArray] | None = None) -> None:
        self.mesh: Mesh = mesh
        self.parents: dict[int, IntArray] = parents
        self.edges: IntArray = edges
        self.nodes: dict[int, IntArray] = {} if nodes is None else nodes

    def prolong(self, values: ArrayLike) -> NDArray[Any]:
        """Vertex values (positions of a deformed state, a vertex field) of the coarse mesh
        carried to the fine one: kept at the coarse vertices, averaged along each edge (the
        linear interpolant; a deformed state's new boundary vertices lie on its chords)."""
        values = np.asarray(values)
        return np.concatenate([values, 0.5 * (values[self.edges[:, 0]] + values[self.edges[:, 1]])])


def _edge_index(cells, nv, edge_keys):
    """Per element and local edge, the index of the edge in the sorted key list."""
    k = cells.shape[1] - 1
    pairs = np.sort(cells[:, _LOCAL_EDGES[k]], axis=2)
    keys = pairs[..., 0] * np.int64(nv) + pairs[..., 1]
    return np.searchsorted(edge_keys, keys)


def _split_tetrahedra(V, local):
    """Children ``(8 n, 4)`` of tetrahedra given by their 10 local vertex ids ``local``."""
    n = local.shape[0]
    diagonals = list(_OCTAHEDRON)
    lengths = np.stack([np.linalg.norm(V[local[:, a]] - V[local[:, b]], axis=1) for a, b in diagonals], axis=1)
    choice = np.argmin(lengths, axis=1)
    children = np.empty((n, 8, 4), dtype=np.int64)
    children[:, :4] = local[:, _TET_CORNERS]
    for index, diagonal in enumerate(diagonals):
        which = choice == index
        children[which, 4:] = local[which][:, _OCTAHEDRON[diagonal]]
    return children.reshape(-1, 4)


def _orient_like(V, children, parents, parent_cells, coarse_V):
    """Reorder children so each has its parent's orientation (sign of its signed volume)."""
    k = children.shape[1] - 1
    if k != V.shape[1] or k < 2:
        return children

    def signed(points, cells):
        E = points[cells[:, 1:]] - points[cells[:, :1]]
        return np.linalg.det(E)

    flip = np.sign(signed(V, children)) != np.sign(signed(coarse_V, parent_cells))[parents]
    children = children.copy()
    children[flip, -2:] = children[flip, -1:-3:-1]
    return children


def refine(
    mesh: Mesh,
    project: Callable[[FloatArray], ArrayLike] | None = None,
    times: int = 1,
    details: bool = False,
) -> Mesh | Refinement:
    """Split every element of ``mesh`` into ``2^k`` children (``times`` rounds).

    Parameters
    ----------
    mesh : Mesh
        Any simplicial mesh; every grade it was given explicitly (edges, triangles,
        tetrahedra) is refined consistently, sharing the edge midpoints.
    project : callable, optional
        ``project(points (m, dim)) -> (m, dim)``: moves the midpoints of boundary edges of
        the top grade onto the true boundary (for a ball of radius ``R`` about ``c``:
        ``c + R (x - c) / |x - c|``); on a surface or curve (top grade below the space
        dimension) every midpoint.  Default: midpoints stay on the straight edges.
    times : int
        Rounds of refinement (each multiplies the element count by ``2^k``).
    details : bool
        Return a :class:`Refinement` (the mesh, parent maps, edges) of the last round
        instead of the mesh.

    Returns
    -------
    Mesh (or Refinement)
        Elements keep their parents' orientation; the coarse vertices keep their indices.

    Examples
    --------
    >>> import numpy as np, shapeopt as so
    >>> tet = so.Mesh(np.array([[0., 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]]), np.array([[0, 1, 2, 3]]))
    >>> fine = so.meshgen.refine(tet, times=2)
    >>> fine.count(3), round(so.Volume().total(fine), 12)
    (64, 0.166666666667)
    """
    if not isinstance(mesh, Mesh):
        raise MeshError(f"refine needs a Mesh, got {type(mesh).__name__}")
    times = int(times)
    if times < 0:
        raise MeshError(f"times must be >= 0, got {times}")
    result = Refinement(mesh, {}, np.zeros((0, 2), dtype=np.int64))
    for _ in range(times):
        result = _refine_once(result.mesh, project)
    return result if details else result.mesh


def _boundary_edges(mesh, top, edge_keys):
    """Indices of the edges ``project`` moves: those on the boundary of a full-dimensional
    mesh; every edge of a surface or curve (top grade below the space dimension)."""
    if top < mesh.dim or top < 2:
        return np.arange(edge_keys.size)
    pairs = np.sort(mesh.cells(1)[mesh.boundary(1)], axis=1)
    return np.searchsorted(edge_keys, pairs[:, 0] * np.int64(mesh.nv) + pairs[:, 1])


def _refine_once(mesh, project):
    grades = sorted(g for g in mesh.grades if g >= 1 and g in mesh._given)
    if not grades:
        raise MeshError("refine needs a mesh with elements (edges, triangles or tetrahedra)")
    nv = mesh.nv
    all_pairs = [np.sort(mesh.cells(g)[:, _LOCAL_EDGES[g]].reshape(-1, 2), axis=1) for g in grades]
    pairs = np.concatenate(all_pairs)
    edge_keys = np.unique(pairs[:, 0] * np.int64(nv) + pairs[:, 1])
    edges = np.stack([edge_keys // nv, edge_keys % nv], axis=1)
    V = mesh.vertices
    midpoints = 0.5 * (V[edges[:, 0]] + V[edges[:, 1]])
    if project is not None:
        moving = _boundary_edges(mesh, max(grades), edge_keys)
        moved = np.asarray(project(midpoints[moving]), dtype=float)
        if moved.shape != midpoints[moving].shape or not np.all(np.isfinite(moved)):
            raise MeshError("project must return finite points of the shape it was given")
        midpoints[moving] = moved
    fine_V = np.vstack([V, midpoints])
    cells, parents, nodes = {}, {}, {}
    for g in grades:
        coarse = mesh.cells(g)
        local = np.concatenate([coarse, nv + _edge_index(coarse, nv, edge_keys)], axis=1)
        if g >= 2:
            nodes[g] = local
        if g == 1:
            children = local[:, [[0, 2], [2, 1]]].reshape(-1, 2)
        elif g == 2:
            children = local[:, _TRIANGLE_CHILDREN].reshape(-1, 3)
        else:
            children = _split_tetrahedra(fine_V, local)
        per = children.shape[0] // coarse.shape[0]
        parent = np.repeat(np.arange(coarse.shape[0]), per)
        cells[g] = _orient_like(fine_V, children, parent, coarse, V)
        parents[g] = parent
    return Refinement(Mesh(fine_V, cells), parents, edges, nodes)
