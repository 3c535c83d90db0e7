"""From a validated scene to the study pipeline's :class:`~shapeopt_hydrogel.study.Case`:
the reference mesh, the gel (with its spatially varying fields), the obstacles, the extra
energies, the solver settings and the outputs.  Only what the scene names is built, and
every error names its key before anything is written."""

import copy
from dataclasses import replace
from functools import partial
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from shapeopt.errors import ParameterError, ShapeOptError

from ..study.model import reference_ball, surface_mesh_size
from ..study.parameters import DEFAULT_CONTACT, DEFAULT_MESH_SIZE, QUALITY_PRESETS, ConfinementParameters
from ..study.pipeline import Case
from ..study.solver import SolverSettings
from .document import key_text
from .expression import Expression
from .obstacle_kinds import OBSTACLE_KINDS
from .schema import SCENE_KEYS
from .values import check_tables

__all__ = ["DEFAULT_WRITE", "build_case", "scene_outputs"]

#: what a scene writes when its ``[output]`` has no ``write``
DEFAULT_WRITE = ("summary", "meshes")

_DEFAULTS = ConfinementParameters.defaults()


def scene_outputs(scene):
    """The outputs the scene asks for (names in :data:`~shapeopt_hydrogel.study.OUTPUTS`)."""
    return tuple(scene.get("output", "write", default=DEFAULT_WRITE))


def build_case(scene, progress=True):
    """The :class:`~shapeopt_hydrogel.study.Case` of ``scene`` and a record of what was
    built (energies, constraints, phi0, network: the ``built`` entry of summary.json).

    Raises :class:`~shapeopt_hydrogel.scene.SceneError` naming the key of anything that
    cannot be built.
    """
    built = {"energies": ["Hydrogel"], "constraints": []}
    reference = _reference_mesh(scene)
    gel, built["phi0"] = _gel(scene, reference)
    network = scene.get("gel", "network", default=_DEFAULTS["network"])
    built["network"] = network
    obstacles = _obstacles(scene, reference, progress, built["constraints"])
    beads = [o for o in obstacles if o.kind == "bead"]
    energies = _energies(scene, gel, network, built["energies"])
    s = scene.get("solver", default={})
    solver = SolverSettings(method=s.get("method", _DEFAULTS["method"]),
                            max_iterations=int(s.get("max_iterations", _DEFAULTS["max_iterations"])),
                            gtol=float(s.get("gtol", _DEFAULTS["gtol"])), etol=float(s.get("etol", _DEFAULTS["etol"])),
                            ctol=float(s.get("ctol", _DEFAULTS["ctol"])))
    # the gel's rotation against its reference is a symmetry of the problem when the reference
    # is a ball (MeanRotation): held for the generated ball and for a mesh file whose surface
    # is a sphere; for any other shape the rotation is a real degree of freedom
    hold_rotation = bool(s.get("hold_rotation", "mesh" not in scene.data["gel"] or is_ball(reference))) \
        and bool(obstacles)
    if hold_rotation:
        built["constraints"].append("MeanRotation (the gel's rotation against its reference held)")
    outputs = scene_outputs(scene)
    # the free state: when asked for, and for the outputs that compare the confined state with it
    need_free = bool(scene.get("output", "free_reference", default=False)) or bool({"slice", "profiles"} & set(outputs))
    continuation = _continuation(scene, reference, network, obstacles)
    case = Case(reference=reference, gel=gel, energies=energies, obstacles=obstacles, continuation=continuation,
                bead_centers=beads[0].interior_points()[0] if beads else None,
                bead_radius=beads[0].scale if beads else None,
                solver=solver, outputs=outputs, free=need_free, hold_rotation=hold_rotation,
                contact=s.get("contact", DEFAULT_CONTACT), self_contact=bool(s.get("self_contact", False)),
                image_resolution=int(scene.get("output", "image_resolution", default=_DEFAULTS["image_resolution"])),
                label=scene.name, sensitivities=need_free and bool(obstacles) and bool(
                    scene.get("output", "sensitivities", default=_DEFAULTS["sensitivities"])),
                **_gel_builder(scene, reference, network))
    if need_free and obstacles and scene.get("output", "error_estimate", default=_DEFAULTS["error_estimate"]) == "pair":
        partner, method, edge, reason = _partner_scene(scene)
        case = replace(case, coarse=None if partner is None else partial(_partner_case, partner), coarse_method=method,
                       coarse_edge_length=edge, no_estimate_reason=reason)
    return case, built


def _partner_scene(scene):
    """The scene on the partner mesh of its error estimate (:mod:`~shapeopt_hydrogel.study.mesh_error`):
    ``(scene, method, edge_length, None)``, or ``(None, "none", None, reason)`` for a mesh
    read from a file that refines nothing (no coarser mesh of it exists)."""
    from ..study.mesh_error import coarser_mesh

    data = copy.deepcopy(scene.data)
    gel = data["gel"]
    data["output"] = {**data.get("output", {}), "error_estimate": "none", "write": [], "free_reference": True}
    if "mesh" in gel:
        refinements = int(gel.get("refinements", 0))
        if refinements < 1:
            return None, "none", None, ("a mesh read from a file has no coarser partner: give [gel] refinements = 1 "
                                        "(the file's mesh refined once) for a nested pair")
        gel["refinements"] = refinements - 1
        return replace(scene, data=data), "nested pair", None, None
    spec = _mesh_spec(scene)
    sizes, method = coarser_mesh(spec.mesh_size, spec.refinements, surface_mesh_size(spec), spec.contact_mesh_size)
    gel.pop("quality", None)  # its sizes are resolved in sizes
    gel.update({key: value for key, value in sizes.items() if value is not None})
    return replace(scene, data=data), method, sizes["mesh_size"] / 2 ** sizes["refinements"], None


def _partner_case(scene):
    """The case of a partner scene (:func:`_partner_scene`), built quietly."""
    return build_case(scene, progress=False)[0]


def _gel_builder(scene, reference, network):
    """The case's ``gel_at`` and ``gel_parameters`` (:mod:`~..study.sensitivities`): the gel
    rebuilt with ``chi``, ``elastic`` or ``swelling_ratio`` changed, for a gel given by a
    uniform swelling ratio and elastic strength; none for a gel given by ``phi_initial`` or
    with regions (its sensitivities then say so)."""
    import copy

    from ..study.sensitivities import GEL_PARAMETERS
    from .document import Scene

    gel = scene.data["gel"]
    if "phi_initial" in gel or gel.get("region") or not isinstance(gel.get("elastic", 1.0), (int, float)):
        return {}
    values = {name: float(gel.get(name, _DEFAULTS[name])) for name in GEL_PARAMETERS}

    def gel_at(**changes):
        data = copy.deepcopy(scene.data)
        data["gel"].update(changes)
        at = Scene(data, scene.path, scene.text)
        changed, _ = _gel(at, reference)
        return changed, _energies(at, changed, network, [])

    return {"gel_at": gel_at, "gel_parameters": values}


def _continuation(scene, reference, network, obstacles):
    """The scene's continuation in the swelling ratio (:mod:`~..study.continuation`): for a
    gel given by a uniform ``swelling_ratio`` above 3 among obstacles, unless ``[solver]
    continuation = "off"``; None otherwise (a gel given by ``phi_initial``, in the scene or a
    region, has no swelling ratio to continue in)."""
    import copy

    from ..study.continuation import SwellingPath, swelling_schedule
    from .document import Scene

    gel = scene.data["gel"]
    uniform = "phi_initial" not in gel and not any("phi_initial" in r for r in gel.get("region", []))
    if not obstacles or not uniform or scene.get("solver", "continuation", default="auto") != "auto":
        return None
    target = float(gel.get("swelling_ratio", _DEFAULTS["swelling_ratio"]))
    ratios = swelling_schedule(target)
    if not ratios:
        return None

    def gel_at(ratio):
        data = copy.deepcopy(scene.data)
        data["gel"]["swelling_ratio"] = float(ratio)
        at = Scene(data, scene.path, scene.text)
        step, _ = _gel(at, reference)
        return step, _energies(at, step, network, [])

    return SwellingPath(ratios, gel_at, target)


BALL_TOLERANCE = 0.02
"""The largest spread of a surface's vertex distances from their centroid, relative to their
mean, that :func:`is_ball` calls a sphere (the paper's ``sphereweighted.mesh``: 0.012)."""


def is_ball(mesh, tolerance=BALL_TOLERANCE):
    """Whether ``mesh``'s boundary vertices lie on one sphere to ``tolerance`` (the spread of
    their distances from their centroid over the mean distance)."""
    points = mesh.vertices[mesh.boundary(0)]
    if len(points) < 4:
        return False
    distance = np.linalg.norm(points - points.mean(axis=0), axis=1)
    return bool(np.ptp(distance) <= tolerance * distance.mean())


def _reference_mesh(scene):
    import shapeopt as so

    gel = scene.data["gel"]
    if "mesh" not in gel:
        spec = _mesh_spec(scene)
        try:
            return reference_ball(spec, seed=int(gel.get("seed", _DEFAULTS["seed"])), bead_centers=spec.bead_centers)
        except ShapeOptError as err:
            raise scene.error(("gel", "mesh_size"), str(err)) from None
    mesh_path = Path(gel["mesh"])
    if not mesh_path.is_absolute() and scene.path is not None:
        mesh_path = scene.path.parent / mesh_path
    try:
        reference = so.read(mesh_path)
    except (OSError, ShapeOptError) as err:
        raise scene.error(("gel", "mesh"), f"cannot read {mesh_path}: {err}") from None
    if reference.max_grade != 3 or reference.dim != 3:
        raise scene.error(("gel", "mesh"), f"needs a tetrahedral 3D mesh; {mesh_path} has top grade "
                                           f"{reference.max_grade} in {reference.dim}D")
    # the file's surface is all there is to follow: new vertices stay on its faces
    return so.meshgen.refine(reference, times=int(gel.get("refinements", 0)))


def _mesh_spec(scene):
    """The generated ball's sizes of ``scene`` (what :func:`~shapeopt_hydrogel.study.model.reference_ball`
    reads): the scene's keys, its quality preset's, the study's rule for the surface."""
    gel = scene.data["gel"]
    # the study's rule for the surface: fine enough for the smallest curved obstacle named
    radii = [kind.size(kind.values(scene, path, table)) for kind in OBSTACLE_KINDS.values() if kind.size
             for path, table in kind.tables(scene)]
    spec = SimpleNamespace(surface_mesh_size=gel.get("surface_mesh_size"),
                           mesh_size=float(gel.get("mesh_size", DEFAULT_MESH_SIZE)),
                           refinements=int(gel.get("refinements", 0)),
                           gel_radius=float(gel.get("radius", _DEFAULTS["gel_radius"])),
                           beads=1 if radii else 0, bead_radius=min(radii) if radii else None,
                           swelling_ratio=float(gel.get("swelling_ratio", _DEFAULTS["swelling_ratio"])))
    if "quality" in gel:
        # the preset's mesh, each key the scene gives explicitly winning
        preset = QUALITY_PRESETS[gel["quality"]]
        spec.mesh_size = float(gel.get("mesh_size", preset.mesh_size))
        spec.refinements = int(gel.get("refinements", preset.refinements))
        if "surface_mesh_size" not in gel:
            spec.surface_mesh_size = preset.surface_mesh_size(spec)
    spec.contact_mesh_size = spec.bead_centers = None
    if "contact_mesh_size" in gel:
        # graded towards the beads: the surface points facing them are known before the mesh
        spec.bead_centers, bead_radius = _bead_centers(scene, spec.gel_radius)
        spec.contact_mesh_size = float(gel["contact_mesh_size"])
        spec.contact_patch_radius = float(gel.get("contact_patch_radius",
                                                  bead_radius / spec.swelling_ratio ** (1.0 / 3.0)))
    return spec


def _bead_centers(scene, gel_radius):
    """``(centres, radius)`` of the scene's ``[beads]``: its ``centers``, or ``count`` placed on
    the shell around a ball of ``gel_radius`` as the study places them."""
    from ..beads import place_beads

    kind = OBSTACLE_KINDS["beads"]
    (path, table), = kind.tables(scene)
    values = kind.values(scene, path, table)
    radius = float(values["radius"])
    if values["centers"] is not None:
        return np.array(values["centers"], dtype=float), radius
    return place_beads(int(values["count"]), radius, gel_radius, seed=int(values["seed"])), radius


def _gel(scene, reference):
    """The Flory–Rehner gel of ``[gel]`` and its ``[[gel.region]]``s; returns ``(gel, phi0)``
    (``phi0`` a number, or ``"field"`` when it varies)."""
    from ..analysis import element_centroids
    from ..hydrogel import Hydrogel
    from ..thermodynamics import phi0_for_swelling_ratio

    gel = scene.data["gel"]
    chi = float(gel.get("chi", _DEFAULTS["chi"]))
    phi_ref = float(gel.get("phi_ref", _DEFAULTS["phi_ref"]))
    elastic_base = gel.get("elastic", _DEFAULTS["elastic"])
    ions = {"charge_fraction": float(gel.get("charge_fraction", 0.0)), "salt": float(gel.get("salt", 0.0))}
    if "phi_initial" in gel:
        phi_base = gel["phi_initial"]
    else:
        if not isinstance(elastic_base, (int, float)):
            raise scene.error(("gel", "swelling_ratio"),
                              "needs a uniform elastic; with a varying elastic give phi_initial")
        try:
            phi_base = phi0_for_swelling_ratio(float(gel.get("swelling_ratio", _DEFAULTS["swelling_ratio"])), chi=chi,
                                               phi_ref=phi_ref, elastic=float(elastic_base), **ions)
        except ShapeOptError as err:
            raise scene.error(("gel", "swelling_ratio"), str(err)) from None
    regions = gel.get("region", [])
    centroids = element_centroids(reference)
    phi0 = _region_field(scene, reference, phi_base, "phi_initial", 0.0, 1.0, centroids, regions)
    elastic = _region_field(scene, reference, elastic_base, "elastic", -1e-300, None, centroids, regions)
    try:
        hydrogel = Hydrogel.flory_rehner(reference, chi=chi, phi_initial=phi0, phi_ref=phi_ref, elastic=elastic, **ions)
    except ShapeOptError as err:
        raise scene.error(("gel",), str(err)) from None
    return hydrogel, (phi0 if isinstance(phi0, float) else "field")


def _region_field(scene, reference, base, key, low, high, centroids, regions):
    """Per-element values of ``key`` (phi_initial or elastic): the gel's base value, then
    each region that sets it, in order (later regions win)."""
    from shapeopt import Field

    def values(v, path):
        if isinstance(v, (int, float)):
            return np.full(len(centroids), float(v))
        out = Expression(v, key_text(path))(centroids)
        bad = ~np.isfinite(out) | (out <= low) | ((out >= high) if high is not None else False)
        if np.any(bad):
            i = int(np.flatnonzero(bad)[0])
            rng = f"({low}, {high})" if high is not None else f"> {low}"
            raise scene.error(path, f"evaluates to {out[i]!r} at the element centroid "
                                    f"{centroids[i].round(4).tolist()}, outside {rng}")
        return out

    vals = values(base, ("gel", key))
    varying = not isinstance(base, (int, float))
    for i, reg in enumerate(regions):
        if key in reg:
            mask = Expression(reg["where"])(centroids) != 0
            vals = np.where(mask, values(reg[key], ("gel", "region", i, key)), vals)
            varying = True
    if not varying:
        return float(vals[0])
    return Field(reference, vals, grade=reference.max_grade)


def _obstacles(scene, reference, progress, labels):
    """Every obstacle the scene names, kind by kind (:data:`~.obstacle_kinds.OBSTACLE_KINDS`);
    their labels are appended to ``labels``.  An obstacle that already cuts into the
    reference gel is an error: the constraint cannot be satisfied from there."""
    obstacles = []
    for kind in OBSTACLE_KINDS.values():
        for path, table in kind.tables(scene):
            obstacle = kind.build(kind.values(scene, path, table), reference, progress)
            obstacles.append(obstacle)
            labels.append(kind.label(obstacle))
    bnd = reference.vertices[reference.boundary(0)]
    for obstacle, label in zip(obstacles, labels):
        if np.any(obstacle.values_at(bnd) < -1e-9):
            raise scene.file_error(f"the obstacle {label} overlaps the initial gel "
                                   f"(a boundary vertex starts inside it); move it outwards")
    return obstacles


def _scene_energy(cls, params, gel):
    """``cls(**params)`` of a scene's ``[[energy]]`` table.  A functional that takes a
    ``reference`` gets the gel's reference mesh unless the table gives one (a scene cannot
    give a mesh).  ``Gravity`` also takes ``buoyant_density``, the polymer's density minus the
    solvent's: the gel's weight in its solvent, :meth:`Hydrogel.polymer_weight`."""
    import inspect

    import shapeopt as so

    if issubclass(cls, so.Gravity) and "buoyant_density" in params:
        if "density" in params or params.get("per", "reference") != "reference":
            raise ParameterError("give Gravity either buoyant_density (the polymer's weight in its solvent) "
                                 "or density (mass per reference or current volume of gel), not both")
        extra = sorted(set(params) - {"buoyant_density", "g", "per"})
        if extra:
            raise TypeError(f"unexpected parameters {extra} beside buoyant_density")
        return gel.polymer_weight(params["buoyant_density"], params.get("g", 9.81))
    if "reference" in inspect.signature(cls).parameters and "reference" not in params \
            and params.get("per", "reference") == "reference":
        params = {**params, "reference": gel.reference}
    return cls(**params)


def _energies(scene, gel, network, names):
    """The energies besides the gel: its network's, then the scene's ``[[energy]]`` tables,
    as ``(functional, prefactor)`` pairs; their names are appended to ``names``."""
    import shapeopt as so

    from ..study.model import network_energies

    energies = network_energies(gel, network)
    names.extend(type(functional).__name__ for functional, _ in energies)
    for i, e in enumerate(check_tables(scene, "energy", SCENE_KEYS["energy"])):
        cls = so.functionals.get(e["functional"])
        params = {k: (np.array(v, dtype=float) if isinstance(v, list) else v)
                  for k, v in e.get("parameters", {}).items()}
        try:
            functional = _scene_energy(cls, params, gel)
        except TypeError as err:
            raise scene.error(("energy", i, "parameters"),
                              f"{e['functional']} does not take these parameters: {err}") from None
        except ShapeOptError as err:
            raise scene.error(("energy", i, "parameters"), str(err)) from None
        energies.append((functional, float(e.get("prefactor", 1.0))))
        names.append(e["functional"])
    return energies
