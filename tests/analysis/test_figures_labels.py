"""Every figure says what it shows: titles, units, scale; the forces drawn as a pressure
that does not depend on the mesh; the strain slice drawn as a smooth, continuous field."""

import numpy as np
import pytest

import shapeopt as so
from shapeopt_hydrogel.analysis import (
    contact_forces,
    contact_pressure,
    projection_image,
    slice_elements,
    strain_invariants,
    vertex_areas,
)
from shapeopt_hydrogel.analysis import figures
from shapeopt_hydrogel.analysis.strain import slice_corner_average, slice_values, vertex_average

BEAD_RADIUS = 0.5
BEADS = np.array([[0, 0, 1.5], [1.5, 0, 0], [0, -1.5, 0]])


def scene_texts(plotter):
    """Every text a pyvista scene draws: text actors, corner annotations, scalar-bar titles."""
    from vtkmodules.vtkRenderingAnnotation import vtkCornerAnnotation, vtkScalarBarActor
    from vtkmodules.vtkRenderingCore import vtkTextActor

    texts = []
    for actor in plotter.renderer.actors.values():
        if isinstance(actor, vtkCornerAnnotation):
            texts += [actor.GetText(i) for i in range(8) if actor.GetText(i)]
        elif isinstance(actor, vtkTextActor):
            texts.append(actor.GetInput())
    texts += [bar.GetTitle() for bar in plotter.scalar_bars.values() if isinstance(bar, vtkScalarBarActor)]
    return texts


def colorbar_label(fig):
    """The label of a figure's colour bar (its own Axes, the last one added)."""
    return fig.axes[-1].get_ylabel()


def test_render_has_title_and_scale_bar(pyvista_off_screen, coarse_ball, tmp_path):
    title = r"confined gel and its beads: $N_b$ = 3 tethered beads ($K$ = 1), $R_b$ = 0.5, c = 40.2 $\pm$ 3.1 %"
    plotter, shown = figures.gel_scene(coarse_ball, BEADS, BEAD_RADIUS, title=title, window_size=(400, 400))
    texts = scene_texts(plotter)
    plotter.close()
    drawn = " ".join(texts)
    assert "N_b = 3 tethered beads" in drawn.replace("\n", " ") and "± 3.1" in drawn
    assert shown["title"] in texts
    # the scale bar's length, in the length unit, and what the unit is
    assert any(t.endswith(f" {figures.LENGTH_UNIT}") and t.split()[0].replace(".", "").isdigit() for t in texts)
    assert figures.LENGTH_NOTE in texts
    # a nice length: 1, 2 or 5 times a power of ten
    assert figures._nice_length(0.73) == 0.5 and figures._nice_length(3.0) == 2.0 and figures._nice_length(1.0) == 1.0
    # without a title the render still says what it shows
    plotter, shown = figures.gel_scene(coarse_ball, BEADS, BEAD_RADIUS, window_size=(300, 300))
    plotter.close()
    assert shown["title"] == "swollen gel and its 3 beads, R_b = 0.5"


def test_scale_bar_measures_the_scene(pyvista_off_screen, coarse_ball, tmp_path):
    """The bar's pixels per unit are the parallel camera's: a ball of diameter 2 spans
    2 * per_unit pixels in the written picture."""
    from matplotlib.image import imread

    path = figures.render_gel(coarse_ball, tmp_path / "ball.png", window_size=(400, 400), view="xy")
    pixels = imread(path)[..., :3]
    gel = np.abs(pixels - np.array([0x6F, 0xA8, 0xDC]) / 255).sum(axis=2) < 0.6  # roughly the gel's blue
    columns = np.flatnonzero(gel[150:250].any(axis=0))
    plotter, _ = figures.gel_scene(coarse_ball, window_size=(400, 400), view="xy")
    per_unit = 400 / (2 * plotter.camera.parallel_scale)
    plotter.close()
    assert abs((columns.max() - columns.min() + 1) - 2.0 * per_unit) < 0.06 * 2.0 * per_unit


def test_force_field_shows_the_pressure_with_its_unit(pyvista_off_screen, coarse_ball):
    forces = contact_forces(so.Volume(), coarse_ball)
    plotter, shown = figures.force_field_scene(coarse_ball, forces, BEADS, BEAD_RADIUS, window_size=(300, 300),
                                               title="contact pressure, $N_b$ = 3 fixed beads")
    texts = scene_texts(plotter)
    plotter.close()
    assert shown["colorbar"] in texts
    assert " ".join(shown["colorbar"].split()) == figures.PRESSURE_LABEL
    assert "k_B T / nu_s" in figures.PRESSURE_LABEL
    assert "contact pressure, N_b = 3 fixed beads" in texts
    np.testing.assert_allclose(shown["values"], contact_pressure(forces, coarse_ball).magnitude)
    # values of one's own must say what they are
    with pytest.raises(so.ParameterError, match="label="):
        figures.force_field_scene(coarse_ball, forces, values=np.ones(coarse_ball.nv))


def face_interior(mesh):
    """Boundary vertices of a box mesh strictly inside one face (not on its edges)."""
    X = mesh.vertices
    on_side = (np.abs(X) < 1e-12) | (np.abs(X - 1.0) < 1e-12)
    b = np.zeros(mesh.nv, dtype=bool)
    b[np.unique(mesh.oriented_boundary())] = True
    return b & (on_side.sum(axis=1) == 1)


@pytest.mark.parametrize("n", [3, 6])
def test_traction_of_a_uniform_pressure_is_mesh_independent(n):
    """A uniform pressure p on a box: its per-vertex forces (p times the gradient of the
    volume) divided by the vertex's share of the boundary area are p on any mesh, where the
    forces themselves shrink with the mesh."""
    p = 2.5
    mesh = so.meshgen.box([0.0, 0.0, 0.0], [1.0, 1.0, 1.0], 1.0 / n)
    forces = p * np.asarray(so.Volume().gradient(mesh))
    inside = face_interior(mesh)
    assert inside.sum() >= 4
    pressure = contact_pressure(forces, mesh)
    np.testing.assert_allclose(pressure.magnitude[inside], p, rtol=1e-12)
    np.testing.assert_allclose(pressure.normal[inside], p, rtol=1e-12)
    # the force itself is p times the vertex's area: a quarter as large on a mesh twice as fine
    np.testing.assert_allclose(np.linalg.norm(forces[inside], axis=1), p * vertex_areas(mesh)[inside], rtol=1e-12)
    area = vertex_areas(mesh)[inside]
    assert np.all(area < 1.0 / n**2 + 1e-12)


def test_traction_on_a_curved_surface_holds_on_two_meshes():
    """On a ball the pressure from p times the volume's gradient is p up to the faceting (the
    cosine of the facets' angles, second order in the edge length: 4 % at edges of half the
    radius), on two surface meshes, while the mean force per boundary vertex shrinks with the
    mesh's area per vertex."""
    p = 1.7
    means, errors = [], []
    for h in (0.5, 0.25):
        mesh = so.meshgen.ball(1.0, h=h, surface_h=h)
        forces = p * np.asarray(so.Volume().gradient(mesh))
        b = vertex_areas(mesh) > 0
        pressure = contact_pressure(forces, mesh).magnitude[b]
        assert np.ptp(pressure) < 0.01 * p  # uniform over the surface
        errors.append(abs(np.median(pressure) / p - 1))
        means.append(np.linalg.norm(forces[b], axis=1).mean())
    assert errors[0] < 0.05 and errors[1] < errors[0] / 3
    assert means[0] / means[1] > 3.0  # the forces are mesh-dependent, the pressure is not


def test_projection_axes_and_colour_bar_have_units(coarse_ball):
    img = projection_image(coarse_ball, axis="z", resolution=24)
    fig = figures.projection_figure(img, beads=BEADS, bead_radius=BEAD_RADIUS, title="simulated image, case")
    ax = fig.axes[0]
    assert ax.get_xlabel() == "x (L)" and ax.get_ylabel() == "y (L)"
    assert ax.get_title() == "simulated image, case"
    assert colorbar_label(fig) == "gel thickness along z (L)"
    assert any(t.get_text() == figures.LENGTH_NOTE for t in fig.texts)
    side = figures.projection_figure(projection_image(coarse_ball, axis="x", resolution=24))
    assert side.axes[0].get_xlabel() == "y (L)" and colorbar_label(side) == "gel thickness along x (L)"


def squeeze(mesh):
    X = mesh.vertices.copy()
    for c in BEADS:
        d = np.linalg.norm(X - c, axis=1)
        X -= (c / np.linalg.norm(c)) * (0.15 * np.exp(-(((d - BEAD_RADIUS) / 0.3) ** 2)))[:, None]
    return mesh.with_vertices(X)


def test_smoothed_strain_of_a_uniform_deformation_is_the_raw_field(coarse_ball):
    stretched = coarse_ball.with_vertices(coarse_ball.vertices @ np.diag([1.3, 0.9, 1.1]) + [0.2, 0.0, 0.0])
    I1 = strain_invariants(coarse_ball, stretched).I1
    np.testing.assert_allclose(I1, 1.3**2 + 0.9**2 + 1.1**2, rtol=1e-12)
    np.testing.assert_allclose(vertex_average(stretched, I1), I1[0], rtol=1e-12)
    s = slice_elements(stretched, I1, axis="z", offset=0.05)
    np.testing.assert_allclose(slice_values(stretched, s, vertex_average(stretched, I1)), I1[0], rtol=1e-12)
    np.testing.assert_allclose(slice_corner_average(s), I1[0], rtol=1e-12)
    fig = figures.slice_figure(s, mesh=stretched, element_values=I1)
    np.testing.assert_allclose(fig.shown_values, I1[0], rtol=1e-12)


def test_smoothed_strain_is_continuous_and_linear(coarse_ball):
    squeezed = squeeze(coarse_ball)
    I1 = strain_invariants(coarse_ball, squeezed).I1
    s = slice_elements(squeezed, I1, axis="z", offset=0.05)
    # a linear field of the vertices is reproduced exactly at every corner
    linear = squeezed.vertices @ [0.3, -1.0, 2.0] + 4.0
    corners = slice_values(squeezed, s, linear)
    np.testing.assert_allclose(corners, s.points @ [0.3, -1.0, 2.0] + 4.0, atol=1e-12)
    # the smoothed strain has one value at each point of the slice, whatever triangle it is
    # reached from: continuous
    for values in (slice_values(squeezed, s, vertex_average(squeezed, I1)), slice_corner_average(s)):
        key = np.round(s.coords.reshape(-1, 2), 8)
        _, point = np.unique(key, axis=0, return_inverse=True)
        flat = values.ravel()
        spread = np.zeros(point.max() + 1)
        np.maximum.at(spread, point.ravel(), flat)
        low = np.full(point.max() + 1, np.inf)
        np.minimum.at(low, point.ravel(), flat)
        assert np.max(spread - low) < 1e-9
        # and smoother than the raw field: a smaller jump across shared corners' triangles
        assert values.std() < s.values.std()


def test_slice_colour_bar_says_what_is_shown(coarse_ball):
    squeezed = squeeze(coarse_ball)
    I1 = strain_invariants(coarse_ball, squeezed).I1
    s = slice_elements(squeezed, I1, axis="z", offset=0.0)
    volume = figures.slice_figure(s, mesh=squeezed, element_values=I1, title="tr CG on z = 0")
    assert "volume-weighted vertex means" in colorbar_label(volume)
    assert colorbar_label(volume).startswith(r"$\mathrm{tr}\,\mathbf{CG}$")
    assert volume.axes[0].get_title() == "tr CG on z = 0" and volume.axes[0].get_xlabel() == "x (L)"
    assert "at the slice's nodes" in colorbar_label(figures.slice_figure(s))
    raw = figures.slice_figure(s, smooth=False)
    assert "per element" in colorbar_label(raw)
    np.testing.assert_array_equal(raw.shown_values, s.values)
    with pytest.raises(so.ParameterError, match="give both"):
        figures.slice_figure(s, mesh=squeezed)


def test_case_label_says_fixed_or_tethered():
    from shapeopt_hydrogel.study import ConfinementParameters
    from shapeopt_hydrogel.study.protocol import case_label

    fixed = case_label(ConfinementParameters(beads=6, bead_radius=0.7))
    tethered = case_label(ConfinementParameters(beads=6, bead_radius=0.7, bead_stiffness=2.0))
    assert fixed == "$N_b$ = 6 fixed beads, $R_b$ = 0.7, $r_{sw}$ = 3"
    assert tethered == "$N_b$ = 6 tethered beads ($K$ = 2), $R_b$ = 0.7, $r_{sw}$ = 3"
    assert figures._plain(tethered) == "N_b = 6 tethered beads (K = 2), R_b = 0.7, r_sw = 3"
