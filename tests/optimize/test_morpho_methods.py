"""Morpho's methods at Morpho's settings on the paper's free-swelling problem: relax follows
the plain update exactly, conjugate gradients converge (they once stalled on the paper's
mesh), and the fast volume kernels give the same numbers as before."""

import warnings
from pathlib import Path

import numpy as np
import pytest

import shapeopt as so
from shapeopt.mesh import measure
from shapeopt.mesh.mesh import gather_coordinates_T
from shapeopt_hydrogel import Hydrogel, swelling_ratio

PAPER = dict(a=0.0, b=1.0, c=0.499, d=-1.0, phiref=0.0359465, phi0=0.6)
PAPER_MESH = Path(__file__).resolve().parents[2] / "examples" / "data" / "sphereweighted.mesh"


def free_swelling(ref, stepsize=0.1, steplimit=0.1):
    mesh = ref.copy()
    prob = so.OptimizationProblem(mesh)
    prob.add_energy(Hydrogel(ref, **PAPER))
    opt = so.ShapeOptimizer(prob, mesh)
    opt.quiet = True
    opt.etol = opt.gtol = 0.0
    opt.stepsize, opt.steplimit = stepsize, steplimit
    return mesh, opt


def volume_error(ref, x):
    target = swelling_ratio(PAPER["phi0"]) * ref.measures(3).sum()
    return abs(ref.with_vertices(x.reshape(-1, 3)).measures(3).sum() / target - 1.0)


def test_relax_is_the_plain_update_step_for_step():
    ref = so.meshgen.ball(h=0.4)
    gel = Hydrogel(ref, **PAPER)
    mesh, opt = free_swelling(ref)
    x = ref.vertices.copy()
    for _ in range(30):
        x = x - 0.1 * gel.gradient(ref.with_vertices(x))
    result = opt.relax(30)
    assert result.iterations == 30
    np.testing.assert_allclose(mesh.vertices, x, rtol=0, atol=1e-14)


def test_conjugate_gradient_at_morphos_settings_reaches_the_exact_swelling():
    ref = so.meshgen.ball(h=0.4)
    mesh, opt = free_swelling(ref)
    errors = []

    def callback(state):
        errors.append(volume_error(ref, state.x))
        return len(errors) > 20 and max(errors[-20:]) < 1e-7

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", so.ShapeOptWarning)
        result = opt.conjugate_gradient(1500, callback=callback)
    errors = np.array(errors)
    assert result.criterion == "callback"
    above = np.flatnonzero(errors >= 1e-6)
    settled = above[-1] + 1 if above.size else 0
    assert settled < 800  # about 400 iterations; the error stays below 1e-6 from there on
    assert volume_error(ref, mesh.vertices.ravel()) < 1e-7


def test_conjugate_gradient_keeps_moving_on_the_papers_mesh():
    """The paper's mesh has slivers that a long step inverts, so line minimizations end at a
    wall.  A Hager-Zhang beta taken after such a step blew the direction up by orders of
    magnitude and every later step was ~1e-15: the run stalled at 75% volume error."""
    ref = so.read(str(PAPER_MESH))
    mesh, opt = free_swelling(ref)
    previous = mesh.vertices.copy()
    moves = []
    errors = [volume_error(ref, previous.ravel())]

    def callback(state):
        nonlocal previous
        X = state.x.reshape(-1, 3)
        moves.append(float(np.abs(X - previous).max()))
        errors.append(volume_error(ref, state.x))
        previous = X.copy()

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", so.ShapeOptWarning)
        result = opt.conjugate_gradient(150, callback=callback)
    assert result.iterations == 150
    assert np.median(moves) > 1e-5  # the stalled run: 1.7e-11
    # the volume error (0.83 at the start) falls in every 50 iterations: the stalled run sat
    # at 0.75; the path is chaotic (slivers meet walls), 0.64-0.73 after 150 on two processors
    assert all(errors[k + 50] < errors[k] - 0.01 for k in (0, 50, 100)), errors[::50]
    assert errors[-1] < 0.75
    assert not np.any(mesh.inverted(ref))


def test_conjugate_gradient_sigma_is_validated():
    m = so.meshgen.ball(h=0.5)
    _, opt = free_swelling(m)
    with pytest.raises(so.ShapeOptError, match="sigma"):
        opt.conjugate_gradient(1, sigma=1.0)


def jittered_cube(seed=0, scale=0.05):
    mesh = so.Mesh(*_cube_grid(4))
    rng = np.random.default_rng(seed)
    return mesh.with_vertices(mesh.vertices + scale * rng.standard_normal(mesh.vertices.shape))


def _cube_grid(n):
    g = np.arange(n + 1) / n
    V = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)
    vid = lambda i, j, k: (i * (n + 1) + j) * (n + 1) + k  # noqa: E731
    i, j, k = (a.ravel() for a in np.meshgrid(np.arange(n), np.arange(n), np.arange(n), indexing="ij"))
    corners = np.stack([vid(i + (c & 1), j + ((c >> 1) & 1), k + ((c >> 2) & 1)) for c in range(8)], axis=1)
    tets = np.array([[0, 1, 3, 7], [0, 1, 5, 7], [0, 2, 3, 7], [0, 2, 6, 7], [0, 4, 5, 7], [0, 4, 6, 7]])
    return V, corners[:, tets].reshape(-1, 4)


def test_coordinate_major_gather_is_the_transposed_gather():
    m = jittered_cube()
    XT = gather_coordinates_T(m.vertices, m.cells_T(3))
    np.testing.assert_array_equal(XT, m.vertices[m.cells(3)].transpose(2, 1, 0))
    np.testing.assert_array_equal(m.element_coordinates_T(3), XT)


def test_fast_volume_kernels_match_the_general_ones_with_inverted_elements():
    m = jittered_cube(scale=0.15)
    X, XT = m.element_coordinates(3), m.element_coordinates_T(3)
    signed = measure.signed_measure(X)
    assert (signed < 0).any() and (signed > 0).any()
    np.testing.assert_allclose(measure.signed_tet_volume_T(XT), signed, rtol=1e-12, atol=1e-16)
    np.testing.assert_allclose(m.signed_measures(3), signed, rtol=1e-12, atol=1e-16)
    np.testing.assert_allclose(m.measures(3), np.abs(signed), rtol=1e-12, atol=1e-16)
    value, gradient = measure.measure_gradient(X)
    valueT, gradientT = measure.measure_gradient_T(XT)
    np.testing.assert_allclose(valueT, value, rtol=1e-12, atol=1e-16)
    np.testing.assert_allclose(gradientT.transpose(2, 1, 0), gradient, rtol=1e-12, atol=1e-16)
    s, gs = measure.signed_measure_gradient(X)
    sT, gsT = measure.signed_tet_volume_gradient_T(XT)
    np.testing.assert_allclose(sT, s, rtol=1e-12, atol=1e-16)
    np.testing.assert_allclose(gsT.transpose(2, 1, 0), gs, rtol=1e-12, atol=1e-16)


def test_volume_total_and_gradient_are_exact_and_pass_check_gradient():
    m = jittered_cube()
    vol = so.Volume()
    assert vol.total(m) == pytest.approx(np.abs(measure.signed_measure(m.element_coordinates(3))).sum(), rel=1e-13)
    value, gradient = vol.value_and_gradient(m)
    assert value == pytest.approx(vol.total(m), rel=1e-14)
    assert gradient.shape == m.vertices.shape
    assert so.check_gradient(vol, m) < 1e-6
    # a translation changes no volume: the gradient sums to zero
    np.testing.assert_allclose(gradient.sum(axis=0), 0.0, atol=1e-14)
