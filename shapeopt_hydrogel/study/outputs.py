"""The files a run writes: the output names, their dispatch (:func:`write_outputs`) and the
CSV, JSON and VTU writers."""

import csv
import json
from pathlib import Path

import numpy as np

__all__ = ["FIGURES", "OUTPUTS", "SWEEP_COLUMNS", "write_outputs", "write_summary", "write_sweep", "plot_sweep",
           "write_csv", "write_json", "write_mesh", "gel_cell_data"]

#: output name -> file written by :func:`write_outputs`
FIGURES = {
    "render": "render.png",          # Fig. 1B: swollen gel with translucent beads
    "image": "image.png",            # Fig. 1C: simulated camera image
    "slice": "slice_trCG.png",       # Fig. 3D-F: tr CG on the x-y slice
    "profiles": "profiles.png",      # Fig. 3H-I: angular averages of I1, I3
    "forces": "forces.png",          # Fig. 4A-C: boundary force field
    "contact": "contact.png",        # Fig. 4D: contact pressure with the Hertz fit
}

#: every output :func:`write_outputs` knows
OUTPUTS = ("summary", "meshes", "beads", "history", *FIGURES)

#: the keys of a sweep's rows, the columns of ``sweep.csv``
SWEEP_COLUMNS = ("beads", "c", "V_conf", "converged", "criterion", "relative_force", "iterations", "seconds",
                 "closest_distance")


def write_csv(path, header, columns):
    """A CSV file with ``header`` and one column per entry of ``columns`` (floats written
    with every digit); returns the path."""
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        for row in zip(*columns):
            w.writerow([repr(float(v)) if isinstance(v, (float, np.floating)) else v for v in row])
    return Path(path)


def write_json(path, data):
    """``data`` (JSON-ready) as an indented JSON file; returns the path."""
    Path(path).write_text(json.dumps(data, indent=2) + "\n")
    return Path(path)


def write_mesh(path, mesh, **data):
    """``so.write(path, mesh, **data)``; returns the path."""
    import shapeopt as so

    so.write(path, mesh, **data)
    return Path(path)


def gel_cell_data(gel, mesh, I1, I3):
    """The cell data of a gel state: polymer fraction, element energy and (when given) the
    strain invariants."""
    data = {"phi": gel.element_phi(mesh), "element_energy": gel.integrand(mesh)}
    if I1 is not None:
        data["I1"] = I1
        data["I3"] = I3
    return data


def mark_not_converged(path, reasons, stamp="NOT CONVERGED"):
    """Stamp a figure (PNG) ``stamp``, with the ``reasons`` beneath, so that no image of an
    unconverged run (or of a fixed-step protocol) can pass for an equilibrium's; returns the
    path."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure
    from matplotlib.image import imread

    image = imread(path)
    height, width = image.shape[:2]
    fig = Figure(figsize=(width / 100, height / 100), dpi=100)
    ax = fig.add_axes([0, 0, 1, 1])
    ax.imshow(image)
    ax.set_axis_off()
    ax.text(0.5, 0.5, stamp, transform=ax.transAxes, ha="center", va="center", rotation=25,
            fontsize=max(width / 14, 10), color="#d62728", alpha=0.45, weight="bold")
    ax.text(0.01, 0.01, "; ".join(reasons), transform=ax.transAxes, ha="left", va="bottom",
            fontsize=max(width / 90, 6), color="#d62728")
    fig.savefig(path, dpi=100)
    return Path(path)


def write_summary(out_dir, summary):
    """``summary.json`` in ``out_dir``; returns its path."""
    return write_json(Path(out_dir) / "summary.json", summary)


def write_outputs(out_dir, outputs, gel, free, confined, bead_centers, bead_radius, analysis,
                  summary=None, history=None, label=None, note=None):
    """Write the requested ``outputs`` (names in :data:`OUTPUTS`) into ``out_dir``.

    ``free`` may be ``None``; ``confined`` is the constrained equilibrium, or ``None`` for a
    run of the free state alone (whose figures then show the free state).  Every figure of a
    run that is not an equilibrium is stamped: with ``note`` (the paper's fixed-step
    protocol), or NOT CONVERGED with the stages' reasons.  Returns the paths.
    """
    import shapeopt as so

    from .. import analysis as an

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    want = set(outputs)
    files = []
    a = analysis
    label = label or f"N_b = {0 if bead_centers is None else len(bead_centers)}"
    has_beads = bead_centers is not None and len(bead_centers) > 0
    beads, radius = (bead_centers, bead_radius) if has_beads else (None, None)
    shown = confined if confined is not None else free
    if "meshes" in want:
        if free is not None:
            ones = np.ones(free.count(free.max_grade))
            files.append(write_mesh(out / "free.vtu", free, cell_data=gel_cell_data(gel, free, 3.0 * ones, ones),
                                    point_data={"contact_force": np.zeros_like(free.vertices)}))  # touches nothing
        if confined is not None:
            files.append(write_mesh(out / "confined.vtu", confined, cell_data=gel_cell_data(gel, confined, a.I1, a.I3),
                                    point_data={"contact_force": a.forces}))
    if "beads" in want and has_beads:
        C = np.asarray(bead_centers, dtype=float)
        files.append(write_mesh(out / "beads.vtu", so.Mesh(C),
                                point_data={"radius": np.full(len(C), float(bead_radius))}))
    if "history" in want and history:
        for name, st in history.items():
            files.append(write_csv(out / f"history_{name}.csv",
                                   ["iteration", "energy", "projected_force", "constraint_violation", "active_contacts"],
                                   [np.arange(len(st.history)), st.history, st.force_history, st.violation_history,
                                    st.active_history]))
    if "render" in want:
        files.append(an.render_gel(shown, out / FIGURES["render"], beads, radius))
    if "image" in want and a.image is not None:
        files.append(an.plot_projection(a.image, out / FIGURES["image"], beads=beads, bead_radius=radius,
                                        title=f"simulated image, {label}"))
        img = a.image.image
        (r0, r1), (c0, c1) = (a.image.extent[2], a.image.extent[3]), (a.image.extent[0], a.image.extent[1])
        np.savetxt(out / "image.csv", img, delimiter=",",
                   header=f"gel voxels summed along z; columns x in [{c0:.6g}, {c1:.6g}], rows y in "
                          f"[{r0:.6g}, {r1:.6g}], voxel volume {a.image.voxel_volume:.6g}")
        files.append(out / "image.csv")
    if "slice" in want and a.strain_slice is not None:
        files.append(an.plot_slice(a.strain_slice, out / FIGURES["slice"], title=f"tr CG on z = 0, {label}"))
        s = a.strain_slice
        centre = s.coords.mean(axis=1)
        files.append(write_csv(out / "slice_trCG.csv", ["x", "y", "tr_CG", "element"],
                               [centre[:, 0], centre[:, 1], s.values, s.element_ids]))
    if "profiles" in want and a.profiles is not None:
        files.append(an.plot_radial_profiles({label: a.profiles}, out / FIGURES["profiles"]))
        p1, p3 = a.profiles["I1"], a.profiles["I3"]
        files.append(write_csv(out / "profiles.csv",
                               ["r_normalized", "I1_mean", "I1_std", "I3_mean", "I3_std", "count"],
                               [p1.radius, p1.mean, p1.std, p3.mean, p3.std, p1.count]))
    if "forces" in want and a.forces is not None:
        files.append(an.render_force_field(shown, a.forces, out / FIGURES["forces"], beads, radius,
                                           label="|contact force|"))
    if "contact" in want and a.contact_profile is not None:
        files.append(an.plot_contact_profile(a.contact_profile, out / FIGURES["contact"], a.hertz,
                                             title=f"contact pressure, {label}"))
        cp = a.contact_profile
        fitted = a.hertz(cp.d) if a.hertz is not None else np.full(cp.d.shape, np.nan)
        files.append(write_csv(out / "contact_profile.csv", ["d_over_Rb", "p_mean", "p_std", "count", "p_hertz"],
                               [cp.d, cp.mean, cp.std, cp.count, fitted]))
    if "summary" in want and summary is not None:
        files.append(write_summary(out, summary))
    reasons = [f"{name}: {st.criterion}" for name, st in (history or {}).items() if not st.converged]
    if reasons or note:
        for f in files:
            if Path(f).suffix == ".png":
                mark_not_converged(f, [note] if note else reasons,
                                   "NOT AN EQUILIBRIUM" if note else "NOT CONVERGED")
    return [Path(f) for f in files]


def write_sweep(result, out_dir):
    """``sweep.csv``, ``sweep.png`` and ``summary.json`` of a
    :class:`~.results.SweepResult` into ``out_dir``; returns the paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rows = result.rows
    return [write_csv(out / "sweep.csv", list(SWEEP_COLUMNS), [[r[k] for r in rows] for k in SWEEP_COLUMNS]),
            plot_sweep(result, out / "sweep.png"),
            write_summary(out, result.summary())]


def plot_sweep(result, path):
    """``c`` against ``N_b`` (cf. the paper's Fig. 3G) as a PNG; returns the path."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure

    fig = Figure(figsize=(5, 4), dpi=150)
    ax = fig.add_subplot()
    ax.plot(result.bead_counts, result.c, "o-", color="#1f77b4")
    ax.set_xlabel(r"number of beads $N_b$")
    ax.set_ylabel(r"swelling suppression $c$ (%)")
    p = result.parameters
    ax.set_title(rf"$R_b$ = {p.bead_radius:g}, $r_{{sw}}$ = {p.swelling_ratio:g}")
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path)
    return Path(path)
