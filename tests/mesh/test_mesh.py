import numpy as np
import pytest
import scipy.sparse as sp

import shapeopt as so
from shapeopt.errors import MeshError, ShapeOptError

TET = [[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]]


def two_tets():
    V = [[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1]]
    return so.Mesh(V, [[0, 1, 2, 3], [1, 2, 3, 4]])


def test_single_array_sets_grade_and_derives_lower_grades():
    m = two_tets()
    assert m.max_grade == 3 and m.dim == 3 and m.nv == 5
    assert m.count(1) == 9 and m.count(2) == 7
    # derived elements are sorted rows in lexicographic order
    e = m.cells(1)
    assert np.all(e[:, 0] < e[:, 1])
    assert np.all(np.diff(e[:, 0]) >= 0)
    assert m.grades == [0, 1, 2, 3]


def test_add_grade_is_idempotent_and_deterministic():
    m = two_tets()
    m.add_grade(2)
    first = m.cells(2).copy()
    m.add_grade(2)
    assert np.array_equal(first, m.cells(2))
    # orientation of the input cells does not change the derived faces
    other = so.Mesh(m.vertices, [[0, 2, 1, 3], [4, 2, 3, 1]])
    assert np.array_equal(other.cells(2), first)


def test_dict_cells_and_point_cloud():
    m = so.Mesh(np.random.default_rng(0).random((7, 2)))
    assert m.max_grade == 0 and m.count(0) == 7
    with pytest.raises(MeshError, match="cannot derive grade 1"):
        m.cells(1)
    tri = so.Mesh([[0, 0], [1, 0], [0, 1]], {2: [[0, 1, 2]], 1: [[0, 1]]})
    assert tri.count(1) == 1  # given grades are kept as given
    assert tri.max_grade == 2


@pytest.mark.parametrize(
    "vertices, cells, message",
    [
        ([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 5]], "element 0 .* outside 0..2"),
        ([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2], [0, 1, 1]], "element 1 .* repeats a vertex"),
        ([[0, 0, 0], [np.nan, 0, 0], [0, 1, 0]], [[0, 1, 2]], "vertex 1 has a non-finite"),
        ([[0, 0, 0, 0]], None, "dim in 1..3"),
        ([[0, 0], [1, 0], [0, 1], [1, 1]], [[0, 1, 2, 3]], "grade-3 elements cannot live in 2"),
        ([[0, 0], [1, 0], [0, 1]], [[0.5, 1, 2]], "must be integers"),
        ([[0, 0], [1, 0], [0, 1]], [[0, 1]], None),
    ],
)
def test_validation_names_the_bad_element(vertices, cells, message):
    if message is None:
        so.Mesh(vertices, cells)  # a valid edge: no error
        return
    with pytest.raises(ShapeOptError, match=message):
        so.Mesh(vertices, cells)


def test_incidence_matrices():
    m = two_tets()
    A = m.incidence(2, 3)
    assert sp.issparse(A) and A.shape == (7, 2)
    # every tet has 4 faces; the shared face belongs to both
    assert np.array_equal(np.asarray(A.sum(axis=0)).ravel(), [4, 4])
    shared = np.flatnonzero(np.asarray(A.sum(axis=1)).ravel() == 2)
    assert m.cells(2)[shared].tolist() == [[1, 2, 3]]
    V = m.incidence(0, 3)
    assert V.shape == (5, 2) and V[0, 1] == 0 and V[1, 1] == 1
    E = m.incidence(1, 2)
    assert np.all(np.asarray(E.sum(axis=0)).ravel() == 3)
    # cached: the same object until the topology changes
    assert m.incidence(2, 3) is A


def test_boundary_faces_vertices_edges():
    m = two_tets()
    faces = m.cells(2)[m.boundary(2)]
    assert len(faces) == 6 and [1, 2, 3] not in faces.tolist()
    assert sorted(m.boundary(0).tolist()) == [0, 1, 2, 3, 4]
    assert len(m.boundary(1)) == 9  # every edge lies on the surface here
    square = so.Mesh([[0, 0], [1, 0], [1, 1], [0, 1], [0.5, 0.5]], [[0, 1, 4], [1, 2, 4], [2, 3, 4], [3, 0, 4]])
    assert sorted(square.boundary(0).tolist()) == [0, 1, 2, 3]
    assert len(square.boundary(1)) == 4


def test_copy_is_independent():
    m = two_tets()
    c = m.copy()
    c.vertices[0] = [5, 5, 5]
    assert np.all(m.vertices[0] == 0)
    c.add_grade(1)
    assert c.count(1) == m.count(1)


def test_signed_measures_and_inversion_relative_to_reference():
    m = so.Mesh(TET + [[1, 1, 1]], [[0, 1, 2, 3], [1, 3, 2, 4]])  # mixed orientations
    s = m.signed_measures()
    assert s[0] == pytest.approx(1 / 6)
    assert s[1] < 0
    assert np.all(m.measures() > 0)
    moved = m.copy()
    assert not moved.inverted(m).any()  # mixed signs alone are not inversion
    moved.vertices[0] = [0.5, 0.5, 0.5]  # push vertex 0 through the opposite face
    assert moved.inverted(m).tolist() == [True, False]


def test_vertices_setter_validates_shape():
    m = two_tets()
    with pytest.raises(MeshError, match="shape"):
        m.vertices = np.zeros((3, 3))


def test_repr_lists_grades():
    assert "2 tetrahedra" in repr(two_tets())


# -- per-topology data ------------------------------------------------------------------------
def test_cells_T_and_hessian_pattern_are_cached_per_topology():
    m = so.meshgen.box((0, 0, 0), (1, 1, 1), 0.5)
    cT = m.cells_T(3)
    assert cT.flags.c_contiguous and np.array_equal(cT, m.cells(3).T)
    pattern = m.hessian_pattern(3)
    assert pattern.shape == (m.nv * 3, m.nv * 3)
    moved = m.with_vertices(m.vertices * 2.0)
    assert moved.cells_T(3) is cT and moved.hessian_pattern(3) is pattern
    # the pattern holds every pair of vertices that share a tetrahedron, and nothing else
    blocks = np.ones((m.count(3), 4, 3, 4, 3))
    data = np.bincount(pattern.slots, weights=blocks.ravel(), minlength=pattern.nnz)
    H = pattern.csr(data)
    A = m.incidence(0, 3)
    coupled = (A @ A.T).toarray() > 0
    assert np.array_equal(H.toarray().reshape(m.nv, 3, m.nv, 3)[:, 0, :, 0] > 0, coupled)


class _Counting:
    """The least a functional needs to be prepared: a ``prepare`` step."""

    def __init__(self):
        self.calls = 0

    def prepare(self, mesh, grade):
        self.calls += 1
        return {"grade": grade, "n": mesh.count(grade)}


def test_prepared_runs_prepare_once_per_topology_and_functional():
    m = two_tets()
    f, g = _Counting(), _Counting()
    assert m.prepared(f, 2) == {"grade": 2, "n": 7}
    assert m.with_vertices(m.vertices + 1.0).prepared(f, 2) is m.prepared(f, 2)
    assert f.calls == 1
    m.prepared(f, 3)
    m.prepared(g, 2)
    assert (f.calls, g.calls) == (2, 1)
    # another mesh with the same arrays but its own topology cache prepares again
    other = so.Mesh(m.vertices, m.cells(3))
    other.prepared(f, 2)
    assert f.calls == 3


@pytest.mark.parametrize("dim", [2, 3])
def test_oriented_boundary_faces_point_outward(dim):
    m = so.meshgen.ball(radius=1.0, h=0.5, dim=dim)
    faces = m.oriented_boundary()
    assert np.array_equal(np.sort(faces, axis=1), m.cells(dim - 1)[m.boundary(dim - 1)])
    X = m.vertices[faces]
    if dim == 3:
        normals = np.cross(X[:, 1] - X[:, 0], X[:, 2] - X[:, 0])
    else:
        t = X[:, 1] - X[:, 0]
        normals = np.c_[t[:, 1], -t[:, 0]]
    # the boundary of a ball centred at the origin: outward means away from the centre
    assert np.all(np.einsum("nd,nd->n", normals, X.mean(axis=1)) > 0)
    assert m.with_vertices(m.vertices * 3.0).oriented_boundary() is faces


def test_oriented_boundary_needs_a_full_dimensional_mesh():
    surface = so.Mesh(TET, [[0, 1, 2], [0, 1, 3]])
    with pytest.raises(MeshError, match="tetrahedra in 3D or triangles in 2D"):
        surface.oriented_boundary()


def test_connectivity_joins_elements_that_share_a_face():
    # a unit square of two triangles: every vertex but the far corners shares an edge with
    # every other; the two triangles share the diagonal
    m = so.Mesh([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]], [[0, 1, 2], [0, 2, 3]])
    vertices = m.connectivity(0).toarray()
    assert vertices.tolist() == [[0, 1, 1, 1], [1, 0, 1, 0], [1, 1, 0, 1], [1, 0, 1, 0]]
    assert m.connectivity(2).toarray().tolist() == [[0, 1], [1, 0]]
    assert m.connectivity(2, via=0).toarray().tolist() == [[0, 1], [1, 0]]  # through a shared vertex
