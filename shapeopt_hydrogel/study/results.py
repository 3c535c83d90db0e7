"""What the study's runs return: one result type per run, each its :class:`~.record.RunRecord`
(``record``: the volumes, ``c``, the stages, timings and checks) plus what only a full
result has (the meshes, the analysis), with ``summary()`` (the JSON-ready content of
``summary.json``: the record's entries and the result's own sections) and ``table()`` (the
terminal table); and the rows and helpers those share."""

import platform
from dataclasses import dataclass, field

import numpy as np

from ..beads import closest_distance
from .analyze import Analysis
from .mesh_error import MeshError
from .sensitivities import sensitivity_rows
from .model import initial_phi
from .parameters import ConfinementParameters
from .record import RunRecord, jsonable, swelling_suppression

__all__ = ["StagedRun", "ConfinementResult", "FreeResult", "TRUST_KEYS", "entries", "mesh_statistics",
           "package_versions", "format_table", "timings_text", "trust_rows", "moved_bead_rows", "protocol_summary"]

#: the entries of a record's JSON that tell whether to trust a run (in every summary)
TRUST_KEYS = ("solver", "converged", "not_converged", "geometry", "untouched_obstacles")


def entries(data, *keys):
    """``{key: data[key]}`` for ``keys``, in that order (a summary's entries taken from a
    record's JSON)."""
    return {key: data[key] for key in keys}


def _recorded(name, doc):
    """A result's attribute that is its record's ``name``."""
    return property(lambda self: getattr(self.record, name), doc=doc)


class StagedRun:
    """What the run results share: their values are their ``record``'s."""

    record: RunRecord

    V_i = _recorded("V_i", "Volume of the reference state.")
    V_free = _recorded("V_free", "Volume of the free equilibrium (None without it).")
    V_conf = _recorded("V_conf", "Volume of the confined equilibrium (None without it).")
    c = _recorded("c", "Swelling suppression in percent (None without both equilibria).")
    stages = _recorded("stages", "``{name: StageResult}`` of the solves.")
    timings = _recorded("timings", "Wall seconds per stage.")
    untouched = _recorded("untouched", "The obstacles the confined gel never touches.")
    moved_beads = _recorded("moved_beads", "Where tethered beads were placed and how they moved (empty for fixed "
                                           "beads).")

    @property
    def converged(self):
        """Whether every stage converged (its force test held)."""
        return all(st.converged for st in self.stages.values())

    @property
    def mesh_error(self):
        """The :class:`~.mesh_error.MeshError` of ``c`` (None without ``c`` or without an estimate)."""
        if self.c is None or not self.record.mesh_error:
            return None
        return MeshError.from_dict(self.c, self.record.mesh_error)

    @property
    def c_error(self):
        """The estimated discretization error of ``c`` in points (None: no estimate)."""
        return self.record.c_error

    def answer(self):
        """The run's answer in one line: ``c`` with its error bar and how it was estimated,
        and the residual the last solve stopped at (the CLI's last line)."""
        stage = self.record.last_stage
        solved = "" if stage is None else f"; {stage.outcome()}, force {stage.relative_force:.1e} of its scale"
        if self.c is None:
            return f"no c{solved}"
        error = self.mesh_error
        return f"c = {self.c:.2f} % (no mesh error estimate){solved}" if error is None else f"c = {error.text()}{solved}"


@dataclass
class ConfinementResult(StagedRun):
    """Everything one confined-bead run produced.

    Attributes
    ----------
    parameters : ConfinementParameters
    reference, free, confined : shapeopt.Mesh
        The initial ball and the two equilibria (same topology).
    bead_centers : ndarray (N_b, 3)
    record : RunRecord
        What the run produced as data; its values are attributes of the result too:
    V_i, V_free, V_conf : float
        Volumes of the reference, free and confined states.
    c : float
        Swelling suppression in percent.
    stages : dict
        ``{"free": StageResult, "confined": StageResult}``.
    timings : dict
        Wall seconds per stage (mesh, beads, free, confined, analysis, output, total).
    moved_beads : dict
        For tethered beads (``bead_stiffness``): where they were placed, their displacements,
        the gel's force on each, contact areas and pressures (empty for fixed beads);
        ``bead_centers`` are then the solved centres.
    untouched : list of str
    analysis : Analysis
    mesh_stats : dict
    files : list of Path
        Files written (empty without ``out_dir``).
    geometry : dict
        The passing :class:`~shapeopt_hydrogel.analysis.GeometryReport` of each state.
    restarts : RestartCheck, optional
        The restarts that checked the confined answer (``parameters.restarts``; None
        without): their verdict, and whether a lower equilibrium became the answer.
    continuation : SwellingContinuation, optional
        The steps in the swelling ratio solved before the confined answer
        (``parameters.continuation``; None when it started from the reference).
    resumed : Checkpoint, optional
        The checkpoint the run resumed from (None: it started afresh).
    """

    parameters: ConfinementParameters
    reference: object
    free: object
    confined: object
    bead_centers: np.ndarray
    record: RunRecord
    analysis: Analysis
    mesh_stats: dict
    files: list = field(default_factory=list)
    geometry: dict = field(default_factory=dict)
    restarts: object | None = None
    continuation: object | None = None
    resumed: object | None = None

    def _c_of(self, volume):
        return swelling_suppression(self.V_i, self.V_free, volume)

    @property
    def closest_bead_distance(self):
        """Smallest distance between two bead centres (< 2 R_b: neighbouring beads overlap)."""
        return closest_distance(self.bead_centers)

    def summary(self):
        """The JSON-ready summary written to ``summary.json``."""
        p = self.parameters
        a = self.analysis
        record = self.record.to_json()
        out = {
            "parameters": p.as_dict(),
            "phi0": float(initial_phi(p)),
            "mesh": self.mesh_stats,
            **entries(record, "V_i", "V_free", "V_conf"),
            "free_swelling_ratio": self.V_free / self.V_i, "confined_swelling_ratio": self.V_conf / self.V_i,
            "c": record["c"],
            "c_error": record["c_error"],
            "mesh_error": record["mesh_error"],
            "solver_residual": record["relative_force"],
            "sensitivities": record["sensitivities"],
            "beads": {"count": int(len(self.bead_centers)), "radius": p.bead_radius,
                      "shell_radius": p.gel_radius + p.bead_radius,
                      "closest_distance": record["closest_distance"],
                      "overlapping": bool(self.closest_bead_distance < 2 * p.bead_radius),
                      "centers": self.bead_centers.tolist(), **record["moved_beads"]},
            **entries(record, *TRUST_KEYS),
            "protocol": protocol_summary(p, self.V_i, self.V_conf),
            "timings": record["timings"],
            "seed": p.seed,
            "versions": package_versions(),
        }
        if self.restarts is not None:
            out["restarts"] = self.restarts.summary(self._c_of)
        if self.continuation is not None:
            out["continuation"] = self.continuation.summary()
        if a.I1 is not None:
            out["strain"] = {"I1_mean": float(np.mean(a.I1)), "I3_mean": float(np.mean(a.I3)),
                             "I1_max": float(np.max(a.I1)), "I3_min": float(np.min(a.I3))}
        if a.forces is not None:
            out["contact"] = {"max_force": float(np.linalg.norm(a.forces, axis=1).max()),
                              "max_pressure": float(np.max(a.pressure.magnitude)),
                              "contact_vertices": int(np.count_nonzero(a.contacts)),
                              "free_surface_force_max": a.free_surface_force,
                              "held_rotation_force_max": a.held_force,
                              "tangential_fraction": a.tangential_fraction,
                              "torque_fraction": a.torque_fraction}
        if a.hertz is not None:
            out["hertz"] = a.hertz_summary()
        return jsonable(out)

    def table(self):
        """The terminal table: volumes, suppression, iterations and timings."""
        rows = [("V_i", f"{self.V_i:.6f}"),
                ("V_free", f"{self.V_free:.6f}  (V/V_i = {self.V_free / self.V_i:.4f})"),
                ("V_conf", f"{self.V_conf:.6f}  (V/V_i = {self.V_conf / self.V_i:.4f})"),
                ("c", f"{self.c:.2f} %" if self.mesh_error is None else self.mesh_error.text()),
                ("closest beads", f"{self.closest_bead_distance:.4f}  (2 R_b = {2 * self.parameters.bead_radius:g})")]
        rows += sensitivity_rows(self.record.sensitivities)
        if self.continuation is not None:
            rows.append(self.continuation.row())
        rows += [(f"{name} solve", st.status()) for name, st in self.stages.items()]
        if self.analysis.held_force is not None:
            most = float(np.linalg.norm(self.analysis.forces, axis=1).max()) if self.analysis.forces is not None else 0.0
            rows.append(("rotation", f"held against the reference (--free-rotation leaves it free); its reaction "
                                     f"{self.analysis.held_force:.1e} at most, contact forces up to {most:.1e}"))
        rows += trust_rows(self.record.geometry, self.untouched)
        if self.restarts is not None:
            rows.append(self.restarts.row(self._c_of))
        rows += moved_bead_rows(self.moved_beads)
        if self.parameters.protocol == "paper":
            pr = protocol_summary(self.parameters, self.V_i, self.V_conf)
            rows.append(("protocol", pr["note"]))
            rows.append(("c (exact free)", f"{pr['c_exact_free']:.2f} %  (c above: against the free gel after the same steps)"))
        if self.analysis.hertz is not None:
            h = self.analysis.hertz
            rows.append(("Hertz fit", f"a = {h.a:.4g}, d0/R_b = {h.d0:.3g}, R^2 = {h.r_squared:.3f}"))
        rows.append(("wall time", timings_text(self.timings)))
        return format_table(rows, f"hydrogel confine: N_b = {len(self.bead_centers)}, R_b = "
                                  f"{self.parameters.bead_radius:g}, r_sw = {self.parameters.swelling_ratio:g}")


@dataclass
class FreeResult(StagedRun):
    """The unconfined equilibrium alone (:func:`~shapeopt_hydrogel.study.run_free`):
    ``parameters``, ``reference``, ``free`` (the equilibrium), ``record`` (``V_i``,
    ``V_free``, the stage and the timings are its values), ``mesh_stats`` and ``files``."""

    parameters: ConfinementParameters
    reference: object
    free: object
    record: RunRecord
    mesh_stats: dict
    files: list = field(default_factory=list)

    @property
    def stage(self):
        """The free stage's :class:`~.record.StageResult`."""
        return self.stages["free"]

    def summary(self):
        """The JSON-ready summary written to ``summary.json``."""
        p = self.parameters
        record = self.record.to_json()
        return jsonable({
            "parameters": p.as_dict(), "phi0": float(initial_phi(p)), "mesh": self.mesh_stats,
            **entries(record, "V_i", "V_free"), "free_swelling_ratio": self.V_free / self.V_i,
            "expected_swelling_ratio": p.swelling_ratio, "solver": record["solver"],
            "timings": record["timings"], "seed": p.seed, "versions": package_versions(),
        })

    def table(self):
        """The terminal table."""
        rows = [("V_i", f"{self.V_i:.6f}"),
                ("V_free", f"{self.V_free:.6f}  (V/V_i = {self.V_free / self.V_i:.6f}, "
                           f"target r_sw = {self.parameters.swelling_ratio:g})"),
                ("free solve", self.stage.status()),
                ("wall time", timings_text(self.timings))]
        return format_table(rows, f"hydrogel free: r_sw = {self.parameters.swelling_ratio:g}")


# ---------------------------------------------------------------------------------------
# what every summary and table shares
# ---------------------------------------------------------------------------------------
def protocol_summary(params, V_i, V_conf):
    """How the run was solved: ``name`` (equilibrium or paper), and under the paper's protocol
    its ``note`` and ``c_exact_free``, the suppression against the exact free volume
    ``V_i r_sw`` (``c`` itself compares with the free gel relaxed by the same steps, as the
    paper does)."""
    out = {"name": params.protocol, "note": params.protocol_note}
    if params.protocol == "paper":
        out.update(steps=params.steps, stepsize=params.stepsize,
                   c_exact_free=swelling_suppression(V_i, V_i * params.swelling_ratio, V_conf))
    return out


def moved_bead_rows(moved):
    """Terminal-table rows for tethered beads (none for fixed beads)."""
    if not moved:
        return []
    pressure = moved["mean_pressure"]
    shown = "none touch the gel" if pressure is None else f"mean pressure {pressure:.4g} k_B T / nu_s"
    return [("moved beads", f"stiffness {moved['stiffness']:g}: mean |c - c0| = {moved['mean_displacement']:.4g}, "
                            f"{shown}")]


def trust_rows(geometry, untouched):
    """Terminal-table rows for the geometric checks (``{state: summary}``, a record's) and
    the obstacles never touched."""
    rows = []
    for name, g in geometry.items():
        worst = g["deepest_face_over_tolerance"]
        if g.get("held") == "surface":  # no tolerance but the residual's: how deep, as a length
            deepest = g.get("deepest_face")
            detail = "" if deepest is None else f", whole surface held: deepest face {max(deepest, 0.0):.1e} deep"
        else:
            detail = "" if worst is None else f", deepest face at {max(worst, 0.0):.2f} of its chord-error tolerance"
        if g.get("self_intersecting") is False:
            detail += ", no self-intersection"
        rows.append((f"{name} geometry", f"ok ({g['faces_checked']} faces, {g['elements_checked']} elements{detail})"))
    if untouched:
        shown = ", ".join(untouched[:4]) + (f" and {len(untouched) - 4} more" if len(untouched) > 4 else "")
        rows.append(("untouched", f"{len(untouched)} obstacle(s) never touch the gel: {shown}"))
    return rows


def mesh_statistics(mesh, mesh_size=None):
    """Counts, edge lengths and element quality of a tetrahedral mesh (for summary.json)."""
    import shapeopt as so

    edges = mesh.measures(1)
    q = so.meshgen.quality(mesh)
    stats = {
        "vertices": int(mesh.nv),
        "tetrahedra": int(mesh.count(mesh.max_grade)),
        "boundary_vertices": int(len(mesh.boundary(0))),
        "boundary_triangles": int(len(mesh.boundary(mesh.max_grade - 1))),
        "edge_length_min": float(edges.min()),
        "edge_length_mean": float(edges.mean()),
        "edge_length_max": float(edges.max()),
        "min_dihedral_angle": float(q.min_angle),
        "min_radius_ratio": float(q.min_radius_ratio),
    }
    if mesh_size is not None:
        stats["mesh_size"] = float(mesh_size)
    return stats


def package_versions():
    """Versions of Python and the packages a run depends on."""
    from importlib import metadata

    out = {"python": platform.python_version()}
    for name in ("shapeopt", "numpy", "scipy", "mkl", "meshio", "pyvista", "matplotlib", "sympy", "tqdm"):
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


def format_table(rows, title):
    """``(label, text)`` rows under ``title``, labels aligned: a terminal table."""
    width = max(len(k) for k, _ in rows)
    lines = [title, "-" * max(len(title), 40)]
    lines += [f"{k:<{width}}  {v}" for k, v in rows]
    return "\n".join(lines)


def timings_text(timings):
    """The wall times of a run's stages, on one line."""
    return "  ".join(f"{k} {v:.2f}s" for k, v in timings.items())
