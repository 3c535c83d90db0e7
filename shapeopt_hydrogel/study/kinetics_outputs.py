"""The files of a kinetics run (:mod:`~.kinetics`), written whole into its output directory
(:func:`~.output_dir.staged_directory`): the series as CSV and JSON, the figure, a ParaView
time series and an animation.

``kinetics.csv`` holds one row per state of the confined flow (of the free flow for the free
gel alone), ``kinetics_beads.csv`` each bead's load and contact area at the same states,
``kinetics_free.csv`` the free flow beside the confined one; ``kinetics.json`` the same
series with the results (tau, half-times, overshoot, load order, the solvers' summaries, the
friction and the parameters); ``kinetics.png`` the volume and ``c`` against ``t / tau`` and
each bead's load; ``kinetics.pvd`` with ``kinetics/step_NNNN.vtu`` the gel at the output
times (its ``timestep`` is ``t / tau``) and the beads beside it; ``kinetics.gif`` the gel
swelling among its beads.

The animation is a GIF written by Pillow (which matplotlib depends on) from frames pyvista
renders off-screen.  An MP4 through imageio-ffmpeg was to be measured against it, but
neither imageio nor imageio-ffmpeg is installed with the project (so nothing new is needed,
and MP4 was not measured).  At 480 x 480 pixels and 41 frames (128 colours) on the draft
mesh (1,390 tetrahedra): the gel among 4 beads 0.59 MB, the free gel alone 0.83 MB, rendered
and written in 4.1 s.
"""

from pathlib import Path

import numpy as np

from .output_dir import staged_directory
from .outputs import write_bead_surfaces, write_csv, write_json, write_volume

__all__ = ["write_kinetics", "series_columns", "bead_columns", "plot_kinetics", "write_time_series",
           "animate_kinetics", "ANIMATION_SIZE", "FRAME_MS"]

#: pixels of the animation's frames (square)
ANIMATION_SIZE = 480

#: how long each frame of the animation is shown, in milliseconds
FRAME_MS = 150


def series_columns(series, tau, V_free_eq):
    """``(header, columns)`` of a flow's CSV: one row per state (the start, then each step)."""
    t = series.t
    columns = {
        "step": np.arange(len(t)), "t": t, "t_over_tau": t / tau, "dt": series.dt, "volume": series.volume,
        "volume_over_free_equilibrium": series.volume / V_free_eq, "energy": series.energy,
        "dissipation": series.dissipation, "residual": series.residual,
        "relative_residual": series.residual / series.force_scale if series.force_scale > 0 else series.residual,
        "iterations": series.iterations, "retries": series.retries, "rejected": series.rejected, "error": series.error,
        "seconds": series.seconds,
    }
    if series.c is not None:
        columns.update({"free_volume": series.free_volume, "free_exact": series.free_exact.astype(int), "c": series.c,
                        "contact_force": series.contact_force, "contact_area": series.contact_area,
                        "contact_vertices": series.contact_vertices,
                        "free_surface_force": series.free_surface_force})
    return list(columns), list(columns.values())


def bead_columns(series, tau):
    """``(header, columns)`` of ``kinetics_beads.csv``: each bead's load and contact area."""
    n = series.bead_force.shape[1]
    header = ["step", "t", "t_over_tau"] + [f"bead_{k}_force" for k in range(n)] + [f"bead_{k}_area" for k in range(n)]
    columns = [np.arange(len(series.t)), series.t, series.t / tau]
    columns += list(series.bead_force.T) + list(series.bead_area.T)
    return header, columns


def _series_json(series, tau, V_free_eq):
    header, columns = series_columns(series, tau, V_free_eq)
    out = {name: np.asarray(column).tolist() for name, column in zip(header, columns)}
    if series.bead_force is not None:
        out["bead_force"] = series.bead_force.tolist()
        out["bead_area"] = series.bead_area.tolist()
    return out


def kinetics_json(result):
    """The run as ``kinetics.json``'s data: the results, the units, the parameters and each
    flow's series."""
    from .record import jsonable

    data = result.summary()
    data["units"] = {"time": "model time (friction per reference volume x length^2 / energy density); the series' "
                             "t_over_tau and every *_over_tau are in tau",
                     "length": "L, the unit of the gel's reference radius",
                     "force": "k_B T / nu_s x L^2 (energy density times area)", "c": "percent"}
    data["parameters"] = result.parameters.as_dict()
    data["series"] = {s.name: _series_json(s, result.tau, result.V_free_eq) for s in result.flows}
    return jsonable(data)


def _log_time(series, tau):
    """The states after the start (a logarithmic time axis has no 0), as t / tau."""
    return series.t[1:] / tau


def plot_kinetics(result, path):
    """``kinetics.png``: the volume over the free equilibrium's against ``t / tau`` (confined
    and free), ``c(t)`` and each bead's load (with beads); logarithmic in time, as the
    swelling spans decades of it."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from ..analysis.figures import LENGTH_UNIT, PRESSURE_UNIT

    confined = result.confined
    rows = 1 if confined is None else 3
    fig = Figure(figsize=(7.0, 2.6 * rows + 0.6), dpi=120, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, 1, sharex=True, squeeze=False)[:, 0]
    tau_text = f"t / $\\tau$  ($\\tau$ = {result.tau:.3g} model time units, f = {result.friction:g})"
    ax = axes[0]
    for s, style in ((result.free, "--"), (confined, "-")):
        if s is not None:
            ax.plot(_log_time(s, result.tau), s.volume[1:] / result.V_free_eq, style, label=f"{s.name} gel")
    ax.axhline(1.0, color="0.6", lw=0.8)
    ax.set_ylabel("$V / V_{free,eq}$")
    ax.set_title(f"swelling kinetics: {result.parameters.beads if confined is not None else 0} beads, "
                 f"$R_b$ = {result.parameters.bead_radius:g}, $r_{{sw}}$ = {result.parameters.swelling_ratio:g}")
    ax.legend(loc="lower right")
    if confined is not None:
        ax = axes[1]
        ax.plot(_log_time(confined, result.tau), confined.c[1:], "-", color="C3")
        ax.set_ylabel("c (%)")
        ax.set_title(f"swelling suppression, {result.c_end:.2f} % at the end")
        ax = axes[2]
        lines = ax.plot(_log_time(confined, result.tau), confined.bead_force[1:], lw=1.0)
        if len(lines) <= 10:
            ax.legend(lines, [f"bead {k}" for k in range(len(lines))], fontsize="small", ncol=2, loc="upper left")
        ax.set_ylabel(f"bead load |F| ({PRESSURE_UNIT} $\\cdot$ {LENGTH_UNIT}$^2$)")
        ax.set_title("the load on each bead (the contact reaction of each step)")
    for ax in axes:
        ax.set_xscale("log")
        ax.grid(True, which="major", color="0.9")
    axes[-1].set_xlabel(tau_text)
    fig.savefig(path)
    return Path(path)


def _pvd(entries):
    lines = ['<?xml version="1.0"?>', "<!-- timestep: t / tau (kinetics.json has tau in model time units) -->",
             '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">', "  <Collection>"]
    lines += [f'    <DataSet timestep="{t!r}" group="" part="{part}" file="{name}"/>' for t, part, name in entries]
    return "\n".join(lines + ["  </Collection>", "</VTKFile>", ""])


def write_time_series(result, out):
    """``kinetics.pvd`` and ``kinetics/step_NNNN.vtu``: the gel of the confined flow (the
    free one alone) at each output time, with its displacement from the reference; the
    beads as triangulated spheres (``kinetics/beads.vtu``, or one per frame for tethered
    beads, which move).  Returns the files."""
    series = result.confined or result.free
    folder = out / "kinetics"
    folder.mkdir()
    reference = result.reference
    files, entries = [], []
    fixed_beads = None
    for k, (t, vertices, centers) in enumerate(series.frames):
        name = f"kinetics/step_{k:04d}.vtu"
        files.append(write_volume(out / name, reference.with_vertices(vertices),
                                  point_data={"displacement": vertices - reference.vertices}))
        entries.append((t / result.tau, 0, name))
        if result.confined is not None and centers is not None:
            moving = result.parameters.bead_stiffness is not None
            if moving or fixed_beads is None:
                beads = f"kinetics/beads_{k:04d}.vtu" if moving else "kinetics/beads.vtu"
                files.append(write_bead_surfaces(out / beads, centers, result.bead_radius))
                fixed_beads = beads
            entries.append((t / result.tau, 1, fixed_beads))
    pvd = out / "kinetics.pvd"
    pvd.write_text(_pvd(entries))
    return [pvd] + files


def animate_kinetics(result, path, size=ANIMATION_SIZE, frame_ms=FRAME_MS):
    """``kinetics.gif``: the gel (confined, or free alone) at each output time among its
    beads, rendered off-screen by pyvista and written by Pillow.  One scene serves every
    frame: its camera is set on the last, largest gel, so the view holds still while the gel
    swells; each frame moves the surface's points (and tethered beads) and its caption
    says the time and the volume."""
    import pyvista
    from PIL import Image

    from ..analysis.contact import boundary_facets

    series = result.confined or result.free
    reference = result.reference
    facets = boundary_facets(reference)
    used, local = np.unique(facets, return_inverse=True)
    faces = np.column_stack([np.full(len(facets), 3), local.reshape(facets.shape)]).ravel()
    t_last, v_last, c_last = series.frames[-1]
    confined = result.confined is not None
    _quiet_vtk()
    plotter = pyvista.Plotter(off_screen=True, window_size=[size, size])
    frames = []
    try:
        plotter.set_background("white")
        surface = pyvista.PolyData(v_last[used].copy(), faces)
        plotter.add_mesh(surface, color="#6fa8dc", show_edges=True, edge_color="#2b5d8a", line_width=0.5)
        beads = []
        if confined:
            for c in c_last:  # a few dozen beads at most
                sphere = pyvista.Sphere(radius=result.bead_radius, center=(0.0, 0.0, 0.0), theta_resolution=30,
                                        phi_resolution=30)
                actor = plotter.add_mesh(sphere, color="#b0b0b0", opacity=0.35, smooth_shading=True)
                actor.position = c
                beads.append(actor)
        what = (f"{len(c_last)} beads, R_b = {result.bead_radius:g}, " if confined else "free gel, ")
        plotter.add_text(f"{what}r_sw = {result.parameters.swelling_ratio:g}", position="upper_edge", font_size=10,
                         color="black")
        plotter.camera_position = "iso"
        plotter.reset_camera()
        for t, vertices, centers in series.frames:
            surface.points = vertices[used]
            for actor, c in zip(beads, centers if centers is not None else []):
                actor.position = c
            volume = float(series.volume[np.argmin(np.abs(series.t - t))])
            plotter.add_text(f"t = {t / result.tau:.3g} tau   V / V_free,eq = {volume / result.V_free_eq:.3f}",
                             position="lower_edge", font_size=10, color="black", name="time")
            image = plotter.screenshot(return_img=True)
            frames.append(Image.fromarray(np.asarray(image)).convert("P", palette=Image.Palette.ADAPTIVE, colors=128))
    finally:
        plotter.close()
    frames[0].save(path, save_all=True, append_images=frames[1:], duration=frame_ms, loop=0, optimize=True)
    return Path(path)


def _quiet_vtk():
    """VTK complains on stderr when there is no X server, then renders off-screen anyway."""
    import importlib.util

    if importlib.util.find_spec("vtkmodules.vtkCommonCore") is not None:
        from vtkmodules.vtkCommonCore import vtkLogger

        vtkLogger.SetStderrVerbosity(vtkLogger.VERBOSITY_OFF)


def write_kinetics(result, out_dir, outputs):
    """Write ``outputs`` (names of :data:`~.output_kinds.KINETICS_OUTPUTS`) of ``result`` into
    ``out_dir``, whole; returns the files (as they are in ``out_dir``)."""
    main = result.confined or result.free
    with staged_directory(out_dir) as staging:
        files = []
        if "csv" in outputs:
            files.append(write_csv(staging / "kinetics.csv", *series_columns(main, result.tau, result.V_free_eq)))
            if result.confined is not None:
                files.append(write_csv(staging / "kinetics_beads.csv", *bead_columns(result.confined, result.tau)))
                files.append(write_csv(staging / "kinetics_free.csv",
                                       *series_columns(result.free, result.tau, result.V_free_eq)))
        if "paraview" in outputs:
            files += write_time_series(result, staging)
        if "plot" in outputs:
            files.append(plot_kinetics(result, staging / "kinetics.png"))
        if "animation" in outputs:
            files.append(animate_kinetics(result, staging / "kinetics.gif"))
        if "json" in outputs:  # last: the total wall time is the run's
            files.append(write_json(staging / "kinetics.json", kinetics_json(result)))
        return [Path(out_dir) / Path(f).relative_to(staging) for f in files]
