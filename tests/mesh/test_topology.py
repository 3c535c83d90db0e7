"""shapeopt.mesh.topology: sub-elements and boundary faces against brute force."""

from itertools import combinations

import numpy as np
import pytest

import shapeopt as so
from shapeopt.mesh.topology import boundary_faces, faces_of


def _faces_by_brute_force(cells, k):
    """Sorted unique grade-k faces and each cell's face ids, from Python sets."""
    faces = sorted({tuple(sorted(f)) for cell in cells.tolist() for f in combinations(cell, k + 1)})
    index = {f: i for i, f in enumerate(faces)}
    inverse = [[index[tuple(sorted(f))] for f in combinations(cell, k + 1)] for cell in cells.tolist()]
    return np.array(faces, dtype=np.int64).reshape(-1, k + 1), np.array(inverse)


@pytest.mark.parametrize("k", [0, 1, 2, 3])
def test_faces_of_matches_brute_force(k):
    cells = so.meshgen.ball(1.0, h=0.6, surface_h=0.6).cells(3)
    faces, inverse = faces_of(cells, k)
    expected, expected_inverse = _faces_by_brute_force(cells, k)
    assert faces.dtype == np.int64
    assert np.array_equal(faces, expected) and np.array_equal(inverse, expected_inverse)


def test_faces_of_with_ids_too_large_for_one_integer_key():
    # four ids up to 3e6 cannot be packed into one int64: the row comparison takes over
    cells = np.array([[3_000_000, 5, 2_999_999, 7], [5, 7, 2_999_999, 11]])
    faces, inverse = faces_of(cells, 2)
    expected, expected_inverse = _faces_by_brute_force(cells, 2)
    assert np.array_equal(faces, expected) and np.array_equal(inverse, expected_inverse)
    tets, _ = faces_of(cells, 3)
    assert tets.tolist() == [[5, 7, 11, 2_999_999], [5, 7, 2_999_999, 3_000_000]]


def test_boundary_faces_are_the_faces_of_one_cell():
    two_tets = np.array([[0, 1, 2, 3], [1, 2, 3, 4]])
    faces = boundary_faces(two_tets)
    assert len(faces) == 6 and [1, 2, 3] not in faces.tolist()
    assert np.all(np.diff(faces, axis=1) > 0)  # sorted rows
    disk = so.meshgen.ball(1.0, h=0.3, dim=2)
    assert np.array_equal(boundary_faces(disk.cells(2)), disk.cells(1)[disk.boundary(1)])
    ball = so.meshgen.ball(1.0, h=0.5)
    surface = boundary_faces(ball.cells(3))
    assert np.array_equal(surface, ball.cells(2)[ball.boundary(2)])
    assert np.allclose(np.linalg.norm(ball.vertices[surface.ravel()], axis=1), 1.0, rtol=0, atol=1e-12)
