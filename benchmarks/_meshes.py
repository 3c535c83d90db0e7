"""Shared benchmark helpers: structured meshes of a given size (independent of the
generators) and a best-of-n timer."""

import time

import numpy as np

import shapeopt as so

# the unit cube as 6 tetrahedra around the main diagonal (corner index = x + 2y + 4z)
_CUBE_TETS = np.array([[0, 1, 3, 7], [0, 1, 5, 7], [0, 2, 3, 7], [0, 2, 6, 7], [0, 4, 5, 7], [0, 4, 6, 7]])


def cube_grid(n_tets, jitter=0.1, seed=0):
    """About ``n_tets`` tetrahedra filling a cube, vertices jittered (non-symmetric)."""
    n = max(1, round((n_tets / 6) ** (1 / 3)))
    g = np.arange(n + 1)
    X, Y, Z = np.meshgrid(g, g, g, indexing="ij")
    V = np.c_[X.ravel(), Y.ravel(), Z.ravel()].astype(float) / n
    vid = lambda i, j, k: (i * (n + 1) + j) * (n + 1) + k  # noqa: E731
    i, j, k = np.meshgrid(np.arange(n), np.arange(n), np.arange(n), indexing="ij")
    i, j, k = i.ravel(), j.ravel(), k.ravel()
    corners = np.stack([vid(i + (c & 1), j + ((c >> 1) & 1), k + ((c >> 2) & 1)) for c in range(8)], axis=1)
    T = corners[:, _CUBE_TETS].reshape(-1, 4)
    rng = np.random.default_rng(seed)
    V = V + jitter / n * rng.uniform(-1, 1, V.shape)
    return so.Mesh(V, T)


def surface_of(mesh):
    """The boundary triangles of a tetrahedral mesh as a surface mesh (same vertices)."""
    return so.Mesh(mesh.vertices, mesh.cells(2)[mesh.boundary(2)])


def best_time(fn, repeat):
    """Shortest wall time of ``repeat`` calls of ``fn`` (seconds)."""
    best = np.inf
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best
