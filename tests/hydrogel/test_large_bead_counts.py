"""Bead counts the all-pairs Thomson problem cannot hold: memory estimated before anything is
allocated, a cut-off repulsion on KD-tree pairs above a threshold, and overlapping beads
named in a warning."""

import warnings

import numpy as np
import pytest

import shapeopt as so
from shapeopt.errors import InsufficientMemoryError
from shapeopt.resources import available_memory, format_bytes, require_memory
from shapeopt_hydrogel import PairwisePotential, place_beads
from shapeopt_hydrogel import beads as beads_module
from shapeopt_hydrogel.beads import closest_distance, overlapping_pairs, warn_if_overlapping
from shapeopt_hydrogel.potentials.pairwise import _upper_pairs


def test_require_memory_refuses_with_the_estimate_and_the_advice():
    require_memory(1e3, "a small thing", "nothing", available=10**6)
    with pytest.raises(InsufficientMemoryError, match=r"a big thing needs about 2.5 GB of memory, this machine "
                                                      r"has 1 GB available: use less") as err:
        require_memory(2.5e9, "a big thing", "use less", available=10**9)
    assert isinstance(err.value, MemoryError) and isinstance(err.value, so.ShapeOptError)
    assert available_memory() is None or available_memory() > 0
    assert format_bytes(999) == "999 B" and format_bytes(1.5e12) == "1.5 TB"


@pytest.mark.parametrize("n", [1, 2, 3, 7, 40])
def test_upper_pairs_are_numpys_upper_triangle_in_linear_memory(n):
    i, j = _upper_pairs(n)
    I, J = np.triu_indices(n, k=1)
    assert np.array_equal(i, I) and np.array_equal(j, J)


def test_all_pairs_of_a_million_points_are_refused_before_allocating():
    points = so.Mesh(np.random.default_rng(0).normal(size=(1_000_000, 3)))
    with pytest.raises(InsufficientMemoryError, match=r"all pairs of 1,000,000 vertices needs about 75 TB.*"
                                                      r"give a cutoff"):
        PairwisePotential("1/r").total(points)


def test_a_million_beads_are_refused_with_the_estimate():
    with pytest.raises(InsufficientMemoryError, match=r"placing 1,000,000 beads \(cut-off pairs\) needs about "
                                                      r"[0-9.]+ GB.*cover the shell [0-9.e+]+ times over"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", so.ShapeOptWarning)
            place_beads(1_000_000, 0.35, seed=0)
    with pytest.raises(InsufficientMemoryError, match=r"all pairs.*or the cut-off repulsion.*\(method='cutoff'\)"):
        place_beads(1_000_000, 0.35, seed=0, method="thomson")


def test_the_cli_refuses_a_million_beads_with_exit_2(capsys):
    from shapeopt_hydrogel.cli import main

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", so.ShapeOptWarning)
        assert main(["confine", "--beads", "1000000", "--quiet", "--out", "unused-out"]) == 2
    err = capsys.readouterr().err
    assert "placing 1,000,000 beads" in err and "needs about" in err and "Traceback" not in err


def test_above_the_threshold_the_repulsion_is_cut_off_and_says_so(monkeypatch):
    monkeypatch.setattr(beads_module, "THOMSON_ALL_PAIRS_MAX", 100)
    with pytest.warns(so.ShapeOptWarning, match=r"placing 150 beads: .* cut off at 3 mean spacings .* KD-tree"):
        c = place_beads(150, 0.05, seed=4)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the same problem, asked for: no warning
        again = place_beads(150, 0.05, seed=4, method="cutoff")
    np.testing.assert_array_equal(c, again)
    np.testing.assert_allclose(np.linalg.norm(c, axis=1), 1.05, rtol=1e-8)
    spacing = np.sqrt(4 * np.pi * 1.05**2 / 150)
    # evenly spread: the closest pair is nearly the mean spacing (0.96 of it measured at 1,000
    # beads; a random start's closest pair is a small fraction of it)
    assert closest_distance(c) > 0.9 * spacing
    start = np.random.default_rng(4).normal(size=(150, 3))
    assert closest_distance(start / np.linalg.norm(start, axis=1, keepdims=True)) < 0.5 * spacing


def test_bad_method_is_refused():
    with pytest.raises(so.errors.ParameterError, match="method must be"):
        place_beads(10, 0.1, method="spiral")


def test_overlapping_beads_are_named_deepest_first():
    centers = np.array([[0.0, 0.0, 0.0], [0.2, 0.0, 0.0], [1.5, 0.0, 0.0], [2.3, 0.0, 0.0], [9.0, 0.0, 0.0]])
    found = overlapping_pairs(centers, 0.5)
    np.testing.assert_allclose(found, [[0, 1, 0.8], [2, 3, 0.2]])
    with pytest.warns(so.ShapeOptWarning, match=r"beads 0 and 1 overlap by 0.8 \(centres 0.2 apart, 2 R_b = 1\); "
                                                r"1 more pair\(s\) overlap"):
        warn_if_overlapping(centers, 0.5)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warn_if_overlapping(centers[[0, 2, 4]], 0.5)  # none overlap: silent
    assert overlapping_pairs(centers[:1], 0.5).shape == (0, 3)


def test_a_scene_with_two_beads_close_together_warns():
    from shapeopt_hydrogel.scene import build_case, parse_scene

    scene = """
name = "close"
[gel]
radius = 1.0
mesh_size = 0.6
surface_mesh_size = 0.6
swelling_ratio = 2.0
[beads]
radius = 0.3
centers = [[1.4, 0.0, 0.0], [1.4, 0.2, 0.0]]
[output]
write = ["summary"]
"""
    with pytest.warns(so.ShapeOptWarning, match=r"beads 0 and 1 overlap by 0.4 \(centres 0.2 apart"):
        build_case(parse_scene(scene))
