"""Exactness of the simplex quadrature rules on monomials."""

import itertools
from math import factorial

import numpy as np
import pytest

from shapeopt.errors import ParameterError
from shapeopt.quadrature import simplex_rule


def exact_monomial_average(exponents):
    """Mean of prod(u_i^a_i) over the reference k-simplex (measure 1/k!):
    k! * prod(a_i!) / (sum a_i + k)!."""
    k = len(exponents)
    return factorial(k) * np.prod([factorial(a) for a in exponents]) / factorial(sum(exponents) + k)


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
