"""Every figure function writes a PNG that shows something (small synthetic cases)."""

import numpy as np
import pytest

import shapeopt as so
from shapeopt_hydrogel.analysis import (
    contact_forces,
    contact_profile,
    element_centroids,
    fit_hertz,
    hertz_pressure,
    plot_contact_profile,
    plot_projection,
    plot_radial_profiles,
    plot_slice,
    projection_image,
    radial_profile,
    render_force_field,
    render_gel,
    slice_elements,
    strain_invariants,
)

BEAD_RADIUS = 0.5
BEADS = np.array([[0, 0, 1.5], [1.5, 0, 0], [0, -1.5, 0]])


@pytest.fixture(scope="module")
def squeezed(coarse_ball):
    """The ball pushed in near the beads: a non-uniform strain to look at."""
    X = coarse_ball.vertices.copy()
    for c in BEADS:
        d = np.linalg.norm(X - c, axis=1)
        X -= (c / np.linalg.norm(c)) * (0.15 * np.exp(-(((d - BEAD_RADIUS) / 0.3) ** 2)))[:, None]
    return coarse_ball.with_vertices(X)


def assert_png_shows_something(path):
    from matplotlib.image import imread

    assert path.is_file() and path.stat().st_size > 2000
    pixels = imread(path)
    assert pixels.ndim == 3 and pixels.shape[0] > 100 and pixels.shape[1] > 100
    assert np.ptp(pixels[..., :3]) > 0.3  # not a uniform picture
    # more than a handful of distinct colours: something was drawn
    assert len(np.unique(pixels[..., :3].reshape(-1, 3), axis=0)) > 20


def test_render_gel(tmp_path, pyvista_off_screen, squeezed):
    path = render_gel(squeezed, tmp_path / "gel.png", BEADS, BEAD_RADIUS, window_size=(300, 300))
    assert path == tmp_path / "gel.png"
    assert_png_shows_something(path)


def test_render_force_field(tmp_path, pyvista_off_screen, squeezed):
    forces = contact_forces(so.Volume(), squeezed)
    path = render_force_field(squeezed, forces, tmp_path / "force.png", BEADS, BEAD_RADIUS,
                              window_size=(300, 300))
    assert_png_shows_something(path)
    with pytest.raises(so.ParameterError, match="shape of the vertices"):
        render_force_field(squeezed, forces[:3], tmp_path / "bad.png")


def test_plot_projection(tmp_path, squeezed):
    img = projection_image(squeezed, axis="z", resolution=32)
    path = plot_projection(img, tmp_path / "sub" / "projection.png", beads=BEADS, bead_radius=BEAD_RADIUS)
    assert_png_shows_something(path)
    plain = plot_projection(img.image, tmp_path / "plain.png", extent=img.extent)
    assert_png_shows_something(plain)
    with pytest.raises(so.ParameterError, match="extent"):
        plot_projection(img.image, tmp_path / "no_extent.png")


def test_plot_slice(tmp_path, coarse_ball, squeezed):
    I1 = strain_invariants(coarse_ball, squeezed).I1
    path = plot_slice(slice_elements(squeezed, I1, axis="z", offset=0.0), tmp_path / "slice.png")
    assert_png_shows_something(path)
    with pytest.raises(so.ParameterError, match="does not cut"):
        plot_slice(slice_elements(squeezed, I1, axis="z", offset=3.0), tmp_path / "empty.png")


def test_plot_radial_profiles(tmp_path, coarse_ball, squeezed):
    inv = strain_invariants(coarse_ball, squeezed)
    X, w = element_centroids(squeezed), squeezed.measures()
    profiles = {
        "squeezed": {"I1": radial_profile(inv.I1, X, weights=w, bins=6),
                     "I3": radial_profile(inv.I3, X, weights=w, bins=6)},
    }
    assert_png_shows_something(plot_radial_profiles(profiles, tmp_path / "radial.png"))
    single = plot_radial_profiles({"I1": radial_profile(inv.I1, X, bins=6)}, tmp_path / "single.png")
    assert_png_shows_something(single)


def test_plot_contact_profile(tmp_path, coarse_ball):
    b = coarse_ball.boundary(0)
    angle = np.arccos(np.clip(-coarse_ball.vertices[:, 2] / np.linalg.norm(coarse_ball.vertices, axis=1), -1, 1))
    pressure = np.zeros(coarse_ball.nv)
    pressure[b] = hertz_pressure(angle[b], 2.0, 0.8)
    prof = contact_profile(coarse_ball, pressure, [[0, 0, 0]], 1.0, bins=10, max_arc=1.4, center=[0, 0, -5])
    fit = fit_hertz(prof.samples_d, prof.samples_p)
    assert_png_shows_something(plot_contact_profile(prof, tmp_path / "contact.png", fit))
    assert_png_shows_something(plot_contact_profile((prof.d, prof.mean), tmp_path / "pairs.png"))


def test_figures_need_png_paths(tmp_path):
    with pytest.raises(so.ParameterError, match="PNG"):
        plot_contact_profile(([0, 0.1, 0.2], [1, 1, 0]), tmp_path / "profile.jpg")
