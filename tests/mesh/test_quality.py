"""Radius ratios and angles against closed-form values for known simplices."""

import math

import numpy as np
import pytest

import shapeopt as so
from shapeopt.mesh.quality import MeshQuality, min_angles, quality, radius_ratios, simplex_radius_ratios

REGULAR_TET = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], dtype=float)


def test_regular_simplices_score_one():
    tet = so.Mesh(REGULAR_TET, [[0, 1, 2, 3]])
    assert radius_ratios(tet) == pytest.approx([1.0])
    assert min_angles(tet) == pytest.approx([math.degrees(math.acos(1 / 3))])  # 70.53
    tri = so.Mesh([[0, 0], [1, 0], [0.5, math.sqrt(3) / 2]], [[0, 1, 2]])
    assert radius_ratios(tri) == pytest.approx([1.0])
    assert min_angles(tri) == pytest.approx([60.0])
    # the same triangle embedded in 3D
    tri3 = so.Mesh([[0, 0, 1], [1, 0, 1], [0.5, math.sqrt(3) / 2, 1]], [[0, 1, 2]])
    assert radius_ratios(tri3) == pytest.approx([1.0])


def test_known_values():
    # right isosceles triangle: r = (2 - sqrt 2)/2, R = sqrt(2)/2 -> 2 r / R = 2 (sqrt 2 - 1)
    tri = so.Mesh([[0, 0], [1, 0], [0, 1]], [[0, 1, 2]])
    assert radius_ratios(tri) == pytest.approx([2 * (math.sqrt(2) - 1)])
    assert min_angles(tri) == pytest.approx([45.0])
    # corner tetrahedron (0, e1, e2, e3): r_in = 1/(3 + sqrt 3), R = sqrt(3)/2
    corner = so.Mesh([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], [[0, 1, 2, 3]])
    expected = 3 * (1 / (3 + math.sqrt(3))) / (math.sqrt(3) / 2)
    assert radius_ratios(corner) == pytest.approx([expected])
    # its smallest dihedral angle is between a slanted face and a coordinate plane
    assert min_angles(corner) == pytest.approx([math.degrees(math.acos(1 / math.sqrt(3)))])


def test_orientation_does_not_matter_and_slivers_score_low():
    tet = so.Mesh(REGULAR_TET, [[0, 2, 1, 3]])
    assert radius_ratios(tet) == pytest.approx([1.0])
    sliver = so.Mesh([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 1e-3]], [[0, 1, 2, 3]])
    assert radius_ratios(sliver)[0] < 1e-2
    flat = so.Mesh([[0, 0], [1, 0], [2, 0]], [[0, 1, 2]])
    assert radius_ratios(flat) == pytest.approx([0.0])


def test_simplex_radius_ratios_need_no_mesh():
    ball = so.meshgen.ball(1.0, h=0.5)
    assert np.array_equal(simplex_radius_ratios(ball.element_coordinates(3)), radius_ratios(ball))
    X = np.array([REGULAR_TET, [[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 1e-3]]])
    assert simplex_radius_ratios(X)[0] == pytest.approx(1.0) and simplex_radius_ratios(X)[1] < 1e-2
    assert simplex_radius_ratios(np.array([[[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]])) == pytest.approx(
        [2 * (math.sqrt(2) - 1)])
    assert simplex_radius_ratios(np.array([[[0.0], [2.0]], [[1.0], [1.0]]])).tolist() == [1.0, 0.0]
    assert simplex_radius_ratios(np.zeros((0, 4, 3))).shape == (0,)


def test_quality_summary():
    m = so.meshgen.box([0, 0, 0], [1, 1, 1], h=0.5)
    q = quality(m)
    assert isinstance(q, MeshQuality)
    assert q.grade == 3 and q.n_elements == 48
    assert q.volume == pytest.approx(1.0)
    assert q.min_radius_ratio == pytest.approx(q.mean_radius_ratio)  # all Kuhn tets congruent
    assert q.min_dihedral_angle == q.min_angle
    assert so.meshgen.quality is quality
    edges = quality(so.meshgen.line(0, 2, n=4))
    assert edges.volume == pytest.approx(2.0) and edges.min_radius_ratio == 1.0
    with pytest.raises(so.MeshError, match="point cloud"):
        quality(so.Mesh(np.zeros((3, 2))))
