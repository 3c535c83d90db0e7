"""Barrier: the smooth local barrier Newton uses to find contacts."""

import numpy as np
import pytest

import shapeopt as so
from shapeopt.functionals.barrier import Barrier, barrier_terms
from shapeopt_hydrogel import Plane, Sphere


def test_barrier_profile():
    s = np.array([-1.0, 0.0, 1e-3, 0.5, 1.0, 2.0])
    B, dB, d2B = barrier_terms(s)
    assert np.isinf(B[0]) and np.isinf(B[1])
    assert B[2] == pytest.approx(-((1e-3 - 1) ** 2) * np.log(1e-3))
    assert B[4] == B[5] == 0 and dB[4] == 0 and d2B[5] == 0
    assert dB[3] < 0 and d2B[3] > 0  # repulsive and convex inside the range
    # C2 at s = 1: value, slope and curvature all vanish from the inside
    B1, dB1, d2B1 = barrier_terms(np.array([1 - 1e-7]))
    assert abs(B1[0]) < 1e-20 and abs(dB1[0]) < 1e-12 and abs(d2B1[0]) < 1e-6


def test_barrier_is_zero_away_from_the_bound_and_infinite_past_it():
    pts = so.Mesh([[0.0, 0.0, 2.0], [0.0, 0.0, 0.5], [0.0, 0.0, 0.001], [0.0, 0.0, -0.1]])
    b = Barrier(Plane((0, 0, 1), 0.0), gap=0.01, stiffness=2.0)
    vals = b.integrand(pts)
    assert vals[0] == 0 and vals[1] == 0 and vals[2] > 0 and np.isinf(vals[3])


def test_derivatives_inside_the_range():
    rng = np.random.default_rng(0)
    centre = np.array([0.0, 0.0, 0.0])
    # points just outside a unit sphere, within the barrier's range (level set 0 < c < gap)
    u = rng.normal(size=(12, 3))
    u /= np.linalg.norm(u, axis=1)[:, None]
    pts = so.Mesh(u * (1 + 0.03 * rng.random((12, 1))))
    b = Barrier(Sphere(centre, 1.0), gap=0.1, stiffness=0.7)
    assert np.all(b.integrand(pts) > 0)
    assert so.check_gradient(b, pts, h=1e-7) < 1e-6
    assert so.check_hessian(b, pts, h=1e-7) < 1e-5


def test_parameters_are_checked():
    with pytest.raises(so.ParameterError, match="gap"):
        Barrier(Plane((0, 0, 1), 0.0), gap=0.0)
    with pytest.raises(so.ParameterError, match="Functional"):
        Barrier("wall")
