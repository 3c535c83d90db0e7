"""Closest points of segments and triangles, the simplex projection and the lattice, against
brute force."""

import numpy as np
import pytest

from shapeopt.errors import ParameterError
from shapeopt.geometry import (
    barycentric_lattice,
    circumradii,
    closest_barycentric,
    closest_points,
    project_to_simplex,
)


def dense(X, divisions=120):
    L = barycentric_lattice(X.shape[1], divisions)
    return np.einsum("sk,nkd->nsd", L, X)


@pytest.mark.parametrize("k, dim", [(1, 2), (1, 3), (2, 3)])
def test_closest_points_beat_every_point_of_a_dense_lattice(k, dim):
    rng = np.random.default_rng(k + 10 * dim)
    X = rng.normal(size=(200, k + 1, dim))
    P = rng.normal(size=(200, dim)) * 1.5
    lam = closest_barycentric(P, X)
    assert np.all(lam >= -1e-15) and np.allclose(lam.sum(axis=1), 1.0)
    Q = closest_points(P, X)
    assert np.allclose(Q, np.einsum("nk,nkd->nd", lam, X))
    # optimality of a convex problem: (v - Q) . (Q - P) >= 0 for every vertex v of the simplex
    assert np.einsum("nkd,nd->nk", X - Q[:, None], Q - P).min() > -1e-12
    d = np.linalg.norm(Q - P, axis=1)
    S = dense(X)
    brute = np.linalg.norm(S - P[:, None], axis=2).min(axis=1)
    assert np.all(d <= brute + 1e-12)
    assert np.all(brute - d < 0.05)  # the lattice's resolution


def test_degenerate_simplices_are_measured_as_their_edges():
    P = np.array([[0.5, 1.0], [-1.0, 0.0], [3.0, 0.0]])
    X = np.array([[[0.0, 0.0], [1.0, 0.0]]] * 3)
    assert np.allclose(closest_points(P, X), [[0.5, 0.0], [0.0, 0.0], [1.0, 0.0]])
    flat = np.array([[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]]])  # three collinear vertices
    assert np.allclose(closest_points(np.array([[1.5, 1.0, 0.0]]), flat), [[1.5, 0.0, 0.0]])
    point = np.array([[[1.0, 2.0, 3.0]]])
    assert np.allclose(closest_points(np.zeros((1, 3)), point), [[1.0, 2.0, 3.0]])
    with pytest.raises(ParameterError, match="points, segments or triangles"):
        closest_points(np.zeros((2, 3)), np.zeros((2, 4, 3)))


def test_the_simplex_projection_is_the_nearest_point_of_the_simplex():
    rng = np.random.default_rng(0)
    W = rng.normal(size=(300, 3)) * 2
    Pw = project_to_simplex(W)
    assert np.all(Pw >= 0) and np.allclose(Pw.sum(axis=1), 1.0)
    L = barycentric_lattice(3, 200)
    brute = np.linalg.norm(L[None] - W[:, None], axis=2).min(axis=1)
    d = np.linalg.norm(Pw - W, axis=1)
    assert np.all(d <= brute + 1e-12) and np.all(brute - d < 1e-2)
    inside = project_to_simplex(np.array([[0.2, 0.3, 0.5]]))
    assert np.allclose(inside, [[0.2, 0.3, 0.5]])


def test_the_lattice_holds_every_point_once():
    L = barycentric_lattice(3, 4)
    assert L.shape == (15, 3) and np.allclose(L.sum(axis=1), 1.0) and np.all(L >= 0)
    assert len({tuple(np.round(r, 12)) for r in L}) == 15
    assert barycentric_lattice(2, 5).shape == (6, 2) and barycentric_lattice(1, 5).shape == (1, 1)


def test_circumradii():
    X = np.array([[[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [0.0, 2.0, 0.0]],
                  [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]]])
    assert np.allclose(circumradii(X), [np.sqrt(2.0), np.inf])
    assert np.allclose(circumradii(X[:, :2]), [1.0, 0.5])
