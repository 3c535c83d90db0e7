"""Small meshes for the analysis tests (built once per session: mesh generation dominates)."""

import numpy as np
import pytest

import shapeopt as so

def cube_mesh(n=2):
    """n^3 cubes of 6 tetrahedra each filling the unit cube."""
    return so.meshgen.box([0.0, 0.0, 0.0], [1.0, 1.0, 1.0], 1.0 / n)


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


@pytest.fixture(scope="module")
def pyvista_off_screen():
    """pyvista renders without a screen for the module's tests (and as before afterwards)."""
    import pyvista

    previous = pyvista.OFF_SCREEN
    pyvista.OFF_SCREEN = True
    yield pyvista
    pyvista.OFF_SCREEN = previous
