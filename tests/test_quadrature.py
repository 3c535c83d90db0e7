"""Exactness of the simplex quadrature rules on monomials."""

import itertools
from math import factorial, prod

import numpy as np
import pytest

from shapeopt.errors import ParameterError
from shapeopt.functionals.integrals import ADAPTIVE_ORDERS
from shapeopt.quadrature import simplex_children, simplex_rule


def exact_monomial_average(exponents):
    """Mean of prod(u_i^a_i) over the reference k-simplex (measure 1/k!):
    k! * prod(a_i!) / (sum a_i + k)!."""
    k = len(exponents)
    # Python integers: the factorials of the high orders overflow int64
    return factorial(k) * prod(factorial(int(a)) for a in exponents) / factorial(int(sum(exponents)) + k)


@pytest.mark.parametrize("k,max_order", [(1, 11), (2, 8), (3, 7)])
def test_rules_are_exact_on_monomials_up_to_their_order(k, max_order):
    for order in range(0, max_order + 1):
        points, weights = simplex_rule(k, order)
        assert points.shape == (weights.size, k + 1)
        assert np.allclose(points.sum(axis=1), 1.0)
        assert abs(weights.sum() - 1.0) < 1e-13
        assert np.all(weights > 0) and np.all(points >= 0)
        coords = points[:, 1:]
        for exponents in itertools.product(range(order + 1), repeat=k):
            if sum(exponents) > order:
                continue
            approx = weights @ np.prod(coords ** np.array(exponents), axis=1)
            assert approx == pytest.approx(exact_monomial_average(exponents), rel=1e-12, abs=1e-15)


@pytest.mark.parametrize("k", [1, 2, 3])
def test_rules_are_not_exact_one_degree_past_their_order(k):
    # order 3 uses 2 points per direction: exact to degree 3, and degree 4 must fail,
    # which proves the test above could fail
    points, weights = simplex_rule(k, 3)
    u = points[:, 1]
    assert weights @ u**4 != pytest.approx(exact_monomial_average((4,) + (0,) * (k - 1)), rel=1e-8)


def test_point_rule_and_bad_arguments():
    points, weights = simplex_rule(0, 5)
    assert points.shape == (1, 1) and weights.tolist() == [1.0]
    with pytest.raises(ParameterError):
        simplex_rule(4, 2)
    with pytest.raises(ParameterError):
        simplex_rule(2, -1)
    with pytest.raises(ValueError):
        simplex_rule(2, 3)[1][0] = 0.0  # rules are shared: read-only


def _monomial_errors(k, order, points, weights):
    """Relative errors of a rule on every monomial of total degree <= order (vectorized)."""
    exponents = np.array([e for e in itertools.product(range(order + 1), repeat=k) if sum(e) <= order])
    coords = points[:, 1:]
    approx = weights @ np.prod(coords[:, None, :] ** exponents[None, :, :], axis=2)
    exact = np.array([exact_monomial_average(tuple(e)) for e in exponents])
    return np.abs(approx - exact) / exact


@pytest.mark.parametrize("k", [1, 2, 3])
@pytest.mark.parametrize("order", ADAPTIVE_ORDERS)
def test_adaptive_ladder_rules_are_exact_to_their_order(k, order):
    # the high orders the adaptive integrals climb to: every monomial u^a v^b w^c up to the
    # order against k! a! b! c! / (a+b+c+k)!
    points, weights = simplex_rule(k, order)
    assert points.shape[0] == ((order + 1) // 2) ** k
    assert np.all(weights > 0) and np.all(points > 0)
    assert np.max(_monomial_errors(k, order, points, weights)) < 1e-12


@pytest.mark.parametrize("k", [1, 2, 3])
def test_children_tile_the_simplex(k):
    children = simplex_children(k)
    assert children.shape == (2**k, k + 1, k + 1)
    assert np.allclose(children.sum(axis=2), 1.0)
    # each child has 1/2^k of the measure (Cartesian coordinates are barycentric 1..k)
    edges = children[:, 1:, 1:] - children[:, :1, 1:]
    assert np.allclose(np.abs(np.linalg.det(edges)), 1.0 / 2**k)
    # a rule on every child, weights divided by 2^k, is still exact: the children tile the parent
    order = 6
    bary, weights = simplex_rule(k, order)
    points = np.einsum("qa,cab->cqb", bary, children).reshape(-1, k + 1)
    composite = np.tile(weights, 2**k) / 2**k
    assert np.max(_monomial_errors(k, order, points, composite)) < 1e-12
    with pytest.raises(ValueError):
        children[0, 0, 0] = 2.0
    with pytest.raises(ParameterError):
        simplex_children(0)
