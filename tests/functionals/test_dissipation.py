"""Friction (shapeopt.functionals.dissipation): values against exact integrals, the previous
state, its errors.  Its derivatives against central differences are in the registry-wide
contract (tests/functionals/test_contract.py)."""

import numpy as np
import pytest

import shapeopt as so
from shapeopt.testing import random_perturbation

#: int over the unit cube of x x^T, and of x
CUBE_SECOND_MOMENTS = np.full((3, 3), 0.25) + np.eye(3) * (1.0 / 3.0 - 0.25)
CUBE_FIRST_MOMENTS = np.full(3, 0.5)


def _affine_displacement(seed=0):
    rng = np.random.default_rng(seed)
    return rng.normal(size=(3, 3)) * 0.1, rng.normal(size=3) * 0.1


def test_the_friction_of_an_affine_displacement_is_the_exact_integral():
    """The consistent P1 mass matrix integrates |A x + b|^2 exactly (a quadratic, on a mesh
    that tiles the unit cube)."""
    cube = so.meshgen.box([0, 0, 0], [1, 1, 1], 0.25)
    A, b = _affine_displacement()
    moved = cube.with_vertices(cube.vertices + cube.vertices @ A.T + b)
    f = 1.7
    exact = 0.5 * f * (np.trace(A.T @ A @ CUBE_SECOND_MOMENTS) + 2 * b @ A @ CUBE_FIRST_MOMENTS + b @ b)
    assert so.Friction(f, reference=cube).total(moved) == pytest.approx(exact, rel=1e-12)


def test_lumped_friction_is_exact_for_a_uniform_shift_only():
    cube = so.meshgen.box([0, 0, 0], [1, 1, 1], 0.25)
    shifted = cube.with_vertices(cube.vertices + [0.1, -0.2, 0.3])
    assert so.Friction(2.0, reference=cube, lumped=True).total(shifted) == pytest.approx(0.14, rel=1e-12)
    A, b = _affine_displacement(1)
    moved = cube.with_vertices(cube.vertices + cube.vertices @ A.T + b)
    exact = so.Friction(2.0, reference=cube).total(moved)
    lumped = so.Friction(2.0, reference=cube, lumped=True).total(moved)
    assert lumped != pytest.approx(exact, rel=1e-6)
    assert lumped == pytest.approx(exact, rel=0.2)  # a first-order quadrature of the same integral


def test_the_friction_is_per_reference_measure():
    """A swollen piece of material drags like the piece it was: the weights come from the
    reference, not from the state the previous positions describe."""
    cube = so.meshgen.box([0, 0, 0], [1, 1, 1], 0.5)
    friction = so.Friction(1.0, reference=cube)
    friction.previous = 2.0 * cube.vertices  # swollen eightfold in volume
    shifted = cube.with_vertices(2.0 * cube.vertices + [0.1, 0.0, 0.0])
    assert friction.total(shifted) == pytest.approx(0.5 * 0.01 * 1.0, rel=1e-12)


def test_zero_with_zero_gradient_at_the_previous_state_and_its_hessian_is_the_mass_matrix():
    ball = random_perturbation(so.meshgen.ball(radius=1.0, h=0.5, seed=0), 0.05, seed=1)
    friction = so.Friction(3.0, reference=ball.copy())
    value, gradient = friction.value_and_gradient(ball)
    assert value == 0.0 and not gradient.any()
    H = friction.hessian(ball)
    ones = np.tile([1.0, 0.0, 0.0], ball.nv)
    assert ones @ (H @ ones) == pytest.approx(3.0 * so.Volume().total(ball), rel=1e-12)
    assert np.linalg.eigvalsh(H.toarray()).min() > 0  # the mass matrix is positive definite


def test_one_coefficient_per_element():
    cube = so.meshgen.box([0, 0, 0], [1, 1, 1], 0.5)
    n = cube.count(3)
    f = np.where(np.arange(n) % 2 == 0, 1.0, 3.0)
    shifted = cube.with_vertices(cube.vertices + [0.2, 0.0, 0.0])
    volumes = so.Volume().integrand(cube)
    assert so.Friction(f, reference=cube).total(shifted) == pytest.approx(0.5 * 0.04 * (f * volumes).sum())


@pytest.mark.parametrize("coefficient, match", [(0.0, "positive"), (-1.0, "positive"), (np.nan, "positive"),
                                                ([1.0, 2.0], "one per element")])
def test_bad_coefficients_are_refused(coefficient, match):
    cube = so.meshgen.box([0, 0, 0], [1, 1, 1], 0.5)
    with pytest.raises(so.ParameterError, match=match):
        so.Friction(coefficient, reference=cube)


def test_a_previous_state_of_another_mesh_is_refused():
    cube = so.meshgen.box([0, 0, 0], [1, 1, 1], 0.5)
    friction = so.Friction(1.0, reference=cube)
    friction.previous = cube.vertices[:-1]
    with pytest.raises(so.FunctionalError, match="previous state"):
        friction.total(cube)


def test_the_examples_in_the_docstrings_hold():
    import doctest

    import shapeopt.functionals.dissipation as module

    assert doctest.testmod(module).failed == 0
