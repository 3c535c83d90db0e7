"""Small meshes for the analysis tests (built once per session: mesh generation dominates)."""

import numpy as np
import pytest

import shapeopt as so

# the unit cube as 6 tetrahedra around the main diagonal (corner index = x + 2y + 4z)
_CUBE_TETS = np.array([[0, 1, 3, 7], [0, 1, 5, 7], [0, 2, 3, 7], [0, 2, 6, 7], [0, 4, 5, 7], [0, 4, 6, 7]])


def cube_mesh(n=2):
    """n^3 cubes of 6 tetrahedra each filling the unit cube."""
    g = np.arange(n + 1)
    X, Y, Z = np.meshgrid(g, g, g, indexing="ij")
    V = np.c_[X.ravel(), Y.ravel(), Z.ravel()].astype(float) / n
    vid = lambda i, j, k: (i * (n + 1) + j) * (n + 1) + k  # noqa: E731
    i, j, k = (a.ravel() for a in np.meshgrid(np.arange(n), np.arange(n), np.arange(n), indexing="ij"))
    corners = np.stack([vid(i + (c & 1), j + ((c >> 1) & 1), k + ((c >> 2) & 1)) for c in range(8)], axis=1)
    return so.Mesh(V, corners[:, _CUBE_TETS].reshape(-1, 4))


@pytest.fixture(scope="session")
def ball():
    """A unit ball, h = 0.3."""
    return so.meshgen.ball(1.0, h=0.3)


@pytest.fixture(scope="session")
def coarse_ball():
    """A coarser unit ball, h = 0.4."""
    return so.meshgen.ball(1.0, h=0.4)


@pytest.fixture(scope="session")
def disk():
    return so.meshgen.ball(1.0, h=0.2, dim=2)


def random_rotation(seed=0):
    """A proper rotation matrix (det +1) from a QR decomposition."""
    Q, R = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))
    Q = Q * np.sign(np.diag(R))
    if np.linalg.det(Q) < 0:
        Q[:, 0] = -Q[:, 0]
    return Q


@pytest.fixture(scope="session")
def rotation():
    """``rotation(seed)``: a random proper rotation matrix."""
    return random_rotation


@pytest.fixture(scope="session")
def cube():
    """``cube(n)``: the unit cube as n^3 x 6 tetrahedra."""
    return cube_mesh
