"""The study's figures as PNG files (cf. the paper's Figs. 1B–C, 3D–I, 4A–D).

Each function draws one figure, writes it to ``path`` and returns the path.  Plots use
matplotlib's object API on an Agg canvas (no pyplot state, no display needed); 3D renders
use pyvista off-screen.  Both are imported inside the functions, so importing this module
is cheap.
"""

import re
from pathlib import Path

import numpy as np

from shapeopt.errors import ParameterError

from .contact import ContactProfile, boundary_facets
from .imaging import ProjectionImage, bead_disks

__all__ = [
    "render_gel", "plot_projection", "plot_slice", "plot_radial_profiles",
    "render_force_field", "plot_contact_profile",
]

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
    return re.sub(r"\\([A-Za-z]+)", r"\1", text).replace("$", "").replace("{", "").replace("}", "")


def _finish_render(plotter, path, view):
    if view == "iso":
        plotter.camera_position = "iso"
    else:
        getattr(plotter, f"view_{view}")()
    plotter.reset_camera()
    plotter.camera.zoom(1.1)
    plotter.screenshot(str(path))
    plotter.close()
    return path


# ---------------------------------------------------------------------------------------
# 3D renders
# ---------------------------------------------------------------------------------------
def render_gel(mesh, path, bead_centers=None, bead_radius=None, *, bead_opacity=0.35,
               window_size=(900, 900), view="iso"):
    """3D render of the gel's surface with translucent beads (cf. the paper's Fig. 1B).

    Parameters
    ----------
    mesh : shapeopt.Mesh
        The gel (tetrahedra in 3D, or a surface mesh).
    path : str or Path
        The PNG file to write.
    bead_centers : array_like (n, 3), optional
    bead_radius : float or array_like (n,), optional
    bead_opacity : float
    window_size : (int, int)
        Image size in pixels.
    view : {'iso', 'xy', 'xz', 'yz'}
        Camera direction.

    Returns
    -------
    Path
    """
    path = _output_path(path)
    centers, radii = _bead_arrays(bead_centers, bead_radius)
    pyvista, plotter = _plotter(window_size)
    plotter.add_mesh(_surface(pyvista, mesh), color=_GEL_COLOR, show_edges=True,
                     edge_color="#2b5d8a", line_width=0.5)
    _add_beads(pyvista, plotter, centers, radii, bead_opacity)
    return _finish_render(plotter, path, view)


def render_force_field(mesh, forces, path, bead_centers=None, bead_radius=None, *,
                       values=None, label="force magnitude", title=None, bead_opacity=0.15,
                       window_size=(900, 900), view="iso", cmap="inferno"):
    """The boundary force field coloured on the gel's surface (cf. the paper's Fig. 4A–C).

    Parameters
    ----------
    mesh : shapeopt.Mesh
    forces : array_like (nv, dim)
        Per-vertex forces (e.g. :func:`~shapeopt_hydrogel.analysis.contact_forces`); their
        magnitude colours the surface.
    path : str or Path
    bead_centers, bead_radius : optional
        Beads drawn as faint translucent spheres.
    values : array_like (nv,), optional
        Colour by these per-vertex values instead (e.g. a contact pressure); ``label`` names
        them on the colour bar.
    label : str
        Colour-bar title (with the unit of the values).
    title : str, optional
        Written above the render (mathtext such as ``$N_b$`` is shown as plain text).

    Returns
    -------
    Path
    """
    path = _output_path(path)
    F = np.asarray(forces, dtype=float)
    if F.shape != mesh.vertices.shape:
        raise ParameterError(f"forces must have the shape of the vertices {mesh.vertices.shape}, got {F.shape}")
    shown = np.linalg.norm(F, axis=1) if values is None else np.asarray(values, dtype=float).ravel()
    if shown.shape != (mesh.nv,):
        raise ParameterError(f"values must have one entry per vertex ({mesh.nv}), got {shown.size}")
    centers, radii = _bead_arrays(bead_centers, bead_radius)
    pyvista, plotter = _plotter(window_size)
    surface = _surface(pyvista, mesh, shown)
    plotter.add_mesh(surface, scalars="values", cmap=cmap, smooth_shading=True,
                     scalar_bar_args={"title": label, "color": "black", "vertical": True,
                                      "position_x": 0.8, "position_y": 0.1, "height": 0.75,
                                      "title_font_size": 16, "label_font_size": 14})
    _add_beads(pyvista, plotter, centers, radii, bead_opacity)
    if title:
        plotter.add_text(_plain(title), position="upper_edge", font_size=10, color="black")
    return _finish_render(plotter, path, view)


# ---------------------------------------------------------------------------------------
# 2D plots
# ---------------------------------------------------------------------------------------
def plot_projection(image, path, *, extent=None, beads=None, bead_radius=None, axis=None,
                    title=None, cmap="Blues"):
    """The simulated camera image (cf. the paper's Fig. 1C).

    Parameters
    ----------
    image : ProjectionImage or array_like (rows, cols)
        From :func:`~shapeopt_hydrogel.analysis.projection_image`; a plain array needs
        ``extent``.
    path : str or Path
    extent : (left, right, bottom, top), optional
        Taken from a ProjectionImage by default.
    beads : array_like (n, 3), optional
        Bead centres, drawn as circle outlines (the gel stays visible beneath them); needs
        ``bead_radius``.
    axis : {'x', 'y', 'z'}, optional
        The viewing axis (taken from a ProjectionImage by default, else 'z').
    title : str, optional

    Returns
    -------
    Path
    """
    from matplotlib.collections import PatchCollection
    from matplotlib.patches import Circle

    path = _output_path(path)
    if isinstance(image, ProjectionImage):
        data = image.thickness
        extent = image.extent if extent is None else extent
        axis = image.axis if axis is None else axis
        bar_label = "gel thickness along the view"
    else:
        data = np.asarray(image, dtype=float)
        if extent is None:
            raise ParameterError("plot_projection needs extent for a plain image array")
        bar_label = "projected gel"
    from .profiles import axis_index

    k = axis_index("z" if axis is None else axis)
    a, b = (i for i in range(3) if i != k)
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
    ax.set_xlabel(_AXIS_NAMES[a])
    ax.set_ylabel(_AXIS_NAMES[b])
    ax.set_title(title or f"simulated image (view along {_AXIS_NAMES[k]})")
    fig.colorbar(shown, ax=ax, label=bar_label, shrink=0.85)
    fig.savefig(path)
    return path


def plot_slice(mesh_slice, path, *, label=r"$\mathrm{tr}\,\mathbf{CG}$", cmap="viridis",
               vmin=None, vmax=None, title=None):
    """A per-element quantity on a planar cross-section (cf. the paper's Fig. 3D–F).

    Parameters
    ----------
    mesh_slice : MeshSlice
        From :func:`~shapeopt_hydrogel.analysis.slice_elements` with scalar values (e.g.
        ``I1``).
    path : str or Path
    label : str
        Colour-bar label.
    vmin, vmax : float, optional
        Colour range (default: the values' range), to compare several slices.

    Returns
    -------
    Path
    """
    from matplotlib.collections import PolyCollection

    path = _output_path(path)
    values = np.asarray(mesh_slice.values, dtype=float)
    if values.ndim != 1:
        raise ParameterError(f"plot_slice needs one scalar per element, got values of shape {values.shape}")
    if values.size == 0:
        raise ParameterError(f"the plane {_AXIS_NAMES[mesh_slice.axis]} = {mesh_slice.offset} does not cut the mesh")
    a, b = mesh_slice.plane_axes
    fig = _figure((6.0, 5.0))
    ax = fig.add_subplot()
    polys = PolyCollection(mesh_slice.coords, array=values, cmap=cmap, edgecolors="face", linewidths=0.2)
    polys.set_clim(values.min() if vmin is None else vmin, values.max() if vmax is None else vmax)
    ax.add_collection(polys)
    lo = mesh_slice.coords.reshape(-1, 2).min(axis=0)
    hi = mesh_slice.coords.reshape(-1, 2).max(axis=0)
    pad = 0.03 * float(np.max(hi - lo))
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - pad, hi[1] + pad)
    ax.set_aspect("equal")
    ax.set_xlabel(_AXIS_NAMES[a])
    ax.set_ylabel(_AXIS_NAMES[b])
    ax.set_title(title or f"slice {_AXIS_NAMES[mesh_slice.axis]} = {mesh_slice.offset:g}")
    fig.colorbar(polys, ax=ax, label=label, shrink=0.85)
    fig.savefig(path)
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
    ax.set_title(title or "contact pressure profile")
    fig.savefig(path)
    return path
