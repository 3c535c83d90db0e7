"""Bead placement: the Thomson problem on the shell (known minima: N=12 is the icosahedron,
energy 49.165253058 on the unit sphere, scaling as 1/R on a shell of radius R)."""

import numpy as np
import pytest

import shapeopt as so
from shapeopt_hydrogel import Beads, place_beads
from shapeopt_hydrogel.beads import bead_overlap, thomson_energy


def test_twelve_beads_form_an_icosahedron_on_the_shell():
    c = place_beads(12, bead_radius=0.4, gel_radius=1.0, seed=3)
    R = 1.4
    np.testing.assert_allclose(np.linalg.norm(c, axis=1), R, rtol=1e-10)
    assert thomson_energy(c) == pytest.approx(49.165253058 / R, rel=1e-9)
    # icosahedron: every centre has 5 nearest neighbours at the edge length R * 1.0514622
    d = np.linalg.norm(c[:, None] - c[None], axis=-1)
    nearest = np.sort(d, axis=1)[:, 1:6]
    np.testing.assert_allclose(nearest, R * 1.0514622242, rtol=1e-6)


def test_the_same_seed_gives_the_same_beads():
    a = place_beads(20, 0.7, seed=11)
    b = place_beads(20, 0.7, seed=11)
    np.testing.assert_array_equal(a, b)
    c = place_beads(20, 0.7, seed=12)
    assert thomson_energy(c) == pytest.approx(thomson_energy(a), rel=1e-6)  # same minimum, 20 charges
    # the beads touch the unit gel: the gel's surface points toward each centre are on the bead
    surface = a / np.linalg.norm(a, axis=1, keepdims=True)
    np.testing.assert_allclose(Beads(a, 0.7).values_at(surface), 0.0, atol=1e-9)


@pytest.mark.parametrize("n, radius", [(20, 0.7), (40, 0.3)])
def test_the_beads_do_not_depend_on_the_last_bits_of_the_arithmetic(monkeypatch, n, radius):
    """The Thomson energy is the same for every turn of its minimum and the turn Newton ends
    at hangs on the last bits of the path: a start perturbed by 1e-15 (what another processor
    or BLAS does to the path) gave 20 beads turned by 0.3 before the minimum was turned to the
    start.  Now they agree to the solve's precision, and the turn is the one closest to the
    start (no other rotation of the minimum is closer to it)."""
    import shapeopt_hydrogel.beads as beads_module

    base = place_beads(n, radius, seed=0)
    real_rng = np.random.default_rng

    class PerturbedStart:
        def __init__(self, seed):
            self._rng = real_rng(seed)

        def normal(self, size):
            x = self._rng.normal(size=size)
            return x * (1.0 + 1e-15 * real_rng(99).normal(size=size))

        def __getattr__(self, name):  # the rest of the generator (symbolic tracing draws points)
            return getattr(self._rng, name)

    monkeypatch.setattr(beads_module.np.random, "default_rng", PerturbedStart)
    perturbed = place_beads(n, radius, seed=0)
    monkeypatch.undo()
    # without the turn: 0.29 for 20 beads; 40 beads with their shell rows held by projection
    # instead of the penalty: 0.24 (another local minimum)
    assert np.abs(perturbed - base).max() < 1e-10
    start = real_rng(0).normal(size=(n, 3))
    start *= (1.0 + radius) / np.linalg.norm(start, axis=1, keepdims=True)
    closest = np.sum((base - start) ** 2)
    rng = real_rng(5)
    for _ in range(20):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        angle = rng.uniform(-0.05, 0.05)
        K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
        R = np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K
        assert np.sum((base @ R.T - start) ** 2) > closest


def test_overlap_is_measured_and_bad_input_raises():
    # 10 beads of 0.9 fit on the shell of radius 1.9; 40 beads of 0.6 are jammed (overlap)
    assert bead_overlap(place_beads(10, 0.9, seed=0), 0.9) < 0
    assert bead_overlap(place_beads(40, 0.6, seed=0), 0.6) > 0
    with pytest.raises(so.ParameterError, match="n >= 1"):
        place_beads(0, 0.5)
    with pytest.raises(so.ParameterError, match="bead_radius"):
        place_beads(3, -0.5)
    assert place_beads(1, 0.5, seed=0).shape == (1, 3)
