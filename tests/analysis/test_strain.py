import numpy as np
import pytest

import shapeopt as so
from shapeopt_hydrogel.analysis import cauchy_green, invariants, strain_invariants

A_GENERAL = np.array([[1.2, 0.3, -0.1], [0.1, 0.9, 0.2], [0.05, 0.4, 1.5]])


def test_identity_gives_no_strain(ball):
    inv = strain_invariants(ball, ball.copy())
    np.testing.assert_allclose(inv.I1, 3.0, atol=1e-12)
    np.testing.assert_allclose(inv.I2, 3.0, atol=1e-12)
    np.testing.assert_allclose(inv.I3, 1.0, atol=1e-12)


def test_rigid_motion_gives_no_strain(ball, rotation):
    moved = ball.with_vertices(ball.vertices @ rotation(3).T + [0.3, -1.0, 2.0])
    inv = strain_invariants(ball, moved)
    np.testing.assert_allclose(inv.I1, 3.0, atol=1e-12)
    np.testing.assert_allclose(inv.I3, 1.0, atol=1e-12)


def test_affine_map_gives_invariants_of_right_cauchy_green(ball):
    C = A_GENERAL.T @ A_GENERAL
    deformed = ball.with_vertices(ball.vertices @ A_GENERAL.T)
    inv = invariants(cauchy_green(ball, deformed))
    np.testing.assert_allclose(inv.I1, np.trace(C), rtol=1e-12)
    np.testing.assert_allclose(inv.I2, 0.5 * (np.trace(C) ** 2 - np.trace(C @ C)), rtol=1e-12)
    np.testing.assert_allclose(inv.I3, np.linalg.det(A_GENERAL) ** 2, rtol=1e-12)


def test_invariants_do_not_depend_on_the_reference_frame(ball, rotation):
    """A rotated reference state (and a rotated deformed state) leave the invariants alone."""
    deformed = ball.with_vertices(ball.vertices @ A_GENERAL.T)
    Q1, Q2 = rotation(1), rotation(2)
    base = strain_invariants(ball, deformed)
    turned = strain_invariants(ball.with_vertices(ball.vertices @ Q1.T),
                               deformed.with_vertices(deformed.vertices @ Q2.T))
    for a, b in zip(base, turned):
        np.testing.assert_allclose(a, b, rtol=1e-11)


def test_radial_map_strain_matches_its_deformation_gradient(ball):
    """x -> x (1 + |x|^2 / 2): F = (1 + r^2/2) I + x x^T, so det F = (1 + r^2/2)^2 (1 + 3r^2/2)."""
    r2 = np.sum(ball.vertices**2, axis=1, keepdims=True)
    deformed = ball.with_vertices(ball.vertices * (1 + 0.5 * r2))
    inv = strain_invariants(ball, deformed)
    centroid_r2 = np.sum(ball.vertices[ball.cells(3)].mean(axis=1) ** 2, axis=1)
    expected_I3 = ((1 + centroid_r2 / 2) ** 2 * (1 + 1.5 * centroid_r2)) ** 2
    # piecewise-linear elements see the average gradient: agreement to the mesh's resolution
    assert np.median(np.abs(inv.I3 / expected_I3 - 1)) < 0.05
    assert np.polyfit(centroid_r2, inv.I3, 1)[0] > 0  # I3 grows with radius


def test_surface_grade_strain_of_uniform_scaling(ball):
    deformed = ball.with_vertices(2.0 * ball.vertices)
    CG = cauchy_green(ball, deformed, grade=2)
    assert CG.shape == (ball.count(2), 2, 2)
    np.testing.assert_allclose(invariants(CG).I1, 8.0, rtol=1e-12)
    np.testing.assert_allclose(invariants(CG).I3, 16.0, rtol=1e-12)


def test_two_dimensional_mesh(disk):
    A = np.array([[1.5, 0.2], [0.0, 0.8]])
    inv = strain_invariants(disk, disk.with_vertices(disk.vertices @ A.T))
    np.testing.assert_allclose(inv.I1, np.trace(A.T @ A), rtol=1e-12)
    np.testing.assert_allclose(inv.I3, np.linalg.det(A) ** 2, rtol=1e-12)


def test_different_topology_is_an_error(ball, coarse_ball):
    with pytest.raises(so.MeshError, match="same vertices"):
        cauchy_green(ball, coarse_ball)
    shuffled = so.Mesh(ball.vertices, ball.cells(3)[::-1])
    with pytest.raises(so.MeshError, match="different grade-3 elements"):
        cauchy_green(ball, shuffled)


def test_degenerate_reference_element_is_named():
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0.0]])
    flat = so.Mesh(V, np.array([[0, 1, 2, 3]]))
    with pytest.raises(so.MeshError, match="reference element 0"):
        cauchy_green(flat, flat.copy())


def test_invariants_reject_non_square_input():
    with pytest.raises(so.MeshError, match="square"):
        invariants(np.zeros((4, 3, 2)))
