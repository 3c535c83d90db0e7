import numpy as np
import pytest

import shapeopt as so
from shapeopt_hydrogel.analysis import element_centroids, radial_profile, slice_elements


def test_element_centroids_are_vertex_means(cube):
    m = cube(1)
    c = element_centroids(m)
    assert c.shape == (6, 3)
    np.testing.assert_allclose(c, m.vertices[m.cells(3)].mean(axis=1))
    np.testing.assert_allclose(element_centroids(m, grade=1)[0], m.vertices[m.cells(1)[0]].mean(axis=0))


def test_radial_profile_of_a_radial_function_recovers_it(ball):
    X = element_centroids(ball)
    r = np.linalg.norm(X, axis=1)
    prof = radial_profile(1.0 + r**2, X, center=[0, 0, 0], bins=8, weights=ball.measures())
    assert prof.radius.shape == prof.mean.shape == prof.std.shape == prof.count.shape == (8,)
    assert prof.count.sum() == ball.count(3)
    filled = prof.count > 0
    expected = 1.0 + (prof.radius * prof.max_radius) ** 2
    # a bin averages r^2 over its width: within the variation of r^2 across one bin
    width = prof.edges[1] - prof.edges[0]
    assert np.all(np.abs(prof.mean[filled] - expected[filled]) < 2 * width * prof.max_radius**2)
    assert prof.radius[-1] < 1.0 and prof.edges[-1] == 1.0


def test_radial_profile_of_a_constant_has_zero_spread():
    rng = np.random.default_rng(1)
    X = rng.uniform(-1, 1, size=(500, 3))
    prof = radial_profile(np.full(500, 3.0), X, bins=10)
    ok = prof.count > 0
    np.testing.assert_allclose(prof.mean[ok], 3.0)
    np.testing.assert_allclose(prof.std[ok], 0.0, atol=1e-12)


def test_radial_profile_weights_and_empty_bins():
    X = np.array([[0.1, 0, 0], [0.15, 0, 0], [1.0, 0, 0]])
    prof = radial_profile([1.0, 3.0, 5.0], X, center=[0, 0, 0], bins=[0, 0.5, 0.75, 1.0],
                          weights=[3.0, 1.0, 1.0])
    assert prof.mean[0] == pytest.approx((3 * 1 + 3) / 4)
    assert np.isnan(prof.mean[1]) and prof.count[1] == 0
    assert prof.mean[2] == 5.0  # the outermost sample lands in the last bin
    assert prof.as_table().shape == (3, 4)


def test_radial_profile_unnormalized_uses_distances():
    X = np.array([[0.5, 0.0], [2.0, 0.0]])
    prof = radial_profile([1.0, 2.0], X, center=[0, 0], bins=2, normalize=False)
    np.testing.assert_allclose(prof.edges, [0.0, 1.0, 2.0])
    np.testing.assert_allclose(prof.mean, [1.0, 2.0])


def test_radial_profile_bad_input():
    with pytest.raises(so.ParameterError, match="same length"):
        radial_profile([1.0, 2.0], np.zeros((3, 3)))
    with pytest.raises(so.ParameterError, match="weights"):
        radial_profile([1.0], np.zeros((1, 3)), weights=[-1.0])


@pytest.mark.parametrize("axis, offset", [("z", 0.3), ("x", 0.55), (1, 0.8)])
def test_slice_of_the_unit_cube_has_unit_area(cube, axis, offset):
    m = cube(3)
    s = slice_elements(m, np.arange(m.count(3)), axis=axis, offset=offset)
    assert s.area == pytest.approx(1.0, rel=1e-12)
    np.testing.assert_allclose(s.points[..., s.axis], offset)
    # each triangle carries the value of the tetrahedron it was cut from
    np.testing.assert_array_equal(s.values, s.element_ids)


def test_slice_cuts_exactly_the_straddling_tetrahedra(ball):
    offset = 0.17
    s = slice_elements(ball, np.ones(ball.count(3)), axis="z", offset=offset)
    z = ball.vertices[ball.cells(3)][:, :, 2]
    straddling = np.flatnonzero((z.min(axis=1) < offset) & (z.max(axis=1) >= offset))
    np.testing.assert_array_equal(np.unique(s.element_ids), straddling)
    # the polyhedral ball's cross-section is close to the disk of radius sqrt(1 - z^2)
    assert s.area == pytest.approx(np.pi * (1 - offset**2), rel=0.03)
    assert s.coords.shape == (len(s.element_ids), 3, 2)
    assert s.plane_axes == (0, 1)


def test_slice_tensor_values_and_empty_slice(ball):
    CG = np.broadcast_to(np.eye(3), (ball.count(3), 3, 3))
    s = slice_elements(ball, CG, axis="y", offset=0.0)
    assert s.values.shape[1:] == (3, 3)
    empty = slice_elements(ball, np.ones(ball.count(3)), axis="z", offset=5.0)
    assert empty.area == 0.0 and empty.points.shape == (0, 3, 3)


def test_slice_bad_input(ball, disk):
    with pytest.raises(so.MeshError, match="tetrahedral"):
        slice_elements(disk, np.ones(disk.count(2)))
    with pytest.raises(so.ParameterError, match="one entry per tetrahedron"):
        slice_elements(ball, np.ones(3))
    with pytest.raises(so.ParameterError, match="axis"):
        slice_elements(ball, np.ones(ball.count(3)), axis="w")
