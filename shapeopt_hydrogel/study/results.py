"""What the study's runs return: one result type per run, each with ``summary()`` (the
JSON-ready content of ``summary.json``) and ``table()`` (the terminal table), and the
conversions they share."""

import platform
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from ..beads import closest_distance
from .model import initial_phi
from .parameters import ConfinementParameters

__all__ = ["StageResult", "Analysis", "ConfinementResult", "FreeResult", "SweepResult", "SceneResult",
           "mesh_statistics", "package_versions", "jsonable", "format_table", "finite_or_none"]


@dataclass
class StageResult:
    """What one solver stage did.

    Attributes
    ----------
    name : str
        ``free`` or ``confined`` (or a scene's stage name).
    method : str
    converged : bool
    iterations : int
    criterion, message : str
        Why it stopped (a key of ``shapeopt.optimize.result.MESSAGES`` and its sentence).
    energy : float
    n_energy, n_gradient, n_hessian : int
        Evaluations.
    constraint_violation : float
    seconds : float
        Wall time of the stage.
    history : ndarray
        Energy after every accepted iteration (not written to summary.json).
    rejected_trials : int
        Trial steps the optimizer rejected (they left the energy's domain, inverted an
        element, ...), summed over the methods of a ``+``-joined chain.
    force, force_scale : float
        The final projected force (the KKT residual) and what ``gtol`` is relative to.
    gtol : float
        The force test the stage was run to.
    active_contacts : int
        Gel vertices on an obstacle at the end (active one-sided rows).
    min_multiplier : float or None
        Smallest contact multiplier (>= 0: every contact pushes).
    force_history, violation_history, active_history : ndarray
        Per accepted iteration, with ``history`` (written to the history CSV).
    """

    name: str
    method: str
    converged: bool
    iterations: int
    criterion: str
    message: str
    energy: float
    n_energy: int
    n_gradient: int
    n_hessian: int
    constraint_violation: float
    seconds: float
    history: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0))
    rejected_trials: int = 0
    force: float = float("nan")
    force_scale: float = float("nan")
    gtol: float = float("nan")
    active_contacts: int = 0
    min_multiplier: float | None = None
    force_history: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0))
    violation_history: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0))
    active_history: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0, dtype=int))

    @property
    def relative_force(self):
        """``force / force_scale``: what ``gtol`` bounds."""
        return self.force / self.force_scale if self.force_scale > 0 else float("inf")

    def as_dict(self):
        """JSON-ready fields (without the histories), with the relative force."""
        d = asdict(self)
        for key in ("history", "force_history", "violation_history", "active_history"):
            d.pop(key)
        d["relative_force"] = self.relative_force
        return {k: (v.item() if isinstance(v, np.generic) else v) for k, v in d.items()}

    def status(self):
        """One line for a terminal table: iterations, time, converged or not and why, and the
        force residual."""
        flag = "converged" if self.converged else "NOT CONVERGED"
        return (f"{self.iterations} it, {self.seconds:.2f} s, {flag} ({self.criterion}), "
                f"force {self.relative_force:.1e} of its scale")


@dataclass
class Analysis:
    """The measurements of one confined equilibrium (entries not asked for are ``None``).

    Attributes
    ----------
    I1, I3 : ndarray (n_tets,)
        Invariants of the Cauchy–Green tensor of the confined state relative to the free one.
    profiles : dict
        ``{"I1": RadialProfile, "I3": RadialProfile}`` vs normalized radius.
    strain_slice : MeshSlice
        ``tr CG`` on the plane ``z = 0``.
    forces : ndarray (nv, 3)
        Contact forces: minus the gradient of the whole energy at the vertices that touch an
        obstacle (zero elsewhere).
    contacts : ndarray of bool (nv,)
        Those vertices.
    free_surface_force : float
        The largest ``|dE/dx|`` on the rest of the surface: the solve's residual there (zero
        at an exact equilibrium).
    held_force : float
        With the gel's rotation held (``ConfinementParameters.hold_rotation``): the largest
        per-vertex force of the hold's reaction, taken out of the contact forces (the torque
        the mesh's facets exert along the rotations the continuum does not see; None when
        nothing is held).
    tangential_fraction : float
        The share of the contact forces along the obstacles' surfaces (sum of tangential
        magnitudes over the sum of magnitudes): frictionless contacts push along the normal
        of what they touch, so this is 0 but where a vertex touches two beads at once.
    pressure : ContactPressure
    contact_profile : ContactProfile
    hertz : HertzFit
    image : ProjectionImage
    """

    I1: np.ndarray | None = None
    I3: np.ndarray | None = None
    profiles: dict | None = None
    strain_slice: object | None = None
    forces: np.ndarray | None = None
    contacts: np.ndarray | None = None
    free_surface_force: float | None = None
    held_force: float | None = None
    tangential_fraction: float | None = None
    pressure: object | None = None
    contact_profile: object | None = None
    hertz: object | None = None
    image: object | None = None

    def hertz_summary(self):
        """The Hertz fit's parameters as a dict (``None`` without a fit)."""
        h = self.hertz
        if h is None:
            return None
        return {"a": h.a, "d0": h.d0, "r_squared": h.r_squared, "n_points": h.n_points}


class StagedRun:
    """What the run results with ``stages`` share."""

    @property
    def converged(self):
        """Whether every stage converged (its force test held)."""
        return all(st.converged for st in self.stages.values())


@dataclass
class ConfinementResult(StagedRun):
    """Everything one confined-bead run produced.

    Attributes
    ----------
    parameters : ConfinementParameters
    reference, free, confined : shapeopt.Mesh
        The initial ball and the two equilibria (same topology).
    bead_centers : ndarray (N_b, 3)
    V_i, V_free, V_conf : float
        Volumes of the reference, free and confined states.
    c : float
        Swelling suppression in percent.
    stages : dict
        ``{"free": StageResult, "confined": StageResult}``.
    timings : dict
        Wall seconds per stage (mesh, beads, free, confined, analysis, output, total).
    analysis : Analysis
    mesh_stats : dict
    files : list of Path
        Files written (empty without ``out_dir``).
    moved_beads : dict
        For tethered beads (``bead_stiffness``): where they were placed, their displacements,
        the gel's force on each, contact areas and pressures (empty for fixed beads);
        ``bead_centers`` are then the solved centres.
    restarts : RestartCheck, optional
        The restarts that checked the confined answer (``parameters.restarts``; None
        without): their verdict, and whether a lower equilibrium became the answer.
    """

    parameters: ConfinementParameters
    reference: object
    free: object
    confined: object
    bead_centers: np.ndarray
    V_i: float
    V_free: float
    V_conf: float
    c: float
    stages: dict
    timings: dict
    analysis: Analysis
    mesh_stats: dict
    files: list = field(default_factory=list)
    geometry: dict = field(default_factory=dict)
    untouched: list = field(default_factory=list)
    moved_beads: dict = field(default_factory=dict)
    restarts: object | None = None

    def _c_of(self, volume):
        from .analyze import swelling_suppression

        return swelling_suppression(self.V_i, self.V_free, volume)

    @property
    def closest_bead_distance(self):
        """Smallest distance between two bead centres (< 2 R_b: neighbouring beads overlap)."""
        return closest_distance(self.bead_centers)

    def summary(self):
        """The JSON-ready summary written to ``summary.json``."""
        p = self.parameters
        a = self.analysis
        out = {
            "parameters": p.as_dict(),
            "phi0": float(initial_phi(p)),
            "mesh": self.mesh_stats,
            "V_i": self.V_i, "V_free": self.V_free, "V_conf": self.V_conf,
            "free_swelling_ratio": self.V_free / self.V_i, "confined_swelling_ratio": self.V_conf / self.V_i,
            "c": self.c,
            "beads": {"count": int(len(self.bead_centers)), "radius": p.bead_radius,
                      "shell_radius": p.gel_radius + p.bead_radius,
                      "closest_distance": finite_or_none(self.closest_bead_distance),
                      "overlapping": bool(self.closest_bead_distance < 2 * p.bead_radius),
                      "centers": self.bead_centers.tolist(), **self.moved_beads},
            "solver": {k: v.as_dict() for k, v in self.stages.items()},
            **trust_summary(self.stages, self.geometry, self.untouched),
            "protocol": protocol_summary(p, self.V_i, self.V_conf),
            "timings": self.timings,
            "seed": p.seed,
            "versions": package_versions(),
        }
        if self.restarts is not None:
            out["restarts"] = self.restarts.summary(self._c_of)
        if a.I1 is not None:
            out["strain"] = {"I1_mean": float(np.mean(a.I1)), "I3_mean": float(np.mean(a.I3)),
                             "I1_max": float(np.max(a.I1)), "I3_min": float(np.min(a.I3))}
        if a.forces is not None:
            out["contact"] = {"max_force": float(np.linalg.norm(a.forces, axis=1).max()),
                              "max_pressure": float(np.max(a.pressure.magnitude)),
                              "contact_vertices": int(np.count_nonzero(a.contacts)),
                              "free_surface_force_max": a.free_surface_force,
                              "held_rotation_force_max": a.held_force,
                              "tangential_fraction": a.tangential_fraction}
        if a.hertz is not None:
            out["hertz"] = a.hertz_summary()
        return jsonable(out)

    def table(self):
        """The terminal table: volumes, suppression, iterations and timings."""
        rows = [("V_i", f"{self.V_i:.6f}"),
                ("V_free", f"{self.V_free:.6f}  (V/V_i = {self.V_free / self.V_i:.4f})"),
                ("V_conf", f"{self.V_conf:.6f}  (V/V_i = {self.V_conf / self.V_i:.4f})"),
                ("c", f"{self.c:.2f} %"),
                ("closest beads", f"{self.closest_bead_distance:.4f}  (2 R_b = {2 * self.parameters.bead_radius:g})")]
        rows += [(f"{name} solve", st.status()) for name, st in self.stages.items()]
        if self.analysis.held_force is not None:
            most = float(np.linalg.norm(self.analysis.forces, axis=1).max()) if self.analysis.forces is not None else 0.0
            rows.append(("rotation", f"held against the reference (--free-rotation leaves it free); its reaction "
                                     f"{self.analysis.held_force:.1e} at most, contact forces up to {most:.1e}"))
        rows += trust_rows(self.geometry, self.untouched)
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
        rows.append(("wall time", _timings_text(self.timings)))
        return format_table(rows, f"hydrogel confine: N_b = {len(self.bead_centers)}, R_b = "
                                  f"{self.parameters.bead_radius:g}, r_sw = {self.parameters.swelling_ratio:g}")


@dataclass
class FreeResult:
    """The unconfined equilibrium alone (:func:`~shapeopt_hydrogel.study.run_free`)."""

    parameters: ConfinementParameters
    reference: object
    free: object
    V_i: float
    V_free: float
    stage: StageResult
    timings: dict
    mesh_stats: dict
    files: list = field(default_factory=list)

    def summary(self):
        """The JSON-ready summary written to ``summary.json``."""
        p = self.parameters
        return jsonable({
            "parameters": p.as_dict(), "phi0": float(initial_phi(p)), "mesh": self.mesh_stats,
            "V_i": self.V_i, "V_free": self.V_free, "free_swelling_ratio": self.V_free / self.V_i,
            "expected_swelling_ratio": p.swelling_ratio, "solver": {"free": self.stage.as_dict()},
            "timings": self.timings, "seed": p.seed, "versions": package_versions(),
        })

    def table(self):
        """The terminal table."""
        rows = [("V_i", f"{self.V_i:.6f}"),
                ("V_free", f"{self.V_free:.6f}  (V/V_i = {self.V_free / self.V_i:.6f}, "
                           f"target r_sw = {self.parameters.swelling_ratio:g})"),
                ("free solve", self.stage.status()),
                ("wall time", _timings_text(self.timings))]
        return format_table(rows, f"hydrogel free: r_sw = {self.parameters.swelling_ratio:g}")


@dataclass
class SweepResult:
    """Swelling suppression against the number of beads
    (:func:`~shapeopt_hydrogel.study.run_sweep`, Fig. 3G).

    ``rows`` holds one dict per ``N_b``: ``beads, c, V_conf, converged, iterations, seconds,
    closest_distance``.
    """

    parameters: ConfinementParameters
    V_i: float
    V_free: float
    free_stage: StageResult
    rows: list
    seconds: float
    files: list = field(default_factory=list)
    mesh_stats: dict | None = None

    @property
    def bead_counts(self):
        return np.array([r["beads"] for r in self.rows])

    @property
    def c(self):
        """Swelling suppression per point (NaN where the point failed its checks)."""
        return np.array([np.nan if r["c"] is None else r["c"] for r in self.rows], dtype=float)

    def summary(self):
        """The JSON-ready summary written to ``summary.json``."""
        return jsonable({
            "parameters": self.parameters.as_dict(), "bead_counts": [r["beads"] for r in self.rows],
            "V_i": self.V_i, "V_free": self.V_free, "free_solver": self.free_stage.as_dict(), "rows": self.rows,
            "seconds": self.seconds, "mesh": self.mesh_stats, "versions": package_versions()})

    def table(self):
        """The terminal table."""
        def row(r):
            if r["criterion"] == "geometry":
                return f"FAILED its geometric checks ({r['seconds']:.1f} s)"
            flag = "" if r["converged"] else f"  NOT CONVERGED ({r['criterion']})"
            return (f"c = {r['c']:6.2f} %   V_conf/V_i = {r['V_conf'] / self.V_i:.4f}   {r['iterations']} it  "
                    f"{r['seconds']:.1f} s{flag}")

        rows = [(f"N_b = {r['beads']}", row(r)) for r in self.rows]
        rows.append(("wall time", f"{self.seconds:.1f} s"))
        p = self.parameters
        return format_table(rows, f"hydrogel sweep: R_b = {p.bead_radius:g}, r_sw = {p.swelling_ratio:g}, "
                                  f"V_free/V_i = {self.V_free / self.V_i:.4f}")


@dataclass
class SceneResult(StagedRun):
    """What :func:`~shapeopt_hydrogel.scene.run_scene` produced.

    Attributes
    ----------
    scene : shapeopt_hydrogel.scene.Scene
    out_dir : Path
    reference, free, confined : shapeopt.Mesh
        ``free`` is ``None`` unless the scene asked for the free reference state.
    bead_centers : ndarray or None
    V_i, V_free, V_conf : float (``V_free`` None without a free state)
    c : float or None
        Swelling suppression (percent) when the free state was computed.
    stages : dict of StageResult
    analysis : Analysis
    timings : dict
    files : list of Path
    built : dict
        What the scene built: energies, constraints, phi0, network.
    """

    scene: object
    out_dir: Path
    reference: object
    free: object
    confined: object
    bead_centers: object
    V_i: float
    V_free: object
    V_conf: float
    c: object
    stages: dict
    analysis: object
    timings: dict
    files: list = field(default_factory=list)
    built: dict = field(default_factory=dict)
    geometry: dict = field(default_factory=dict)
    untouched: list = field(default_factory=list)
    moved_beads: dict = field(default_factory=dict)

    def summary(self):
        """The JSON-ready summary written to ``summary.json``."""
        out = {"scene": self.scene.data, "scene_file": str(self.scene.path) if self.scene.path else None,
               "built": self.built, "mesh": mesh_statistics(self.reference),
               "V_i": self.V_i, "V_free": self.V_free, "V_conf": self.V_conf, "c": self.c,
               "solver": {k: v.as_dict() for k, v in self.stages.items()},
               **trust_summary(self.stages, self.geometry, self.untouched),
               "timings": self.timings, "versions": package_versions()}
        if self.bead_centers is not None:
            out["beads"] = {"centers": self.bead_centers, "closest_distance": closest_distance(self.bead_centers),
                            **self.moved_beads}
        if self.analysis.hertz is not None:
            out["hertz"] = self.analysis.hertz_summary()
        return jsonable(out)

    def table(self):
        """The terminal table."""
        rows = [("V_i", f"{self.V_i:.6f}")]
        if self.V_free is not None:
            rows.append(("V_free", f"{self.V_free:.6f}  (V/V_i = {self.V_free / self.V_i:.4f})"))
        rows.append(("V_conf", f"{self.V_conf:.6f}  (V/V_i = {self.V_conf / self.V_i:.4f})"))
        if self.c is not None:
            rows.append(("c", f"{self.c:.2f} %"))
        rows += [(f"{name} solve", st.status()) for name, st in self.stages.items()]
        rows += trust_rows(self.geometry, self.untouched)
        rows += moved_bead_rows(self.moved_beads)
        rows.append(("wall time", _timings_text(self.timings)))
        return format_table(rows, f"hydrogel run: {self.scene.name}")


# ---------------------------------------------------------------------------------------
# what every summary and table shares
# ---------------------------------------------------------------------------------------
def geometry_summary(report):
    """The summary.json entry of a :class:`~shapeopt_hydrogel.analysis.GeometryReport`: what
    was checked and how close the deepest face came to its tolerance (the per-obstacle
    details stay in the report)."""
    depths = [(c.depth / c.tolerance, c.label) for c in report.obstacles
              if c.depth is not None and c.tolerance and c.tolerance > 0]
    worst, where = max(depths) if depths else (None, None)
    return {"ok": report.ok, "problems": list(report.problems), "faces_checked": int(report.faces_checked),
            "elements_checked": int(report.elements_checked), "faces_beyond_tolerance": int(report.faces_beyond),
            "deepest_face_over_tolerance": None if worst is None else finite_or_none(worst),
            "deepest_at": where, "centers_inside": len(report.centers_inside),
            "inverted": None if report.inverted is None else len(report.inverted),
            "degenerate": len(report.degenerate)}


def protocol_summary(params, V_i, V_conf):
    """How the run was solved: ``name`` (equilibrium or paper), and under the paper's protocol
    its ``note`` and ``c_exact_free``, the suppression against the exact free volume
    ``V_i r_sw`` (``c`` itself compares with the free gel relaxed by the same steps, as the
    paper does)."""
    out = {"name": params.protocol, "note": params.protocol_note}
    if params.protocol == "paper":
        from .analyze import swelling_suppression

        out.update(steps=params.steps, stepsize=params.stepsize,
                   c_exact_free=swelling_suppression(V_i, V_i * params.swelling_ratio, V_conf))
    return out


def trust_summary(stages, geometry, untouched):
    """What summary.json says about whether to trust a run: converged or not (and why), the
    geometric checks of each state, the obstacles the gel never touched."""
    not_converged = {k: f"{st.criterion}: {st.message}" for k, st in stages.items() if not st.converged}
    return {"converged": not not_converged, "not_converged": not_converged,
            "geometry": {k: geometry_summary(r) for k, r in geometry.items()},
            "untouched_obstacles": list(untouched)}


def moved_bead_rows(moved):
    """Terminal-table rows for tethered beads (none for fixed beads)."""
    if not moved:
        return []
    pressure = moved["mean_pressure"]
    shown = "none touch the gel" if pressure is None else f"mean pressure {pressure:.4g} k_B T / nu_s"
    return [("moved beads", f"stiffness {moved['stiffness']:g}: mean |c - c0| = {moved['mean_displacement']:.4g}, "
                            f"{shown}")]


def trust_rows(geometry, untouched):
    """Terminal-table rows for the geometric checks and the obstacles never touched."""
    rows = []
    for name, report in geometry.items():
        g = geometry_summary(report)
        worst = g["deepest_face_over_tolerance"]
        detail = "" if worst is None else f", deepest face at {max(worst, 0.0):.2f} of its chord-error tolerance"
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


def finite_or_none(x):
    """``float(x)``, or ``None`` for an infinite or NaN ``x`` (JSON has neither)."""
    return float(x) if np.isfinite(x) else None


def jsonable(obj):
    """``obj`` with numpy arrays and scalars, paths and tuples turned into JSON types (and
    non-finite floats into ``None``)."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, np.generic):
        return jsonable(obj.item())
    if isinstance(obj, float) and not np.isfinite(obj):
        return None
    if isinstance(obj, Path):
        return str(obj)
    return obj


def format_table(rows, title):
    """``(label, text)`` rows under ``title``, labels aligned: a terminal table."""
    width = max(len(k) for k, _ in rows)
    lines = [title, "-" * max(len(title), 40)]
    lines += [f"{k:<{width}}  {v}" for k, v in rows]
    return "\n".join(lines)


def _timings_text(timings):
    return "  ".join(f"{k} {v:.2f}s" for k, v in timings.items())
