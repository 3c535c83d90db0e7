import numpy as np
import pytest

import shapeopt as so
from shapeopt.errors import SelectionError


def square_mesh():
    V = [[0, 0], [1, 0], [1, 1], [0, 1], [0.5, 0.5]]
    return so.Mesh(V, [[0, 1, 4], [1, 2, 4], [2, 3, 4], [3, 0, 4]])


def test_predicate_selects_vertices_and_derives_grades():
    m = square_mesh()
    s = so.Selection(m, lambda x: x[:, 0] > 0.4)
    assert s.ids(0).tolist() == [1, 2, 4]
    # elements whose vertices are all selected
    assert m.cells(2)[s.ids(2)].tolist() == [[1, 2, 4]]
    s.add_grade(1)
    assert sorted(map(tuple, m.cells(1)[s.ids(1)].tolist())) == [(1, 2), (1, 4), (2, 4)]


def test_boundary_selection():
    m = square_mesh()
    b = so.Selection(m, boundary=True)
    assert b.ids(0).tolist() == [0, 1, 2, 3]
    assert len(b.ids(1)) == 4
    assert len(b.ids(2)) == 0  # no triangle has all its vertices on the boundary
    top = so.Selection(m, lambda x: x[:, 1] > 0.9, boundary=True)
    assert top.ids(0).tolist() == [2, 3]
    assert m.cells(1)[top.ids(1)].tolist() == [[2, 3]]


def test_set_operations():
    m = square_mesh()
    a = so.Selection(m, lambda x: x[:, 0] > 0.4)
    b = so.Selection(m, lambda x: x[:, 1] > 0.4)
    assert (a | b).ids(0).tolist() == [1, 2, 3, 4]
    assert (a & b).ids(0).tolist() == [2, 4]
    assert (a - b).ids(0).tolist() == [1]
    assert a.union(b).ids(0).tolist() == (a | b).ids(0).tolist()
    assert a.intersection(b).ids(0).tolist() == [2, 4]
    assert a.difference(b).ids(0).tolist() == [1]


def test_bad_predicate_shape_is_explained():
    m = square_mesh()
    with pytest.raises(SelectionError, match="one bool per vertex"):
        so.Selection(m, lambda x: np.ones(3, bool))


def test_selection_restricts_functionals():
    m = square_mesh()
    right = so.Selection(m, lambda x: x[:, 0] > 0.4)
    area = so.Area()
    assert area.total(m) == pytest.approx(1.0)
    assert area.total(m, right) == pytest.approx(0.25)
    integrand = area.integrand(m, right)
    assert integrand.tolist() == pytest.approx([0, 0.25, 0, 0])
    g = area.gradient(m, right)
    assert np.all(g[[0, 3]] == 0)
    assert so.check_gradient(area, so.testing.random_perturbation(m, 0.2), right) < 1e-7


def test_a_selection_from_ids_holds_those_elements_and_their_vertices():
    m = so.meshgen.box([0, 0, 0], [1, 1, 1], h=0.5)
    ids = [0, 5, 7]
    sel = so.Selection.from_ids(m, ids, grade=3)
    assert sel.ids(3).tolist() == ids
    assert set(sel.ids(0)) == set(np.unique(m.cells(3)[ids]))  # a grade's selection holds its faces' vertices
    assert so.Selection.from_ids(m, [], grade=0).count(0) == 0
