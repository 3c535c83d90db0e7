"""Small non-symmetric meshes of every grade for the hydrogel plugin's tests."""

import numpy as np
import pytest

import shapeopt as so
from shapeopt.testing import random_perturbation

def cube_mesh(n=2):
    """n^3 cubes of 6 tetrahedra each, all positively oriented."""
    return so.meshgen.box([0.0, 0.0, 0.0], [1.0, 1.0, 1.0], 1.0 / n)


def square_mesh(n=3):
    """n^2 squares of 2 triangles each in the unit square."""
    g = np.arange(n + 1)
    X, Y = np.meshgrid(g, g, indexing="ij")
    V = np.c_[X.ravel(), Y.ravel()].astype(float) / n
    vid = lambda i, j: i * (n + 1) + j  # noqa: E731
    i, j = (a.ravel() for a in np.meshgrid(np.arange(n), np.arange(n), indexing="ij"))
    T = np.concatenate([np.c_[vid(i, j), vid(i + 1, j), vid(i + 1, j + 1)], np.c_[vid(i, j), vid(i + 1, j + 1), vid(i, j + 1)]])
    return so.Mesh(V, T)


def interval_mesh(n=5):
    """n edges on [0, 1]."""
    return so.Mesh(np.linspace(0.0, 1.0, n + 1)[:, None], np.c_[np.arange(n), np.arange(1, n + 1)])


def mixed_orientation(mesh, seed=0):
    """The same mesh with every other top-grade element's vertex order flipped (as in
    sphereweighted.mesh, where half the tetrahedra are negatively ordered)."""
    cells = mesh.cells(mesh.max_grade).copy()
    cells[::2, [0, 1]] = cells[::2, [1, 0]]
    return so.Mesh(mesh.vertices.copy(), cells)


def one_tetrahedron():
    return so.Mesh(np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]]), np.array([[0, 1, 2, 3]]))


@pytest.fixture(params=[1, 2, 3], ids=["1D", "2D", "3D"])
def any_dim_mesh(request):
    """A reference mesh of each dimension (mixed orientation) and a perturbed current state."""
    make = {1: interval_mesh, 2: square_mesh, 3: cube_mesh}[request.param]
    ref = mixed_orientation(make())
    return ref, random_perturbation(ref, scale=0.15, seed=request.param)
