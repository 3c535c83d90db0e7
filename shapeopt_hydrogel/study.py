"""The confined-bead study of the paper's section 3 as a public API.

One call reproduces the paper's protocol for ``(N_b, R_b, r_sw)``::

    from shapeopt_hydrogel.study import ConfinementParameters, run_confinement
    result = run_confinement(ConfinementParameters(beads=20, bead_radius=0.7), out_dir="results")
    print(result.c, result.table())

Stages, each timed and (optionally) shown as a progress bar on stderr:

1. **mesh**: a tetrahedral ball of radius ``gel_radius`` (``so.meshgen.ball``), the reference
   state, with ``phi0`` chosen so that free swelling multiplies its volume by ``r_sw``;
2. **beads**: ``N_b`` centres on the shell ``|c| = R + R_b`` from a seeded Thomson problem
   (:func:`~shapeopt_hydrogel.place_beads`);
3. **free**: the unconfined equilibrium (the Flory–Rehner gel alone);
4. **confined**: the equilibrium with the beads as one one-sided constraint
   (:class:`~shapeopt_hydrogel.Beads`: a KD-tree finds each vertex's nearest bead) acting on
   the boundary vertices only, started again from the reference ball, so both equilibria
   share the mesh topology;
5. **analysis**: swelling suppression ``c = (dV_free - dV_conf) / dV_free * 100`` with
   ``dV = V - V_i``; Cauchy–Green strain of the confined state relative to the free one, its
   invariants ``I1 = tr CG`` and ``I3 = det CG``, their angular averages and an x–y slice;
   contact forces (``-dE/dx`` at boundary vertices), pressure profile vs ``d / R_b`` and its
   Hertz fit; the simulated camera image; and the files (``summary.json``, VTU meshes, CSV
   tables, PNG figures) when ``out_dir`` is given.

:func:`run_free` runs stages 1 and 3 alone, :func:`run_sweep` the suppression curve
``c(N_b)`` (the paper's Fig. 3G) with the free equilibrium computed once.
"""

import csv
import json
import os
import platform
import time
import warnings
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path

import numpy as np

from shapeopt.errors import ParameterError, ShapeOptWarning

from .progress import StageProgress

__all__ = [
    "DEFAULT_MESH_SIZE", "FIGURES", "ConfinementParameters", "StageResult", "ConfinementResult",
    "FreeResult", "SweepResult", "swelling_suppression", "closest_distance", "mesh_statistics",
    "reference_ball", "gel_functional", "solve_equilibrium", "confine", "analyze",
    "write_outputs", "run_confinement", "run_free", "run_sweep", "package_versions",
]

#: The default edge length of the generated ball (chosen so ``hydrogel confine`` with its
#: defaults finishes in well under a minute; see docs/study.md for the measurements).
DEFAULT_MESH_SIZE = 0.2
NETWORKS = ("neo-hookean", "isotropic")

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

_METHODS = ("newton", "lbfgs", "conjugate_gradient", "linesearch", "relax")


@dataclass
class ConfinementParameters:
    """Every parameter of one confined-bead run (the defaults are the paper's Fig. 3 case).

    Attributes
    ----------
    beads : int
        Number of beads ``N_b`` (0: no confinement).
    bead_radius : float
        ``R_b`` in units of the initial gel radius.
    swelling_ratio : float
        ``r_sw = V_free / V_i`` of the unconfined gel; sets ``phi0``.
    chi, phi_ref, elastic : float
        Flory–Rehner parameters (paper: 0.499, 0.0359465, 1).
    gel_radius : float
        Radius ``R`` of the initial (reference) ball.
    mesh_size : float
        Target edge length ``h`` of the generated ball.
    surface_mesh_size : float, optional
        Edge length on its sphere (default ``so.meshgen.ball``'s ``min(h, 0.18 R)``).
    method : str
        Optimizer for both equilibria: ``newton`` (default), ``lbfgs``,
        ``conjugate_gradient``, ``linesearch`` or ``relax``; several separated by ``+`` run in
        turn (e.g. ``lbfgs+newton``).
    max_iterations : int
        Iteration cap of each optimizer call.
    etol, ctol : float
        Convergence tolerances: relative energy change, constraint residual.
    seed : int
        Seed of the bead placement and of the mesh generator.
    image_resolution : int
        Voxels across the simulated image.
    network : str
        ``"neo-hookean"`` (default): the Flory–Rehner network also resists shear
        (:class:`~shapeopt_hydrogel.shear.NetworkShear`, zero for pure swelling, so free
        swelling is unchanged).  ``"isotropic"``: the paper's energy exactly, which depends
        on element volumes only; a confined gel then has no shear stiffness, its mesh distorts
        without resistance and its optimization is ill-posed (see ``docs/study.md``).
    """

    beads: int = 20
    bead_radius: float = 0.7
    swelling_ratio: float = 3.0
    chi: float = 0.499
    phi_ref: float = 0.0359465
    elastic: float = 1.0
    gel_radius: float = 1.0
    mesh_size: float = DEFAULT_MESH_SIZE
    surface_mesh_size: float = None
    method: str = "newton"
    max_iterations: int = 500
    etol: float = 1e-10
    ctol: float = 1e-10
    seed: int = 0
    image_resolution: int = 128
    network: str = "neo-hookean"

    def __post_init__(self):
        self.validate()

    def validate(self):
        """Raise :class:`~shapeopt.errors.ParameterError` naming the first bad parameter."""
        def number(name, low=None, low_open=True, integer=False):
            value = getattr(self, name)
            ok = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)
            if ok and integer:
                ok = float(value).is_integer()
            if ok:
                ok = bool(np.isfinite(value)) and (low is None or (value > low if low_open else value >= low))
            if not ok:
                kind = "an integer" if integer else "a finite number"
                bound = "" if low is None else f" {'>' if low_open else '>='} {low}"
                raise ParameterError(f"parameter {name} must be {kind}{bound}, got {value!r}")

        if self.surface_mesh_size is not None:
            number("surface_mesh_size", 0.0)
        number("beads", 0, low_open=False, integer=True)
        for name in ("bead_radius", "gel_radius", "mesh_size", "phi_ref", "etol", "ctol"):
            number(name, 0.0)
        number("swelling_ratio", 1.0)
        number("chi")
        number("elastic", 0.0)
        number("max_iterations", 1, low_open=False, integer=True)
        number("seed", 0, low_open=False, integer=True)
        number("image_resolution", 8, low_open=False, integer=True)
        if self.network not in NETWORKS:
            raise ParameterError(f"parameter network must be one of {', '.join(NETWORKS)}, got {self.network!r}")
        if not isinstance(self.method, str) or not all(m in _METHODS for m in self.method.split("+")):
            raise ParameterError(f"parameter method must be one of {', '.join(_METHODS)} (or several joined by '+'), "
                                 f"got {self.method!r}")

    def as_dict(self):
        """The parameters as a plain dict (JSON-ready)."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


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
        Trial steps that left the energy's domain and were rejected by the optimizer
        (the warnings they raised are counted here instead of printed).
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

    def as_dict(self):
        """JSON-ready fields (without the history)."""
        d = asdict(self)
        d.pop("history")
        return {k: (v.item() if isinstance(v, np.generic) else v) for k, v in d.items()}


def swelling_suppression(V_i, V_free, V_conf):
    """The paper's ``c = (dV_free - dV_conf) / dV_free * 100`` with ``dV = V - V_i`` (percent)."""
    dV_free = V_free - V_i
    if not dV_free > 0:
        raise ParameterError(f"swelling suppression needs a gel that swells freely (V_free - V_i = {dV_free:g} <= 0)")
    return float((dV_free - (V_conf - V_i)) / dV_free * 100.0)


def closest_distance(centers):
    """Smallest distance between two of the ``centers`` (inf for fewer than two)."""
    C = np.asarray(centers, dtype=float)
    if C.shape[0] < 2:
        return float("inf")
    from scipy.spatial import cKDTree

    d, _ = cKDTree(C).query(C, k=2)
    return float(d[:, 1].min())


def mesh_statistics(mesh, mesh_size=None):
    """Counts and edge lengths of a tetrahedral mesh (for summary.json)."""
    edges = mesh.measures(1)
    stats = {
        "vertices": int(mesh.nv),
        "tetrahedra": int(mesh.count(mesh.max_grade)),
        "boundary_vertices": int(len(mesh.boundary(0))),
        "boundary_triangles": int(len(mesh.boundary(mesh.max_grade - 1))),
        "edge_length_min": float(edges.min()),
        "edge_length_mean": float(edges.mean()),
        "edge_length_max": float(edges.max()),
    }
    if mesh_size is not None:
        stats["mesh_size"] = float(mesh_size)
    return stats


def package_versions():
    """Versions of Python and the packages a run depends on."""
    from importlib import metadata

    out = {"python": platform.python_version()}
    for name in ("shapeopt", "numpy", "scipy", "meshio", "pyvista", "matplotlib", "sympy", "tqdm"):
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


def reference_ball(params):
    """The reference (initial) gel: ``so.meshgen.ball(R, h)`` for the parameters."""
    import shapeopt as so

    return so.meshgen.ball(radius=params.gel_radius, h=params.mesh_size, seed=params.seed,
                          surface_h=params.surface_mesh_size)


def gel_functional(reference, params):
    """The Flory–Rehner gel of ``params`` on ``reference``, with ``phi0`` giving ``r_sw``."""
    from .hydrogel import Hydrogel, phi0_for_swelling_ratio

    phi0 = phi0_for_swelling_ratio(params.swelling_ratio, chi=params.chi, phi_ref=params.phi_ref,
                                   elastic=params.elastic)
    return Hydrogel.flory_rehner(reference, chi=params.chi, phi_initial=phi0, phi_ref=params.phi_ref,
                                 elastic=params.elastic)


def network_energies(gel, params):
    """The energies besides ``gel`` that ``params.network`` asks for, as ``(functional,
    prefactor)`` pairs: the network's shear stiffness for ``"neo-hookean"``."""
    if params.network == "neo-hookean":
        from .shear import NetworkShear

        return [(NetworkShear.for_gel(gel), 1.0)]
    return []


def solve_equilibrium(problem, mesh, name, method="newton", max_iterations=500, etol=1e-10, ctol=1e-10,
                      progress=True):
    """Minimize ``problem`` over the vertices of ``mesh`` (in place) and report the stage.

    ``method`` is an optimizer method name or several joined by ``+`` (run in turn, each with
    ``max_iterations``).  Warnings from trial steps that left the energy's domain (which the
    optimizer rejects) are counted in :attr:`StageResult.rejected_trials`, not printed.
    """
    import shapeopt as so

    opt = so.ShapeOptimizer(problem, mesh)
    opt.quiet = True
    opt.etol = etol
    opt.ctol = ctol
    methods = method.split("+")
    histories, results = [], []
    with StageProgress(name, max_iterations * len(methods), progress) as bar:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", ShapeOptWarning)
            for m in methods:
                res = getattr(opt, m)(max_iterations, callback=bar.callback)
                results.append(res)
                histories.append(np.asarray(res.history, dtype=float)[(1 if histories else 0):])
    rejected = sum(1 for w in caught if "outside the energy's domain" in str(w.message))
    for w in caught:  # anything else is news to the user
        if "outside the energy's domain" not in str(w.message):
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    last = results[-1]
    return StageResult(
        name=name, method="+".join(r.method for r in results), converged=bool(last.converged),
        iterations=int(sum(r.iterations for r in results)), criterion=last.criterion, message=last.message,
        energy=float(last.energy), n_energy=int(sum(r.n_energy for r in results)),
        n_gradient=int(sum(r.n_gradient for r in results)), n_hessian=int(sum(r.n_hessian for r in results)),
        constraint_violation=float(last.constraint_violation), seconds=bar.seconds,
        history=np.concatenate(histories), rejected_trials=rejected,
    )


def confine(reference, gel, obstacles, name="confined", progress=True, extra_energies=(), **solver):
    """The equilibrium of ``gel`` (plus ``extra_energies``: ``(functional, prefactor)``
    pairs) with each obstacle a one-sided constraint on the boundary vertices, started from
    ``reference``.  Returns ``(mesh, StageResult)``."""
    import shapeopt as so

    mesh = reference.copy()
    problem = so.OptimizationProblem(mesh)
    problem.add_energy(gel)
    for functional, prefactor in extra_energies:
        problem.add_energy(functional, prefactor=prefactor)
    if obstacles:
        boundary = so.Selection(mesh, boundary=True)
        for obstacle in obstacles:
            problem.add_local_constraint(obstacle, selection=boundary, onesided=True)
    return mesh, solve_equilibrium(problem, mesh, name, progress=progress, **solver)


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
        Contact forces ``-dE/dx`` on the boundary vertices of the confined state.
    pressure : ContactPressure
    contact_profile : ContactProfile
    hertz : HertzFit
    image : ProjectionImage
    """

    I1: np.ndarray = None
    I3: np.ndarray = None
    profiles: dict = None
    strain_slice: object = None
    forces: np.ndarray = None
    pressure: object = None
    contact_profile: object = None
    hertz: object = None
    image: object = None


def analyze(free, confined, gel, bead_centers=None, bead_radius=None, outputs=OUTPUTS, image_resolution=128):
    """Compute the analyses that ``outputs`` need (all by default) and return an :class:`Analysis`.

    ``free`` may be ``None`` (no strain analysis then).  Strain needs ``free``; the contact
    profile and Hertz fit need beads.
    """
    from . import analysis as an

    want = set(outputs)
    out = Analysis()
    if free is not None and want & {"meshes", "slice", "profiles", "summary"}:
        inv = an.strain_invariants(free, confined)
        out.I1, out.I3 = inv.I1, inv.I3
        if want & {"profiles", "summary"}:
            centres = an.element_centroids(confined)
            w = confined.measures()
            centre = an.gel_centroid(confined)
            out.profiles = {q: an.radial_profile(v, centres, center=centre, bins=20, weights=w)
                            for q, v in (("I1", inv.I1), ("I3", inv.I3))}
        if "slice" in want:
            out.strain_slice = an.slice_elements(confined, inv.I1, axis="z", offset=0.0)
    if want & {"meshes", "forces", "contact", "summary"}:
        out.forces = an.contact_forces(gel, confined)
        out.pressure = an.contact_pressure(out.forces, confined)
        if bead_centers is not None and len(bead_centers) and want & {"contact", "summary"}:
            out.contact_profile = an.contact_profile(confined, out.pressure.magnitude, bead_centers, bead_radius)
            ok = np.isfinite(out.contact_profile.mean)
            if np.count_nonzero(ok) >= 3:
                try:
                    out.hertz = an.fit_hertz(out.contact_profile.d, out.contact_profile.mean)
                except (RuntimeError, ValueError, ParameterError):
                    out.hertz = None  # too few contacts for a fit: reported as null
    if "image" in want:
        out.image = an.projection_image(confined, axis="z", resolution=image_resolution)
    return out


@dataclass
class ConfinementResult:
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
            "phi0": float(_phi0(p)),
            "mesh": self.mesh_stats,
            "V_i": self.V_i, "V_free": self.V_free, "V_conf": self.V_conf,
            "free_swelling_ratio": self.V_free / self.V_i, "confined_swelling_ratio": self.V_conf / self.V_i,
            "c": self.c,
            "beads": {"count": int(len(self.bead_centers)), "radius": p.bead_radius,
                      "shell_radius": p.gel_radius + p.bead_radius,
                      "closest_distance": _finite_or_none(self.closest_bead_distance),
                      "overlapping": bool(self.closest_bead_distance < 2 * p.bead_radius),
                      "centers": self.bead_centers.tolist()},
            "solver": {k: v.as_dict() for k, v in self.stages.items()},
            "timings": self.timings,
            "seed": p.seed,
            "versions": package_versions(),
        }
        if a.I1 is not None:
            out["strain"] = {"I1_mean": float(np.mean(a.I1)), "I3_mean": float(np.mean(a.I3)),
                             "I1_max": float(np.max(a.I1)), "I3_min": float(np.min(a.I3))}
        if a.forces is not None:
            out["contact"] = {"max_force": float(np.linalg.norm(a.forces, axis=1).max()),
                              "max_pressure": float(np.max(a.pressure.magnitude))}
        if a.hertz is not None:
            out["hertz"] = {"a": a.hertz.a, "d0": a.hertz.d0, "r_squared": a.hertz.r_squared,
                            "n_points": a.hertz.n_points}
        return _jsonable(out)

    def table(self):
        """The terminal table: volumes, suppression, iterations and timings."""
        rows = [("V_i", f"{self.V_i:.6f}"),
                ("V_free", f"{self.V_free:.6f}  (V/V_i = {self.V_free / self.V_i:.4f})"),
                ("V_conf", f"{self.V_conf:.6f}  (V/V_i = {self.V_conf / self.V_i:.4f})"),
                ("c", f"{self.c:.2f} %"),
                ("closest beads", f"{self.closest_bead_distance:.4f}  (2 R_b = {2 * self.parameters.bead_radius:g})")]
        for name, st in self.stages.items():
            flag = "converged" if st.converged else "NOT converged"
            rows.append((f"{name} solve", f"{st.iterations} it, {st.seconds:.2f} s, {flag} ({st.criterion})"))
        if self.analysis.hertz is not None:
            h = self.analysis.hertz
            rows.append(("Hertz fit", f"a = {h.a:.4g}, d0/R_b = {h.d0:.3g}, R^2 = {h.r_squared:.3f}"))
        rows.append(("wall time", "  ".join(f"{k} {v:.2f}s" for k, v in self.timings.items())))
        return _format_table(rows, f"hydrogel confine: N_b = {len(self.bead_centers)}, R_b = "
                                   f"{self.parameters.bead_radius:g}, r_sw = {self.parameters.swelling_ratio:g}")


@dataclass
class FreeResult:
    """The unconfined equilibrium alone (:func:`run_free`)."""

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
        return _jsonable({
            "parameters": p.as_dict(), "phi0": float(_phi0(p)), "mesh": self.mesh_stats,
            "V_i": self.V_i, "V_free": self.V_free, "free_swelling_ratio": self.V_free / self.V_i,
            "expected_swelling_ratio": p.swelling_ratio, "solver": {"free": self.stage.as_dict()},
            "timings": self.timings, "seed": p.seed, "versions": package_versions(),
        })

    def table(self):
        """The terminal table."""
        st = self.stage
        rows = [("V_i", f"{self.V_i:.6f}"),
                ("V_free", f"{self.V_free:.6f}  (V/V_i = {self.V_free / self.V_i:.6f}, "
                           f"target r_sw = {self.parameters.swelling_ratio:g})"),
                ("free solve", f"{st.iterations} it, {st.seconds:.2f} s, "
                               f"{'converged' if st.converged else 'NOT converged'} ({st.criterion})"),
                ("wall time", "  ".join(f"{k} {v:.2f}s" for k, v in self.timings.items()))]
        return _format_table(rows, f"hydrogel free: r_sw = {self.parameters.swelling_ratio:g}")


@dataclass
class SweepResult:
    """Swelling suppression against the number of beads (:func:`run_sweep`, Fig. 3G).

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

    @property
    def bead_counts(self):
        return np.array([r["beads"] for r in self.rows])

    @property
    def c(self):
        return np.array([r["c"] for r in self.rows])

    def table(self):
        """The terminal table."""
        rows = [(f"N_b = {r['beads']}", f"c = {r['c']:6.2f} %   V_conf/V_i = {r['V_conf'] / self.V_i:.4f}   "
                                         f"{r['iterations']} it  {r['seconds']:.1f} s"
                                         f"{'' if r['converged'] else '  NOT converged'}") for r in self.rows]
        rows.append(("wall time", f"{self.seconds:.1f} s"))
        return _format_table(rows, f"hydrogel sweep: R_b = {self.parameters.bead_radius:g}, "
                                   f"r_sw = {self.parameters.swelling_ratio:g}, V_free/V_i = {self.V_free / self.V_i:.4f}")


# ---------------------------------------------------------------------------------------
# helpers
# ---------------------------------------------------------------------------------------
def _phi0(params):
    from .hydrogel import phi0_for_swelling_ratio

    return phi0_for_swelling_ratio(params.swelling_ratio, chi=params.chi, phi_ref=params.phi_ref,
                                   elastic=params.elastic)


def _finite_or_none(x):
    return float(x) if np.isfinite(x) else None


def _jsonable(obj):
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, np.generic):
        return _jsonable(obj.item())
    if isinstance(obj, float) and not np.isfinite(obj):
        return None
    if isinstance(obj, Path):
        return str(obj)
    return obj


def _format_table(rows, title):
    width = max(len(k) for k, _ in rows)
    lines = [title, "-" * max(len(title), 40)]
    lines += [f"{k:<{width}}  {v}" for k, v in rows]
    return "\n".join(lines)


def _write_csv(path, header, columns):
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        for row in zip(*columns):
            w.writerow([repr(float(v)) if isinstance(v, (float, np.floating)) else v for v in row])
    return Path(path)


def _write_json(path, data):
    Path(path).write_text(json.dumps(data, indent=2) + "\n")
    return Path(path)


def _write_mesh(path, mesh, **data):
    import shapeopt as so

    so.write(path, mesh, **data)
    return Path(path)


def _cell_data(gel, mesh, I1, I3):
    data = {"phi": gel.element_phi(mesh), "element_energy": gel.integrand(mesh)}
    if I1 is not None:
        data["I1"] = I1
        data["I3"] = I3
    return data


def write_outputs(out_dir, outputs, gel, free, confined, bead_centers, bead_radius, analysis,
                  summary=None, history=None, label=None):
    """Write the requested ``outputs`` (names in :data:`OUTPUTS`) into ``out_dir``.

    ``free`` may be ``None``; ``confined`` is the constrained equilibrium.  Returns the paths.
    """
    import shapeopt as so
    from . import analysis as an

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    want = set(outputs)
    files = []
    a = analysis
    label = label or f"N_b = {0 if bead_centers is None else len(bead_centers)}"
    has_beads = bead_centers is not None and len(bead_centers) > 0
    if "meshes" in want:
        if free is not None:
            ones = np.ones(free.count(free.max_grade))
            files.append(_write_mesh(out / "free.vtu", free, cell_data=_cell_data(gel, free, 3.0 * ones, ones),
                                  point_data={"contact_force": an.contact_forces(gel, free)}))
        files.append(_write_mesh(out / "confined.vtu", confined, cell_data=_cell_data(gel, confined, a.I1, a.I3),
                              point_data={"contact_force": a.forces}))
    if "beads" in want and has_beads:
        C = np.asarray(bead_centers, dtype=float)
        files.append(_write_mesh(out / "beads.vtu", so.Mesh(C),
                              point_data={"radius": np.full(len(C), float(bead_radius))}))
    if "history" in want and history:
        for name, st in history.items():
            files.append(_write_csv(out / f"history_{name}.csv", ["iteration", "energy"],
                                    [np.arange(len(st.history)), st.history]))
    if "render" in want:
        files.append(an.render_gel(confined, out / FIGURES["render"],
                                   bead_centers if has_beads else None, bead_radius if has_beads else None))
    if "image" in want and a.image is not None:
        files.append(an.plot_projection(a.image, out / FIGURES["image"], beads=bead_centers if has_beads else None,
                                        bead_radius=bead_radius if has_beads else None,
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
        files.append(_write_csv(out / "slice_trCG.csv", ["x", "y", "tr_CG", "element"],
                                [centre[:, 0], centre[:, 1], s.values, s.element_ids]))
    if "profiles" in want and a.profiles is not None:
        files.append(an.plot_radial_profiles({label: a.profiles}, out / FIGURES["profiles"]))
        p1, p3 = a.profiles["I1"], a.profiles["I3"]
        files.append(_write_csv(out / "profiles.csv",
                                ["r_normalized", "I1_mean", "I1_std", "I3_mean", "I3_std", "count"],
                                [p1.radius, p1.mean, p1.std, p3.mean, p3.std, p1.count]))
    if "forces" in want and a.forces is not None:
        files.append(an.render_force_field(confined, a.forces, out / FIGURES["forces"],
                                           bead_centers if has_beads else None,
                                           bead_radius if has_beads else None, label="|contact force|"))
    if "contact" in want and a.contact_profile is not None:
        files.append(an.plot_contact_profile(a.contact_profile, out / FIGURES["contact"], a.hertz,
                                             title=f"contact pressure, {label}"))
        cp = a.contact_profile
        fitted = a.hertz(cp.d) if a.hertz is not None else np.full(cp.d.shape, np.nan)
        files.append(_write_csv(out / "contact_profile.csv", ["d_over_Rb", "p_mean", "p_std", "count", "p_hertz"],
                                [cp.d, cp.mean, cp.std, cp.count, fitted]))
    if "summary" in want and summary is not None:
        files.append(_write_json(out / "summary.json", summary))
    return [Path(f) for f in files]


# ---------------------------------------------------------------------------------------
# the pipelines
# ---------------------------------------------------------------------------------------
def _solver_options(params):
    return {"method": params.method, "max_iterations": params.max_iterations, "etol": params.etol,
            "ctol": params.ctol}


def _free_stage(reference, gel, params, progress):
    import shapeopt as so

    free = reference.copy()
    problem = so.OptimizationProblem(free)
    problem.add_energy(gel)
    for functional, prefactor in network_energies(gel, params):
        problem.add_energy(functional, prefactor=prefactor)
    return free, solve_equilibrium(problem, free, "free", progress=progress, **_solver_options(params))


def run_free(params=None, out_dir=None, progress=True):
    """The unconfined equilibrium alone; returns a :class:`FreeResult`.

    Writes ``summary.json``, ``free.vtu`` and ``render.png`` into ``out_dir`` when given.
    """
    import shapeopt as so

    params = params or ConfinementParameters()
    t0 = time.perf_counter()
    timings = {}
    with StageProgress("mesh", None, progress) as bar:
        reference = reference_ball(params)
        gel = gel_functional(reference, params)
    timings["mesh"] = bar.seconds
    free, stage = _free_stage(reference, gel, params, progress)
    timings["free"] = stage.seconds
    vol = so.Volume()
    result = FreeResult(params, reference, free, float(vol.total(reference)), float(vol.total(free)), stage,
                        timings, mesh_statistics(reference, params.mesh_size))
    if out_dir is not None:
        t = time.perf_counter()
        from . import analysis as an

        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        ones = np.ones(free.count(3))
        so.write(out / "free.vtu", free, cell_data=_cell_data(gel, free, 3 * ones, ones),
                 point_data={"contact_force": an.contact_forces(gel, free)})
        result.files = [out / "free.vtu", an.render_gel(free, out / FIGURES["render"])]
        timings["output"] = time.perf_counter() - t
        timings["total"] = time.perf_counter() - t0
        result.files.append(_write_json(out / "summary.json", result.summary()))
    timings["total"] = time.perf_counter() - t0
    return result


def run_confinement(params=None, out_dir=None, progress=True, outputs=OUTPUTS, free=None):
    """The paper's confined-bead study for one ``(N_b, R_b, r_sw)``; returns a
    :class:`ConfinementResult`.

    Parameters
    ----------
    params : ConfinementParameters, optional
        Default: the paper's Fig. 3 case (20 beads of radius 0.7, r_sw = 3).
    out_dir : str or Path, optional
        Where to write ``outputs``; nothing is written without it.
    progress : bool
        Show a progress bar per stage on stderr.
    outputs : iterable of str
        Names from :data:`OUTPUTS`; only the analyses they need are computed.
    free : (Mesh, Mesh, StageResult), optional
        ``(reference, free_equilibrium, stage)`` computed before for the same gel parameters
        and mesh (as :func:`run_sweep` does): the free stage is then skipped.
    """
    import shapeopt as so

    from .beads import place_beads
    from .obstacles import Beads

    params = params or ConfinementParameters()
    t0 = time.perf_counter()
    timings = {}
    with StageProgress("mesh", None, progress) as bar:
        reference = reference_ball(params) if free is None else free[0]
        gel = gel_functional(reference, params)
    timings["mesh"] = bar.seconds
    with StageProgress("beads", None, progress) as bar:
        centers = (place_beads(params.beads, params.bead_radius, params.gel_radius, seed=params.seed)
                   if params.beads else np.zeros((0, 3)))
    timings["beads"] = bar.seconds
    if free is None:
        free_mesh, free_stage = _free_stage(reference, gel, params, progress)
    else:
        free_mesh, free_stage = free[1], free[2]
    timings["free"] = free_stage.seconds
    obstacles = [Beads(centers, params.bead_radius)] if params.beads else []
    confined, conf_stage = confine(reference, gel, obstacles, progress=progress,
                                   extra_energies=network_energies(gel, params), **_solver_options(params))
    timings["confined"] = conf_stage.seconds
    with StageProgress("analysis", None, progress) as bar:
        result_analysis = analyze(free_mesh, confined, gel, centers if params.beads else None, params.bead_radius,
                                  outputs=outputs, image_resolution=params.image_resolution)
    timings["analysis"] = bar.seconds
    vol = so.Volume()
    V_i, V_free, V_conf = (float(vol.total(m)) for m in (reference, free_mesh, confined))
    result = ConfinementResult(
        parameters=params, reference=reference, free=free_mesh, confined=confined, bead_centers=centers,
        V_i=V_i, V_free=V_free, V_conf=V_conf, c=swelling_suppression(V_i, V_free, V_conf),
        stages={"free": free_stage, "confined": conf_stage}, timings=timings, analysis=result_analysis,
        mesh_stats=mesh_statistics(reference, params.mesh_size))
    if out_dir is not None:
        with StageProgress("output", None, progress) as bar:
            label = f"$N_b$ = {params.beads}, $R_b$ = {params.bead_radius:g}, $r_{{sw}}$ = {params.swelling_ratio:g}"
            result.files = write_outputs(out_dir, [o for o in outputs if o != "summary"], gel, free_mesh, confined,
                                         centers, params.bead_radius, result_analysis, history=result.stages,
                                         label=label)
        timings["output"] = bar.seconds
    timings["total"] = time.perf_counter() - t0
    if out_dir is not None and "summary" in outputs:
        result.files.append(_write_json(Path(out_dir) / "summary.json", result.summary()))
    return result


def _sweep_point(args):
    """One N_b of a sweep (runs in a worker process): the confined solve only."""
    vertices, tets, free_vertices, free_stage, params = args
    import shapeopt as so

    reference = so.Mesh(vertices, tets)
    free = reference.with_vertices(free_vertices)
    t = time.perf_counter()
    res = run_confinement(params, progress=False, outputs=(), free=(reference, free, free_stage))
    st = res.stages["confined"]
    return {"beads": params.beads, "c": res.c, "V_conf": res.V_conf, "converged": st.converged,
            "iterations": st.iterations, "seconds": time.perf_counter() - t,
            "closest_distance": _finite_or_none(res.closest_bead_distance)}


def run_sweep(bead_counts=tuple(range(5, 41, 5)), params=None, jobs=None, out_dir=None, progress=True):
    """Swelling suppression ``c`` against ``N_b`` (the paper's Fig. 3G); returns a
    :class:`SweepResult`.

    The free equilibrium does not depend on the beads: it is computed once, and the confined
    runs (one per ``N_b``) go to ``jobs`` worker processes (default: all cores;
    ``jobs=1`` runs in this process).  Writes ``sweep.csv``, ``sweep.png`` and
    ``summary.json`` into ``out_dir`` when given.
    """
    import shapeopt as so

    params = params or ConfinementParameters()
    counts = [int(n) for n in bead_counts]
    if not counts or min(counts) < 1:
        raise ParameterError(f"a sweep needs bead counts >= 1, got {bead_counts!r}")
    t0 = time.perf_counter()
    reference = reference_ball(params)
    gel = gel_functional(reference, params)
    free, free_stage = _free_stage(reference, gel, params, progress)
    vol = so.Volume()
    V_i, V_free = float(vol.total(reference)), float(vol.total(free))
    tasks = [(reference.vertices, reference.cells(3), free.vertices, free_stage, replace(params, beads=n))
             for n in counts]
    jobs = min(len(tasks), jobs or os.cpu_count() or 1)
    rows = []
    with StageProgress("sweep", len(tasks), progress) as bar:
        if jobs == 1:
            for task in tasks:
                rows.append(_sweep_point(task))
                bar.update(1, N_b=rows[-1]["beads"], c=f"{rows[-1]['c']:.1f}%")
        else:
            rows = _parallel(tasks, jobs, bar)
    rows.sort(key=lambda r: r["beads"])
    result = SweepResult(params, V_i, V_free, free_stage, rows, time.perf_counter() - t0)
    if out_dir is not None:
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        keys = ["beads", "c", "V_conf", "converged", "iterations", "seconds", "closest_distance"]
        result.files = [_write_csv(out / "sweep.csv", keys, [[r[k] for r in rows] for k in keys]),
                        plot_sweep(result, out / "sweep.png"),
                        _write_json(out / "summary.json", _jsonable({
                            "parameters": params.as_dict(), "bead_counts": counts, "V_i": V_i, "V_free": V_free,
                            "free_solver": free_stage.as_dict(), "rows": rows, "seconds": result.seconds,
                            "mesh": mesh_statistics(reference, params.mesh_size), "versions": package_versions()}))]
    return result


def _parallel(tasks, jobs, bar):
    """Run sweep points on ``jobs`` fresh processes with one BLAS thread each (the cores are
    shared out across points, not oversubscribed inside each)."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    keys = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
    saved = {k: os.environ.get(k) for k in keys}
    os.environ.update({k: "1" for k in keys})  # inherited by the spawned workers only
    rows = []
    try:
        with ProcessPoolExecutor(max_workers=jobs, mp_context=multiprocessing.get_context("spawn")) as pool:
            futures = [pool.submit(_sweep_point, t) for t in tasks]
            for fut in as_completed(futures):
                rows.append(fut.result())
                bar.update(1, N_b=rows[-1]["beads"], c=f"{rows[-1]['c']:.1f}%")
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    return rows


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
