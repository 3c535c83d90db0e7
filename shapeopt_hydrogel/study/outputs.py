"""The files a run writes: their dispatch (:func:`write_outputs`; the output names and what
each needs: :mod:`.output_kinds`) and the CSV, JSON and VTU writers.

Every VTU file holds one kind of cell and no NaN, so ParaView (or meshio) opens it with every
array on every cell: ``free.vtu`` / ``confined.vtu`` the tetrahedra with their data,
``free_surface.vtu`` / ``confined_surface.vtu`` the boundary triangles (each with the data of
the tetrahedron it bounds, and the contact forces at its vertices), ``beads.vtu`` the bead
centres as vertex cells with their radius (for glyphs) and ``beads_surface.vtu`` the beads
as triangulated spheres.
"""

import csv
import json
from pathlib import Path

import numpy as np

# the names and what each needs: one table, :mod:`.output_kinds` (re-exported here)
from .output_kinds import FIGURES, OUTPUTS

__all__ = ["FIGURES", "OUTPUTS", "write_outputs", "write_summary", "write_csv", "write_json", "write_mesh",
           "write_volume", "write_surface", "write_beads", "write_bead_surfaces", "gel_cell_data", "mark_not_converged"]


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


def write_volume(path, mesh, cell_data=None, point_data=None):
    """The top-grade elements of ``mesh`` alone (the tetrahedra of a gel, no faces or edges)
    with ``cell_data`` (one row per element) and ``point_data`` (one row per vertex) as a
    VTU file; returns the path."""
    return write_mesh(path, mesh, cell_data=cell_data or {}, point_data=point_data or {}, grades=[mesh.max_grade])


def _boundary_owners(mesh):
    """The outward-oriented boundary faces of a tetrahedral mesh and the tetrahedron each
    belongs to."""
    faces = mesh.oriented_boundary()
    incidence = mesh.incidence(mesh.max_grade - 1, mesh.max_grade)[mesh.boundary(mesh.max_grade - 1)].tocsr()
    incidence.sort_indices()
    return faces, incidence.indices[incidence.indptr[:-1]]


def _write_meshio(path, points, cell_type, cells, cell_data, point_data):
    import meshio

    meshio.write(str(path), meshio.Mesh(points, [(cell_type, cells)], point_data=point_data,
                                        cell_data={k: [np.asarray(v)] for k, v in cell_data.items()}))
    return Path(path)


def write_surface(path, mesh, cell_data=None, point_data=None):
    """The boundary surface of a tetrahedral ``mesh`` as a triangle-only VTU file over the
    boundary vertices: ``cell_data`` given per tetrahedron is written on the boundary
    triangle(s) of each (plus ``element``, the tetrahedron's id), ``point_data`` given per
    vertex of ``mesh`` at the boundary vertices; returns the path."""
    faces, owners = _boundary_owners(mesh)
    used, local = np.unique(faces, return_inverse=True)
    cells = {name: np.asarray(v)[owners] for name, v in (cell_data or {}).items()}
    cells["element"] = owners.astype(np.int64)
    points = {name: np.asarray(v)[used] for name, v in (point_data or {}).items()}
    points["vertex"] = used.astype(np.int64)
    return _write_meshio(path, mesh.vertices[used], "triangle", local.reshape(faces.shape), cells, points)


def write_beads(path, centers, radius, displacements=None):
    """The beads as vertex cells at their centres with point data ``radius``, ``diameter``
    (a glyph source of diameter 1, such as ParaView's default sphere, scaled by it is the
    bead) and ``bead`` (its index), and for beads that moved ``displacement`` (from where
    they were placed); returns the path."""
    C = np.atleast_2d(np.asarray(centers, dtype=float))
    R = np.broadcast_to(np.asarray(radius, dtype=float), (len(C),)).copy()
    ids = np.arange(len(C))
    data = {"radius": R, "diameter": 2.0 * R, "bead": ids}
    if displacements is not None:
        data["displacement"] = np.asarray(displacements, dtype=float)
    return _write_meshio(path, C, "vertex", ids[:, None], {}, data)


def _icosphere(subdivisions=2):
    """A unit sphere triangulated from the icosahedron: vertices ``(n, 3)`` and outward
    triangles."""
    t = (1.0 + 5.0 ** 0.5) / 2.0
    V = np.array([[-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0], [0, -1, t], [0, 1, t], [0, -1, -t], [0, 1, -t],
                  [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1]], dtype=float)
    F = np.array([[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4], [11, 10, 2],
                  [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8], [3, 8, 9], [4, 9, 5],
                  [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]])
    for _ in range(subdivisions):
        edges = np.sort(np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]]), axis=1)
        unique, index = np.unique(edges, axis=0, return_inverse=True)
        index = index.ravel()
        mid = len(V) + index.reshape(3, -1).T  # the midpoints of edges 01, 12, 20 of each face
        V = np.concatenate([V, 0.5 * (V[unique[:, 0]] + V[unique[:, 1]])])
        a, b, c = F.T
        ab, bc, ca = mid.T
        F = np.concatenate([np.c_[a, ab, ca], np.c_[ab, b, bc], np.c_[ca, bc, c], np.c_[ab, bc, ca]])
    V /= np.linalg.norm(V, axis=1, keepdims=True)
    return V, F


def write_bead_surfaces(path, centers, radius, subdivisions=3):
    """The beads as triangulated spheres (an icosahedron refined ``subdivisions`` times: 1280
    triangles each by default) in one triangle-only VTU file, with cell data ``bead`` (which
    bead a triangle belongs to) and point data ``radius``; returns the path."""
    C = np.atleast_2d(np.asarray(centers, dtype=float))
    R = np.broadcast_to(np.asarray(radius, dtype=float), (len(C),))
    V, F = _icosphere(subdivisions)
    points = (R[:, None, None] * V[None] + C[:, None, :]).reshape(-1, 3)
    cells = (F[None] + len(V) * np.arange(len(C))[:, None, None]).reshape(-1, 3)
    return _write_meshio(path, points, "triangle", cells, {"bead": np.repeat(np.arange(len(C)), len(F))},
                         {"radius": np.repeat(R, len(V))})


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


def _write_state(out, name, mesh, cell_data, forces, pressure, contacts):
    """``NAME.vtu`` (the tetrahedra) and ``NAME_surface.vtu`` (the boundary triangles) of one
    solved state; returns their paths."""
    forces = np.zeros_like(mesh.vertices) if forces is None else np.asarray(forces, dtype=float)
    point_data = {"contact_force": forces}
    surface_points = {"contact_force": forces, "contact_force_magnitude": np.linalg.norm(forces, axis=1),
                      "contact_pressure": np.asarray(pressure, dtype=float),
                      "in_contact": np.asarray(contacts, dtype=np.int8)}
    return [write_volume(out / f"{name}.vtu", mesh, cell_data, point_data),
            write_surface(out / f"{name}_surface.vtu", mesh, cell_data, surface_points)]


def write_outputs(out_dir, outputs, gel, free, confined, bead_centers, bead_radius, analysis,
                  summary=None, history=None, label=None, note=None, bead_displacements=None):
    """Write the requested ``outputs`` (names in :data:`OUTPUTS`) into ``out_dir``.

    ``free`` may be ``None``; ``confined`` is the constrained equilibrium, or ``None`` for a
    run of the free state alone (whose figures then show the free state).  Every figure of a
    run that is not an equilibrium is stamped: with ``note`` (the paper's fixed-step
    protocol), or NOT CONVERGED with the stages' reasons.  Returns the paths.
    """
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
            # the free state is the strain's reference (CG = 1) and touches nothing
            files += _write_state(out, "free", free, gel_cell_data(gel, free, 3.0 * ones, ones),
                                  np.zeros_like(free.vertices), np.zeros(free.nv), np.zeros(free.nv, dtype=bool))
        if confined is not None:
            pressure = a.pressure.magnitude if a.pressure is not None else np.zeros(confined.nv)
            contacts = a.contacts if a.contacts is not None else np.zeros(confined.nv, dtype=bool)
            files += _write_state(out, "confined", confined, gel_cell_data(gel, confined, a.I1, a.I3), a.forces,
                                  pressure, contacts)
    if "beads" in want and has_beads:
        files.append(write_beads(out / "beads.vtu", bead_centers, bead_radius, bead_displacements))
        files.append(write_bead_surfaces(out / "beads_surface.vtu", bead_centers, bead_radius))
    if "history" in want and history:
        for name, st in history.items():
            files.append(write_csv(out / f"history_{name}.csv",
                                   ["iteration", "energy", "projected_force", "constraint_violation", "active_contacts"],
                                   [np.arange(len(st.history)), st.history, st.force_history, st.violation_history,
                                    st.active_history]))
    if "render" in want:
        what = ("confined gel and its beads" if has_beads else "confined gel") if confined is not None else "free gel"
        files.append(an.render_gel(shown, out / FIGURES["render"], beads, radius, title=f"{what}: {label}"))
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
        files.append(an.plot_slice(a.strain_slice, out / FIGURES["slice"], mesh=confined if a.I1 is not None else None,
                                   element_values=a.I1, title=f"tr CG on z = 0, {label}"))
        s = a.strain_slice
        centre = s.coords.mean(axis=1)
        files.append(write_csv(out / "slice_trCG.csv", ["x", "y", "tr_CG", "element"],
                               [centre[:, 0], centre[:, 1], s.values, s.element_ids]))
    if "profiles" in want and a.profiles is not None:
        files.append(an.plot_radial_profiles({label: a.profiles}, out / FIGURES["profiles"],
                                             title=f"strain of the confined gel relative to the free-swollen gel, "
                                                   f"{label}",
                                             reference_label="free-swollen gel (no strain)"))
        p1, p3 = a.profiles["I1"], a.profiles["I3"]
        files.append(write_csv(out / "profiles.csv",
                               ["r_normalized", "I1_mean", "I1_std", "I3_mean", "I3_std", "count"],
                               [p1.radius, p1.mean, p1.std, p3.mean, p3.std, p1.count]))
    if "forces" in want and a.forces is not None:
        files.append(an.render_force_field(shown, a.forces, out / FIGURES["forces"], beads, radius,
                                           title=f"contact pressure on the gel's surface, {label}"))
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
