"""The one scatter: per-element results onto vertices and into sparse Hessians, checked
against dense per-element sums."""

import numpy as np
import pytest

from shapeopt.functionals import assemble
from shapeopt.mesh.mesh import HessianPattern


def random_cells(n, kp1, nv, seed):
    rng = np.random.default_rng(seed)
    return np.stack([rng.choice(nv, size=kp1, replace=False) for _ in range(n)])


def dense_gradient(cells, grads, nv):
    out = np.zeros((nv, grads.shape[2]))
    for e, cell in enumerate(cells):
        for a, v in enumerate(cell):
            out[v] += grads[e, a]
    return out


def dense_hessian(cells, blocks, nv):
    dim = blocks.shape[2]
    H = np.zeros((nv * dim, nv * dim))
    for e, cell in enumerate(cells):
        for a, u in enumerate(cell):
            for b, v in enumerate(cell):
                H[u * dim:(u + 1) * dim, v * dim:(v + 1) * dim] += blocks[e, a, :, b, :]
    return H


@pytest.mark.parametrize("by_slot", [False, True])
@pytest.mark.parametrize("kp1, dim", [(2, 3), (3, 2), (4, 3)])
def test_scatter_gradient_sums_every_element_vertex(kp1, dim, by_slot):
    nv = 9
    cells = random_cells(30, kp1, nv, seed=kp1)
    grads = np.random.default_rng(dim).normal(size=(30, kp1, dim))
    expected = dense_gradient(cells, grads, nv)
    np.testing.assert_allclose(assemble.scatter_gradient(cells, grads, nv, by_slot=by_slot), expected, atol=1e-13)
    # a coordinate-major view takes the row-by-row path
    GT = np.ascontiguousarray(grads.transpose(2, 1, 0))
    np.testing.assert_allclose(assemble.scatter_gradient(cells, GT.transpose(2, 1, 0), nv, by_slot=by_slot),
                               expected, atol=1e-13)


def test_by_slot_rounds_like_a_difference_of_two_bincounts():
    rng = np.random.default_rng(0)
    nv = 12
    i, j = np.triu_indices(nv, 1)
    f = rng.normal(size=(i.size, 3)) * 10.0 ** rng.integers(-8, 8, size=(i.size, 1))
    got = assemble.scatter_gradient(np.stack([i, j], axis=1), np.stack([f, -f], axis=1), nv, by_slot=True)
    for k in range(3):
        old = np.bincount(i, weights=f[:, k], minlength=nv) - np.bincount(j, weights=f[:, k], minlength=nv)
        assert np.array_equal(got[:, k], old)


@pytest.mark.parametrize("by_slot", [False, True])
@pytest.mark.parametrize("kp1, dim", [(2, 3), (3, 2), (4, 3)])
def test_scatter_hessian_matches_dense_blocks(kp1, dim, by_slot):
    nv = 7
    cells = random_cells(20, kp1, nv, seed=kp1 + dim)
    blocks = np.random.default_rng(1).normal(size=(20, kp1, dim, kp1, dim))
    expected = dense_hessian(cells, blocks, nv)
    H = assemble.scatter_hessian(cells, blocks, nv, by_slot=by_slot)
    assert H.shape == (nv * dim, nv * dim)
    np.testing.assert_allclose(H.toarray(), expected, atol=1e-13)
    pattern = HessianPattern(cells, nv, dim)
    np.testing.assert_allclose(assemble.scatter_hessian(cells, blocks, nv, pattern=pattern).toarray(), expected,
                               atol=1e-13)


def test_scatter_values_keeps_the_value_shape():
    cells = np.array([[0, 1], [1, 2]])
    values = np.arange(2 * 2 * 3, dtype=float).reshape(2, 2, 3)
    out = assemble.scatter_values(cells, values, 4)
    assert out.shape == (4, 3)
    np.testing.assert_array_equal(out, [values[0, 0], values[0, 1] + values[1, 0], values[1, 1], np.zeros(3)])


def test_scatter_element_values_places_the_selected_elements():
    values = np.array([[1.0, 2.0], [3.0, 4.0], [-0.5, 0.25]])
    out = assemble.scatter_element_values(np.array([4, 0, 2]), values, 6)
    assert out.shape == (6, 2)
    np.testing.assert_array_equal(out, [[3, 4], [0, 0], [-0.5, 0.25], [0, 0], [1, 2], [0, 0]])
    np.testing.assert_array_equal(assemble.scatter_element_values(np.array([1, 1]), np.array([2.0, 3.0]), 3),
                                  [0.0, 5.0, 0.0])
    assert assemble.scatter_element_values(np.array([], dtype=int), np.zeros(0), 2).tolist() == [0.0, 0.0]
