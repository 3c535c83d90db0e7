"""shapeopt.symbolic: sympy expressions as vectorized numpy functions, and tracing."""

import subprocess
import sys

import numpy as np
import pytest
import sympy as sp

from shapeopt import symbolic
from shapeopt.errors import FunctionalError, ParameterError

x, y, z = sp.symbols("x y z")


def test_value_gradient_hessian_match_hand_derivatives():
    f = symbolic.SymbolicFunction(x**2 * y + sp.sin(z), 3)
    P = np.random.default_rng(0).uniform(-1, 1, (5, 3))
    X, Y, Z = P.T
    assert np.allclose(f.value(P), X**2 * Y + np.sin(Z))
    assert np.allclose(f.gradient(P), np.stack([2 * X * Y, X**2, np.cos(Z)], axis=1))
    H = f.hessian(P)
    assert H.shape == (5, 3, 3)
    assert np.allclose(H[:, 0, 0], 2 * Y) and np.allclose(H[:, 0, 1], 2 * X) and np.allclose(H[:, 1, 0], 2 * X)
    assert np.allclose(H[:, 2, 2], -np.sin(Z)) and np.allclose(H[:, 1, 1], 0)


def test_constants_broadcast_to_the_number_of_points():
    P = np.zeros((4, 2))
    c = symbolic.SymbolicFunction(3, 2)
    assert c.value(P).shape == (4,) and np.all(c.value(P) == 3)
    assert c.gradient(P).shape == (4, 2) and np.all(c.gradient(P) == 0)
    assert c.hessian(P).shape == (4, 2, 2)
    lin = symbolic.SymbolicFunction(2 * x - y, 2)
    assert np.array_equal(lin.gradient(P), np.tile([2.0, -1.0], (4, 1)))


def test_coordinates_match_by_name_and_fields_get_derivatives():
    xr = sp.Symbol("x", real=True)  # different assumptions, same name
    p, a, b = sp.symbols("p a b")
    f = symbolic.SymbolicFunction(xr * p**2 + a * b, 2, fields=[p, (a, b)])
    P = np.array([[2.0, 0.0], [3.0, 1.0]])
    phi = np.array([1.0, 2.0])
    vec = np.array([[1.0, 5.0], [2.0, 7.0]])
    assert np.allclose(f.value(P, phi, vec), [2 + 5, 12 + 14])
    dphi, dvec = f.field_gradients(P, phi, vec)
    assert np.allclose(dphi, 2 * P[:, 0] * phi)
    assert np.allclose(dvec, vec[:, ::-1])
    assert np.allclose(f.gradient(P, phi, vec), np.stack([phi**2, np.zeros(2)], axis=1))


def test_errors_name_the_problem():
    with pytest.raises(FunctionalError, match="z"):
        symbolic.SymbolicFunction(z, 2)
    with pytest.raises(ParameterError, match="unknown symbols w"):
        symbolic.SymbolicFunction(x * sp.Symbol("w"), 3)
    with pytest.raises(ParameterError):
        symbolic.as_expression(object())
    with pytest.raises(ParameterError, match="scalar"):
        symbolic.as_expression(sp.Eq(x, 1))


def test_trace_arithmetic_callables_and_refuse_ufuncs():
    assert sp.simplify(symbolic.trace(lambda X: X[:, 0] ** 2 + X[:, 1] * X[:, 2], 3) - (x**2 + y * z)) == 0
    assert sp.simplify(symbolic.trace(lambda X: np.sum(X**2, axis=1), 2) - (x**2 + y**2)) == 0
    assert symbolic.trace(lambda X: np.sin(X[:, 0]), 3) is None
    assert symbolic.trace(lambda X: np.where(X[:, 0] > 0, 1.0, 0.0), 2) is None
    assert symbolic.trace(lambda X: X, 2) is None  # not one value per point
    assert float(symbolic.trace(lambda X: np.ones(len(X)), 2)) == 1.0
    f0 = symbolic.field_symbols(0)
    v1 = symbolic.field_symbols(1, (2,))
    traced = symbolic.trace(lambda X, p, v: p**2 * X[:, 0] + v[:, 1], 2, [(), (2,)])
    assert sp.simplify(traced - (f0**2 * x + v1[1])) == 0


def test_trace_rejects_an_expression_that_disagrees_with_the_callable():
    # a callable that behaves differently on floats than on symbols
    def sneaky(X):
        if X.dtype == object:
            return X[:, 0]
        return 2 * X[:, 0]

    assert symbolic.trace(sneaky, 2) is None


def test_import_shapeopt_does_not_import_sympy():
    code = "import sys, shapeopt, shapeopt.symbolic, shapeopt.functionals.integrals; print('sympy' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
