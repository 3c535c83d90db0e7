import math

import numpy as np
import pytest

from shapeopt.mesh import measure as M


def random_simplices(n, k, d, seed=0):
    return np.random.default_rng(seed).normal(size=(n, k + 1, d))


def numeric_gradient(f, X, h=1e-6):
    G = np.zeros_like(X)
    for a in range(X.shape[1]):
        for i in range(X.shape[2]):
            Xp, Xm = X.copy(), X.copy()
            Xp[:, a, i] += h
            Xm[:, a, i] -= h
            G[:, a, i] = (f(Xp) - f(Xm)) / (2 * h)
    return G


CASES = [(1, 1), (1, 2), (1, 3), (2, 2), (2, 3), (3, 3)]


@pytest.mark.parametrize("k, d", CASES)
def test_measure_gradient_matches_central_differences(k, d):
    X = random_simplices(20, k, d)
    value, grad = M.measure_gradient(X)
    assert np.allclose(value, M.measure(X))
    assert np.allclose(grad, numeric_gradient(M.measure, X), atol=1e-7)


@pytest.mark.parametrize("k, d", CASES)
def test_measure_hessian_matches_central_differences(k, d):
    X = random_simplices(10, k, d, seed=1)
    H = M.measure_hessian(X)
    for a in range(k + 1):
        for i in range(d):
            Xp, Xm = X.copy(), X.copy()
            Xp[:, a, i] += 1e-6
            Xm[:, a, i] -= 1e-6
            col = (M.measure_gradient(Xp)[1] - M.measure_gradient(Xm)[1]) / 2e-6
            assert np.allclose(H[:, :, :, a, i], col, atol=1e-6)
    # symmetric blocks
    assert np.allclose(H, H.transpose(0, 3, 4, 1, 2))


def test_known_measures():
    tet = np.array([[[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]]], float)
    assert M.measure(tet)[0] == pytest.approx(1 / 6)
    assert M.signed_measure(tet[:, [1, 0, 2, 3]])[0] == pytest.approx(-1 / 6)
    tri3 = np.array([[[0, 0, 0], [2, 0, 0], [0, 3, 0]]], float)
    assert M.measure(tri3)[0] == pytest.approx(3.0)
    edge = np.array([[[1, 1, 1], [2, 3, 3]]], float)
    assert M.measure(edge)[0] == pytest.approx(3.0)
    tri2 = np.array([[[0, 0], [1, 0], [0, 1]]], float)
    assert M.signed_measure(tri2)[0] == pytest.approx(0.5)
    assert M.signed_measure(tri2[:, ::-1])[0] == pytest.approx(-0.5)


def test_signed_gradient_sign_follows_orientation():
    X = random_simplices(30, 3, 3, seed=3)
    v, g = M.signed_measure_gradient(X)
    assert np.allclose(g, numeric_gradient(M.signed_measure, X), atol=1e-7)
    # the gradient of the unsigned volume is the signed one times the sign
    _, gu = M.measure_gradient(X)
    assert np.allclose(gu, g * np.sign(v)[:, None, None])


def test_regular_simplex_measure_formula():
    # volume of the regular k-simplex with unit edges is sqrt(k+1) / (k! sqrt(2^k))
    for k in (1, 2, 3):
        X = np.eye(k + 1)[None] / math.sqrt(2)  # regular simplex in R^{k+1}, edge 1
        if k + 1 > 3:
            continue
        expected = math.sqrt(k + 1) / (math.factorial(k) * math.sqrt(2**k))
        assert M.measure(X)[0] == pytest.approx(expected)


def test_the_tet_volume_hessian_product_equals_its_block_definition_and_central_differences():
    from shapeopt.mesh import measure

    rng = np.random.default_rng(7)
    X = rng.normal(size=(50, 4, 3))
    scale = rng.normal(size=50)
    fast = np.zeros((50, 4, 3, 4, 3))
    measure.add_tet_volume_hessian(fast, X, scale)
    blocks = np.zeros((50, 4, 3, 4, 3))
    measure._add_tet_volume_hessian_blocks(blocks, X, scale)
    assert np.array_equal(fast, blocks)
    # a non-contiguous output takes the block path and gets the same numbers
    strided = np.zeros((4, 3, 4, 3, 50)).transpose(4, 0, 1, 2, 3)
    measure.add_tet_volume_hessian(strided, X, scale)
    assert np.array_equal(strided, blocks)
    # and it is the second derivative of 6 V_signed: central differences of the gradient
    def grad6(Y):
        return 6.0 * measure.signed_measure_gradient(Y)[1]
    eps = 1e-6
    H = np.zeros((1, 4, 3, 4, 3))
    measure.add_tet_volume_hessian(H, X[:1], np.ones(1))
    for a in range(4):
        for i in range(3):
            Xp, Xm = X[:1].copy(), X[:1].copy()
            Xp[0, a, i] += eps
            Xm[0, a, i] -= eps
            column = (grad6(Xp) - grad6(Xm))[0] / (2 * eps)
            assert np.allclose(H[0, :, :, a, i], column, atol=1e-7)
