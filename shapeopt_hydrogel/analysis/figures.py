"""The study's figures as PNG files (cf. the paper's Figs. 1B–C, 3D–I, 4A–D).

Each function draws one figure, writes it to ``path`` and returns the path.  Plots use
matplotlib's object API on an Agg canvas (no pyplot state, no display needed); 3D renders
use pyvista off-screen.  Both are imported inside the functions, so importing this module
is cheap.

Every figure says what it shows: a title, lengths in :data:`LENGTH_UNIT` (the unit the
gel's reference radius is given in: axes with ticks on the 3D renders, labelled axes on the
plots), colour bars with the quantity and its unit.  The boundary forces are drawn as a
pressure (force per boundary area), which does not depend on the mesh, and the strain slice
as a smooth field, with its colour bar saying how it was smoothed.  The ``*_scene`` and
``*_figure`` functions build a figure without writing it, for a caller or a test to inspect.
"""

import re
from pathlib import Path

import numpy as np

from shapeopt.errors import ParameterError

from .contact import ContactProfile, boundary_facets
from .imaging import ProjectionImage, bead_disks

__all__ = [
    "render_gel", "plot_projection", "plot_slice", "plot_radial_profiles",
    "render_force_field", "plot_contact_profile", "gel_scene", "force_field_scene", "projection_figure",
    "slice_figure", "LENGTH_UNIT", "LENGTH_NOTE", "PRESSURE_UNIT", "PRESSURE_LABEL",
]

#: the length unit of every figure: the unit the gel's reference radius is given in
LENGTH_UNIT = "L"
#: the note on every figure with lengths, saying what the unit is
LENGTH_NOTE = "lengths in L, the unit of the gel's reference radius"
#: the unit of a contact pressure: energy density, k_B T per solvent-molecule volume nu_s
PRESSURE_UNIT = "k_B T / nu_s"
#: the colour-bar title of the contact pressure (force per boundary area)
PRESSURE_LABEL = f"contact pressure = force / area ({PRESSURE_UNIT})"

_AXIS_NAMES = "xyz"
_GEL_COLOR = "#6fa8dc"
_BEAD_COLOR = "#b0b0b0"
_QUANTITY_LABELS = {
    "I1": r"$I_1 = \mathrm{tr}\,\mathbf{CG}$",
    "I2": r"$I_2$",
    "I3": r"$I_3 = \det\,\mathbf{CG}$",
}
_NO_STRAIN = {"I1": 3.0, "I2": 3.0, "I3": 1.0}


# ---------------------------------------------------------------------------------------
# shared helpers
# ---------------------------------------------------------------------------------------
def _output_path(path):
    path = Path(path)
    if path.suffix.lower() != ".png":
        raise ParameterError(f"figures are written as PNG: give a path ending in .png, got {str(path)!r}")
    path.parent.mkdir(parents=True, exist_ok=True)
    return path


def _figure(size):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, dpi=120, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _bead_arrays(bead_centers, bead_radius):
    if bead_centers is None:
        return np.zeros((0, 3)), np.zeros(0)
    C = np.atleast_2d(np.asarray(bead_centers, dtype=float))
    if C.size == 0:
        return np.zeros((0, 3)), np.zeros(0)
    if bead_radius is None:
        raise ParameterError("bead_radius is needed to draw beads")
    R = np.broadcast_to(np.asarray(bead_radius, dtype=float), (C.shape[0],))
    return C, R


def _plotter(window_size):
    import pyvista

    pyvista.OFF_SCREEN = True
    # VTK complains on stderr when there is no X server, then renders off-screen anyway
    import importlib.util

    if importlib.util.find_spec("vtkmodules.vtkCommonCore") is not None:
        from vtkmodules.vtkCommonCore import vtkLogger

        vtkLogger.SetStderrVerbosity(vtkLogger.VERBOSITY_OFF)
    plotter = pyvista.Plotter(off_screen=True, window_size=list(window_size))
    plotter.set_background("white")
    return pyvista, plotter


def _surface(pyvista, mesh, point_values=None):
    """The boundary surface as PolyData over the boundary vertices only."""
    facets = boundary_facets(mesh)
    used, local = np.unique(facets, return_inverse=True)
    local = local.reshape(facets.shape)
    faces = np.column_stack([np.full(len(local), 3), local]).ravel()
    points = mesh.vertices[used]
    if points.shape[1] == 2:
        points = np.column_stack([points, np.zeros(len(points))])
    surface = pyvista.PolyData(points, faces)
    if point_values is not None:
        surface.point_data["values"] = np.asarray(point_values)[used]
    return surface


def _add_beads(pyvista, plotter, centers, radii, opacity):
    for c, r in zip(centers, radii):  # a few dozen beads at most
        sphere = pyvista.Sphere(radius=float(r), center=c, theta_resolution=40, phi_resolution=40)
        plotter.add_mesh(sphere, color=_BEAD_COLOR, opacity=opacity, smooth_shading=True)


def _plain(text):
    """Matplotlib mathtext (``$r_{sw}$``) as the plain text a 3D render's title can show."""
    text = text.replace(r"\pm", "\u00b1").replace(r"\,", " ")
    text = re.sub(r"\\math[a-z]+", "", text)  # \mathrm{tr} -> tr
    return re.sub(r"\\([A-Za-z]+)", r"\1", text).replace("$", "").replace("{", "").replace("}", "")


def _finish_render(plotter, path):
    plotter.screenshot(str(path))
    plotter.close()
    return path


# ---------------------------------------------------------------------------------------
# 3D renders
# ---------------------------------------------------------------------------------------
def _default_title(what, centers, radii):
    """``what`` and the beads the render shows (their number and radius), for a render
    drawn without a title of the case."""
    if len(centers) == 0:
        return what
    radius = f"{radii[0]:g}" if np.all(radii == radii[0]) else f"{radii.min():g}-{radii.max():g}"
    return f"{what} and its {len(centers)} beads, R_b = {radius}"


def _nice_length(limit):
    """The largest of 1, 2, 5 times a power of ten not above ``limit`` (> 0)."""
    power = 10.0 ** np.floor(np.log10(limit))
    return float(max(m for m in (1.0, 2.0, 5.0) if m * power <= limit * (1 + 1e-12)) * power)


def _frame(plotter, view, scale):
    """Point the camera (``view``) at the scene and, with ``scale``, draw a scale bar.

    The bar needs the camera fixed: it projects in parallel, so one length on the screen is
    one length in the scene wherever it is, ``window height / (2 parallel_scale)`` pixels
    per unit.  The bar is the longest 1, 2 or 5 times a power of ten of :data:`LENGTH_UNIT`
    that fits in a fifth of the width, drawn at the lower right with its length written
    above it, and a note at the lower left says what the unit is.  Returns the bar's caption
    (None without a bar)."""
    if scale:
        plotter.enable_parallel_projection()
    if view == "iso":
        plotter.camera_position = "iso"
    else:
        getattr(plotter, f"view_{view}")()
    plotter.reset_camera()
    plotter.camera.zoom(1.1)
    if not scale:
        return None
    from vtkmodules.vtkRenderingCore import vtkActor2D, vtkPolyDataMapper2D

    import pyvista

    width, height = plotter.window_size
    per_unit = height / (2.0 * plotter.camera.parallel_scale)
    length = _nice_length(0.2 * width / per_unit)
    right, bottom = 0.93 * width, 0.06 * height
    bar = pyvista.PolyData(np.array([[right - length * per_unit, bottom, 0.0], [right, bottom, 0.0]]),
                           lines=np.array([2, 0, 1]))
    mapper = vtkPolyDataMapper2D()
    mapper.SetInputData(bar)
    actor = vtkActor2D()
    actor.SetMapper(mapper)
    actor.GetProperty().SetColor(0.0, 0.0, 0.0)
    actor.GetProperty().SetLineWidth(max(3.0, height / 200))
    plotter.add_actor(actor, reset_camera=False, name="scale bar")
    caption = f"{length:g} {LENGTH_UNIT}"
    plotter.add_text(caption, position=(int(right - 0.5 * length * per_unit - 6 * len(caption)), int(bottom + 8)),
                     font_size=11, color="black", name="scale bar length")
    plotter.add_text(LENGTH_NOTE, position="lower_left", font_size=8, color="black", name="length unit")
    return f"scale bar {caption} ({LENGTH_NOTE})"


def _wrap(text, width=60):
    """A title broken at its commas into lines of at most about ``width`` characters (a
    render's text does not wrap itself and is cut at the window's edge)."""
    lines, line = [], ""
    for part in text.split(", "):
        candidate = f"{line}, {part}" if line else part
        if line and len(candidate) > width:
            lines.append(line + ",")
            line = part
        else:
            line = candidate
    return "\n".join(lines + [line])


def _add_title(plotter, title):
    text = _wrap(_plain(title))
    plotter.add_text(text, position="upper_edge", font_size=11, color="black")
    return text


def gel_scene(mesh, bead_centers=None, bead_radius=None, *, title=None, bead_opacity=0.35,
              window_size=(900, 900), view="iso", scale=True):
    """The scene of :func:`render_gel`, not yet written: an off-screen pyvista plotter with
    the gel's surface, its beads, a title and (``scale``) a scale bar in the length unit.

    Returned with what it says, so that a caller (or a test) can add to it or check it.

    Returns
    -------
    (pyvista.Plotter, dict)
        The plotter and ``{"title": ..., "scale": the scale bar's caption (None without)}``.
    """
    centers, radii = _bead_arrays(bead_centers, bead_radius)
    pyvista, plotter = _plotter(window_size)
    surface = _surface(pyvista, mesh)
    plotter.add_mesh(surface, color=_GEL_COLOR, show_edges=True, edge_color="#2b5d8a", line_width=0.5)
    _add_beads(pyvista, plotter, centers, radii, bead_opacity)
    shown = {"title": _add_title(plotter, title or _default_title("swollen gel", centers, radii))}
    shown["scale"] = _frame(plotter, view, scale)
    return plotter, shown


def render_gel(mesh, path, bead_centers=None, bead_radius=None, *, title=None, bead_opacity=0.35,
               window_size=(900, 900), view="iso", scale=True):
    """3D render of the gel's surface with translucent beads (cf. the paper's Fig. 1B).

    Parameters
    ----------
    mesh : shapeopt.Mesh
        The gel (tetrahedra in 3D, or a surface mesh).
    path : str or Path
        The PNG file to write.
    bead_centers : array_like (n, 3), optional
    bead_radius : float or array_like (n,), optional
    title : str, optional
        Written above the render: say what the case is (the study passes the confined gel,
        its beads, fixed or tethered, R_b, r_sw and c).  Default: the number of beads and
        their radius, all the render knows.  Matplotlib mathtext (``$N_b$``) is shown as
        plain text.
    bead_opacity : float
    window_size : (int, int)
        Image size in pixels.
    view : {'iso', 'xy', 'xz', 'yz'}
        Camera direction.
    scale : bool
        A scale bar in the length unit :data:`LENGTH_UNIT` (the camera then projects in
        parallel, so the bar holds everywhere in the picture); a render without it has no
        size.

    Returns
    -------
    Path
    """
    path = _output_path(path)
    plotter, _ = gel_scene(mesh, bead_centers, bead_radius, title=title, bead_opacity=bead_opacity,
                           window_size=window_size, view=view, scale=scale)
    return _finish_render(plotter, path)


def force_field_scene(mesh, forces, bead_centers=None, bead_radius=None, *, values=None, label=None,
                      title=None, bead_opacity=0.15, window_size=(900, 900), view="iso", cmap="inferno",
                      scale=True):
    """The scene of :func:`render_force_field`, not yet written (see :func:`gel_scene`).

    Returns
    -------
    (pyvista.Plotter, dict)
        The plotter and ``{"title", "colorbar", "scale", "values"}``: the texts shown (the
        colour bar's title broken into lines) and the per-vertex values the surface is
        coloured by.
    """
    F = np.asarray(forces, dtype=float)
    if F.shape != mesh.vertices.shape:
        raise ParameterError(f"forces must have the shape of the vertices {mesh.vertices.shape}, got {F.shape}")
    if values is None:
        from .contact import contact_pressure

        shown_values = contact_pressure(F, mesh).magnitude
        label = PRESSURE_LABEL
    else:
        shown_values = np.asarray(values, dtype=float).ravel()
        if label is None:
            raise ParameterError("render_force_field needs label= (what the values are, with their unit) "
                                 "to colour by values of your own")
    if shown_values.shape != (mesh.nv,):
        raise ParameterError(f"values must have one entry per vertex ({mesh.nv}), got {shown_values.size}")
    centers, radii = _bead_arrays(bead_centers, bead_radius)
    pyvista, plotter = _plotter(window_size)
    surface = _surface(pyvista, mesh, shown_values)
    # the colour bar's title on lines of its own (a render's text is cut at the window's edge)
    bar_title = _plain(label).replace(" = ", "\n= ", 1).replace(" (", "\n(", 1)
    plotter.add_mesh(surface, scalars="values", cmap=cmap, smooth_shading=True,
                     scalar_bar_args={"title": bar_title, "color": "black", "vertical": True,
                                      "position_x": 0.8, "position_y": 0.18, "height": 0.65,
                                      "title_font_size": 14, "label_font_size": 14})
    _add_beads(pyvista, plotter, centers, radii, bead_opacity)
    shown = {"title": _add_title(plotter, title or _default_title("contact pressure on the gel", centers, radii)),
             "colorbar": bar_title, "values": shown_values}
    shown["scale"] = _frame(plotter, view, scale)
    return plotter, shown


def render_force_field(mesh, forces, path, bead_centers=None, bead_radius=None, *,
                       values=None, label=None, title=None, bead_opacity=0.15,
                       window_size=(900, 900), view="iso", cmap="inferno", scale=True):
    """The contact traction on the gel's surface, from its boundary forces (cf. the paper's
    Fig. 4A–C).

    A per-vertex force is the push on the boundary area the vertex represents, so it
    shrinks with the mesh: halve the edge length and every force is about four times
    smaller.  The surface is coloured by the force per area instead, the contact pressure
    ``|f| / A`` (:func:`~shapeopt_hydrogel.analysis.contact_pressure`: ``A`` a third of the
    area of the boundary triangles around the vertex), which a finer mesh resolves but does
    not change; its unit is :data:`PRESSURE_UNIT`.

    Parameters
    ----------
    mesh : shapeopt.Mesh
    forces : array_like (nv, dim)
        Per-vertex forces (e.g. :func:`~shapeopt_hydrogel.analysis.contact_forces`).
    path : str or Path
    bead_centers, bead_radius : optional
        Beads drawn as faint translucent spheres.
    values : array_like (nv,), optional
        Colour by these per-vertex values instead of the pressure; ``label`` must then say
        what they are, with their unit.
    label : str, optional
        The colour-bar title of ``values``.  Without ``values`` the colour bar is always
        :data:`PRESSURE_LABEL` (what the surface then shows), whatever ``label`` says.
    title : str, optional
        Written above the render (mathtext such as ``$N_b$`` is shown as plain text).
    scale : bool
        A scale bar in the length unit, as in :func:`render_gel`.

    Returns
    -------
    Path
    """
    path = _output_path(path)
    plotter, _ = force_field_scene(mesh, forces, bead_centers, bead_radius, values=values,
                                   label=label if values is not None else None, title=title,
                                   bead_opacity=bead_opacity, window_size=window_size, view=view, cmap=cmap,
                                   scale=scale)
    return _finish_render(plotter, path)


# ---------------------------------------------------------------------------------------
# 2D plots
# ---------------------------------------------------------------------------------------
def projection_figure(image, *, extent=None, beads=None, bead_radius=None, axis=None, title=None, cmap="Blues"):
    """The figure of :func:`plot_projection`, not yet written: a matplotlib Figure (Agg)
    whose one image Axes and colour bar a caller can inspect or add to."""
    from matplotlib.collections import PatchCollection
    from matplotlib.patches import Circle

    from .profiles import axis_index

    if isinstance(image, ProjectionImage):
        data = image.thickness
        extent = image.extent if extent is None else extent
        axis = image.axis if axis is None else axis
    else:
        data = np.asarray(image, dtype=float)
        if extent is None:
            raise ParameterError("plot_projection needs extent for a plain image array")
    k = axis_index("z" if axis is None else axis)
    a, b = (i for i in range(3) if i != k)
    if isinstance(image, ProjectionImage):
        bar_label = f"gel thickness along {_AXIS_NAMES[k]} ({LENGTH_UNIT})"
    else:
        bar_label = "projected gel (the array's own unit)"
    fig = _figure((6.0, 5.0))
    ax = fig.add_subplot()
    import matplotlib

    # no gel along the line of sight (masked): the background shows
    colours = matplotlib.colormaps[cmap].with_extremes(bad=(1.0, 1.0, 1.0, 0.0))
    shown = ax.imshow(np.ma.masked_less_equal(data, 0.0), origin="lower", extent=extent, cmap=colours,
                      interpolation="nearest", vmin=0.0)
    if beads is not None:
        centers, radii = _bead_arrays(beads, bead_radius)
        xy, radii, depth = bead_disks(centers, radii, axis=k)
        order = np.argsort(depth)  # far beads first, near ones drawn over them
        disks = [Circle(xy[i], radii[i]) for i in order]
        ax.add_collection(PatchCollection(disks, facecolor="none", edgecolor=(0.35, 0.35, 0.35, 0.8),
                                          linewidth=0.9))
        left, right, bottom, top = extent
        lo = np.minimum([left, bottom], (xy - radii[:, None]).min(axis=0))
        hi = np.maximum([right, top], (xy + radii[:, None]).max(axis=0))
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.set_xlabel(f"{_AXIS_NAMES[a]} ({LENGTH_UNIT})")
    ax.set_ylabel(f"{_AXIS_NAMES[b]} ({LENGTH_UNIT})")
    ax.set_title(title or f"simulated image (view along {_AXIS_NAMES[k]})", wrap=True)
    fig.colorbar(shown, ax=ax, label=bar_label, shrink=0.85)
    fig.text(0.01, 0.005, LENGTH_NOTE, fontsize="x-small", color="0.3")
    return fig


def plot_projection(image, path, *, extent=None, beads=None, bead_radius=None, axis=None,
                    title=None, cmap="Blues"):
    """The simulated camera image (cf. the paper's Fig. 1C).

    Parameters
    ----------
    image : ProjectionImage or array_like (rows, cols)
        From :func:`~shapeopt_hydrogel.analysis.projection_image` (drawn as the gel's
        thickness along the line of sight, in :data:`LENGTH_UNIT`); a plain array needs
        ``extent`` and is drawn as it is.
    path : str or Path
    extent : (left, right, bottom, top), optional
        Taken from a ProjectionImage by default.
    beads : array_like (n, 3), optional
        Bead centres, drawn as circle outlines (the gel stays visible beneath them); needs
        ``bead_radius``.
    axis : str, optional
        The viewing axis (taken from a ProjectionImage by default, else 'z').
    title : str, optional

    Returns
    -------
    Path
    """
    path = _output_path(path)
    projection_figure(image, extent=extent, beads=beads, bead_radius=bead_radius, axis=axis, title=title,
                      cmap=cmap).savefig(path)
    return path


def _slice_corners(mesh_slice, mesh, element_values, smooth):
    """``(corner values (m, 3) or None, what they are)`` for :func:`slice_figure`."""
    if (mesh is None) != (element_values is None):
        raise ParameterError("plot_slice smooths over the whole mesh with both mesh= and element_values= "
                             "(one value per tetrahedron); give both, or neither")
    if not smooth:
        return None, "per element"
    if mesh is not None:
        from .strain import slice_values, vertex_average

        return (slice_values(mesh, mesh_slice, vertex_average(mesh, element_values)),
                "volume-weighted vertex means, linear")
    from .strain import slice_corner_average

    return slice_corner_average(mesh_slice), "means at the slice's nodes, linear"


def slice_figure(mesh_slice, *, mesh=None, element_values=None, smooth=True, label=r"$\mathrm{tr}\,\mathbf{CG}$",
                 cmap="viridis", vmin=None, vmax=None, title=None):
    """The figure of :func:`plot_slice`, not yet written: a matplotlib Figure (Agg) whose
    one Axes and colour bar a caller can inspect or add to; its ``shown_values`` are the
    values drawn (per triangle, or ``(m, 3)`` per corner when smoothed)."""
    from matplotlib.collections import PolyCollection
    from matplotlib.tri import Triangulation

    values = np.asarray(mesh_slice.values, dtype=float)
    if values.ndim != 1:
        raise ParameterError(f"plot_slice needs one scalar per element, got values of shape {values.shape}")
    if values.size == 0:
        raise ParameterError(f"the plane {_AXIS_NAMES[mesh_slice.axis]} = {mesh_slice.offset} does not cut the mesh")
    corners, how = _slice_corners(mesh_slice, mesh, element_values, smooth)
    a, b = mesh_slice.plane_axes
    fig = _figure((6.0, 5.0))
    ax = fig.add_subplot()
    shown_values = values if corners is None else corners
    lo_v = float(shown_values.min()) if vmin is None else vmin
    hi_v = float(shown_values.max()) if vmax is None else vmax
    if corners is None:
        shown = PolyCollection(mesh_slice.coords, array=values, cmap=cmap, edgecolors="face", linewidths=0.2)
        shown.set_clim(lo_v, hi_v)
        ax.add_collection(shown)
    else:
        # every triangle its own three points: Gouraud shading between its corner values
        xy = mesh_slice.coords.reshape(-1, 2)
        tri = Triangulation(xy[:, 0], xy[:, 1], np.arange(xy.shape[0]).reshape(-1, 3))
        shown = ax.tripcolor(tri, corners.ravel(), shading="gouraud", cmap=cmap, vmin=lo_v, vmax=hi_v)
    lo = mesh_slice.coords.reshape(-1, 2).min(axis=0)
    hi = mesh_slice.coords.reshape(-1, 2).max(axis=0)
    pad = 0.03 * float(np.max(hi - lo))
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - pad, hi[1] + pad)
    ax.set_aspect("equal")
    ax.set_xlabel(f"{_AXIS_NAMES[a]} ({LENGTH_UNIT})")
    ax.set_ylabel(f"{_AXIS_NAMES[b]} ({LENGTH_UNIT})")
    ax.set_title(title or f"slice {_AXIS_NAMES[mesh_slice.axis]} = {mesh_slice.offset:g}", wrap=True)
    fig.colorbar(shown, ax=ax, label=f"{label}\n({how})", shrink=0.85)
    fig.text(0.01, 0.005, LENGTH_NOTE, fontsize="x-small", color="0.3")
    fig.shown_values = shown_values  # what was drawn, for a caller to check
    return fig


def plot_slice(mesh_slice, path, *, mesh=None, element_values=None, smooth=True,
               label=r"$\mathrm{tr}\,\mathbf{CG}$", cmap="viridis", vmin=None, vmax=None, title=None):
    """A per-element quantity on a planar cross-section, drawn as a smooth field (cf. the
    paper's Fig. 3D–F).

    Per-element values are piecewise constant: drawn as they are, the slice shows every
    element's own value, noise of the mesh more than the strain.  By default the field is
    smoothed into a continuous, piecewise-linear one and drawn with linear (Gouraud)
    shading: with ``mesh`` and ``element_values`` (every tetrahedron's value), the
    volume-weighted vertex means of the whole mesh
    (:func:`~shapeopt_hydrogel.analysis.strain.vertex_average`) interpolated at the slice
    (:func:`~shapeopt_hydrogel.analysis.strain.slice_values`); with the slice alone, its
    triangles' values averaged at the corners they share
    (:func:`~shapeopt_hydrogel.analysis.strain.slice_corner_average`).  A uniform field is
    drawn unchanged either way.  The colour bar says which.

    Parameters
    ----------
    mesh_slice : MeshSlice
        From :func:`~shapeopt_hydrogel.analysis.slice_elements` with scalar values (e.g.
        ``I1``).
    path : str or Path
    mesh, element_values : shapeopt.Mesh and array_like (n_tets,), optional
        The mesh the slice was cut from and every element's value: smooth over the volume.
    smooth : bool
        False: draw each element's own value (flat per element).
    label : str
        Colour-bar label (what the values are); the smoothing used is added beneath.
    vmin, vmax : float, optional
        Colour range (default: the drawn values' range), to compare several slices.

    Returns
    -------
    Path
    """
    path = _output_path(path)
    slice_figure(mesh_slice, mesh=mesh, element_values=element_values, smooth=smooth, label=label, cmap=cmap,
                 vmin=vmin, vmax=vmax, title=title).savefig(path)
    return path


def plot_radial_profiles(profiles, path, *, reference=True, reference_label="no strain", title=None):
    """Angular averages vs normalized radius, one panel per quantity (cf. Fig. 3H–I).

    Every bin with samples is drawn, from the innermost: its mean as a marker at the bin's
    centre, its spread (one standard deviation) as a band; empty bins are left out (a profile
    made with ``merge_empty=True`` has none).

    Parameters
    ----------
    profiles : mapping
        ``{curve label: {quantity: RadialProfile}}``, e.g.
        ``{"N_b = 10": {"I1": prof_I1, "I3": prof_I3}, ...}``; a quantity is a panel (in
        order of first appearance), a curve label is a line in every panel.  A mapping
        ``{curve label: RadialProfile}`` gives a single panel.
    path : str or Path
    reference : bool
        Draw the no-strain values (I1 = 3, I3 = 1) as dashed lines.
    reference_label : str
        Their legend entry (say what the strain is relative to).
    title : str, optional

    Returns
    -------
    Path
    """
    path = _output_path(path)
    if not profiles:
        raise ParameterError("plot_radial_profiles needs at least one profile")
    curves = {label: (p if isinstance(p, dict) else {"value": p}) for label, p in profiles.items()}
    quantities = list(dict.fromkeys(q for per in curves.values() for q in per))
    fig = _figure((4.6 * len(quantities), 4.0))
    axes = fig.subplots(1, len(quantities), squeeze=False)[0]
    for ax, quantity in zip(axes, quantities):
        for label, per in curves.items():
            if quantity not in per:
                continue
            prof = per[quantity]
            ok = prof.count > 0
            line, = ax.plot(prof.radius[ok], prof.mean[ok], marker="o", markersize=3, label=label)
            ax.fill_between(prof.radius[ok], (prof.mean - prof.std)[ok], (prof.mean + prof.std)[ok],
                            color=line.get_color(), alpha=0.2, linewidth=0)
        if reference and quantity in _NO_STRAIN:
            ax.axhline(_NO_STRAIN[quantity], color="0.4", linestyle="--", linewidth=1, label=reference_label)
        ax.set_xlabel("normalized radius $r / r_{max}$")
        ax.set_ylabel(_QUANTITY_LABELS.get(quantity, quantity))
        ax.set_xlim(0, 1)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize="small")
    if title:
        fig.suptitle(title)
    fig.savefig(path)
    return path


def plot_contact_profile(profile, path, fit=None, *, label=None, show_samples=True, title=None):
    """Contact pressure against ``d / R_b`` with the Hertz fit (cf. the paper's Fig. 4D).

    Parameters
    ----------
    profile : ContactProfile or (d, p) pair of arrays
        From :func:`~shapeopt_hydrogel.analysis.contact_profile`; its bin means (with their
        spread) are drawn, and its individual samples faintly behind them.
    path : str or Path
    fit : HertzFit, optional
        From :func:`~shapeopt_hydrogel.analysis.fit_hertz`; drawn dashed, with its
        parameters and R^2 in the legend.
    label : str, optional
        Legend entry of the data.

    Returns
    -------
    Path
    """
    path = _output_path(path)
    fig = _figure((6.0, 4.2))
    ax = fig.add_subplot()
    if isinstance(profile, ContactProfile):
        if show_samples and profile.samples_d.size:
            ax.scatter(profile.samples_d, profile.samples_p, s=4, color="0.75", label="vertices", zorder=1)
        ok = profile.count > 0
        d, p, spread = profile.d[ok], profile.mean[ok], profile.std[ok]
        ax.errorbar(d, p, yerr=spread, fmt="o", markersize=4, capsize=2, label=label or "bead average", zorder=3)
        d_top = profile.edges[-1]
    else:
        d, p = (np.asarray(x, dtype=float).ravel() for x in profile)
        ax.plot(d, p, "o", markersize=4, label=label or "data", zorder=3)
        d_top = float(np.nanmax(d))
    if fit is not None:
        dd = np.linspace(0.0, max(d_top, fit.d0), 300)
        ax.plot(dd, fit(dd), "k--", linewidth=1.5, label=fit.label(), zorder=4)
    ax.set_xlim(0, d_top)
    ax.set_xlabel("normalized arc length $d / R_b$")
    ax.set_ylabel(r"contact pressure $p$ ($k_B T / \nu_s$)")
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    ax.legend(fontsize="small")
    ax.set_title(title or "contact pressure profile", wrap=True)
    fig.savefig(path)
    return path
