"""What a scene file may say: the allowed keys of every table and the checks of their values,
applied to the whole file before anything is built (:func:`parse_scene`, :func:`load_scene`)."""

import math
import re
from pathlib import Path

from ..study.outputs import OUTPUTS
from ..study.parameters import CONTACTS, CONTINUATIONS, ERROR_ESTIMATES, NETWORKS, QUALITY_PRESETS, check_method
from .document import Scene, SceneError, toml_module
from .obstacle_kinds import OBSTACLE_KINDS
from .values import check_field_value, check_keys, check_number, check_tables, did_you_mean

__all__ = ["SCENE_KEYS", "load_scene", "parse_scene", "validate"]

#: table -> allowed keys (the scene-file reference in docs/study.md lists them all)
SCENE_KEYS = {
    "": {"name", "description", "gel", *OBSTACLE_KINDS, "energy", "solver", "output"},
    "gel": {"mesh", "radius", "mesh_size", "surface_mesh_size", "contact_mesh_size", "contact_patch_radius",
            "refinements", "quality", "seed", "chi", "phi_ref", "elastic", "swelling_ratio", "network",
            "phi_initial", "region", "charge_fraction", "salt"},
    "gel.region": {"where", "phi_initial", "elastic"},
    **{table: kind.key_names for table, kind in OBSTACLE_KINDS.items()},
    "energy": {"functional", "prefactor", "parameters"},
    "solver": {"method", "max_iterations", "gtol", "etol", "ctol", "hold_rotation", "contact", "self_contact",
               "continuation"},
    "output": {"dir", "write", "free_reference", "image_resolution", "error_estimate", "sensitivities"},
}


#: a string parameter of an [[energy]] table: a bare option name, never an expression
_OPTION_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


def load_scene(path):
    """Read and validate the scene file ``path``; returns a :class:`~.document.Scene`.

    Raises
    ------
    SceneError
        A file that cannot be read or parsed, an unknown key or a bad value (the message
        names the file, line and key).
    """
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as err:
        raise SceneError(f"cannot read the scene file {p}: {err.strerror}") from None
    return parse_scene(text, path=p)


def parse_scene(text, path=None):
    """Validate the TOML ``text`` of a scene; returns a :class:`~.document.Scene` (see
    :func:`load_scene`)."""
    tomllib = toml_module()
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise SceneError(f"{path or '<scene>'}: not valid TOML: {err}") from None
    scene = Scene(data, Path(path) if path is not None else None, text)
    validate(scene)
    return scene


def validate(scene):
    """Check every key and value of ``scene``; raises :class:`~.document.SceneError` naming
    the first bad one."""
    d = scene.data
    check_keys(scene, (), d, SCENE_KEYS[""])
    for key in ("name", "description"):
        if key in d and not isinstance(d[key], str):
            raise scene.error((key,), f"must be a string, got {d[key]!r}")
    _validate_gel(scene)
    for kind in OBSTACLE_KINDS.values():
        for path, table in kind.tables(scene):
            kind.values(scene, path, table)
    _validate_energies(scene)
    _validate_solver(scene)
    _validate_output(scene)


def _validate_gel(scene):
    gel = scene.data.get("gel")
    if gel is None:
        raise scene.error(("gel",), "a scene needs a [gel] table")
    check_keys(scene, ("gel",), gel, SCENE_KEYS["gel"])
    if "mesh" in gel:
        if not isinstance(gel["mesh"], str):
            raise scene.error(("gel", "mesh"), f"must be a file name, got {gel['mesh']!r}")
        for k in ("radius", "mesh_size", "surface_mesh_size", "contact_mesh_size", "contact_patch_radius", "quality"):
            if k in gel:
                raise scene.error(("gel", k), "is for a generated ball; this scene reads its mesh from a file")
    for k in ("radius", "mesh_size", "surface_mesh_size", "contact_mesh_size", "contact_patch_radius", "phi_ref"):
        if k in gel:
            check_number(scene, ("gel", k), gel[k], low=0.0)
    for k in ("contact_mesh_size", "contact_patch_radius"):
        if k in gel and "beads" not in scene.data:
            raise scene.error(("gel", k), "grades the ball towards the beads' contacts: the scene needs a [beads] table")
    if "contact_patch_radius" in gel and "contact_mesh_size" not in gel:
        raise scene.error(("gel", "contact_patch_radius"), "sizes the patches of contact_mesh_size: give that too")
    if "seed" in gel:
        check_number(scene, ("gel", "seed"), gel["seed"], low=0, low_open=False, integer=True)
    if "refinements" in gel:
        check_number(scene, ("gel", "refinements"), gel["refinements"], low=0, low_open=False, integer=True)
    if "quality" in gel and gel["quality"] not in QUALITY_PRESETS:
        raise scene.error(("gel", "quality"), f"must be one of {', '.join(repr(q) for q in QUALITY_PRESETS)}, "
                                              f"got {gel['quality']!r}")
    if "chi" in gel:
        check_number(scene, ("gel", "chi"), gel["chi"])
    if "charge_fraction" in gel:
        check_number(scene, ("gel", "charge_fraction"), gel["charge_fraction"], low=0.0, low_open=False)
        if gel["charge_fraction"] >= 1.0:
            raise scene.error(("gel", "charge_fraction"), f"is charges per monomer, below 1; got {gel['charge_fraction']!r}")
    if "salt" in gel:
        check_number(scene, ("gel", "salt"), gel["salt"], low=0.0, low_open=False)
    if "network" in gel and gel["network"] not in NETWORKS:
        raise scene.error(("gel", "network"), f"must be {' or '.join(repr(n) for n in NETWORKS)}, "
                                              f"got {gel['network']!r}")
    if "swelling_ratio" in gel and "phi_initial" in gel:
        raise scene.error(("gel", "phi_initial"), "give either swelling_ratio or phi_initial, not both")
    if "swelling_ratio" in gel:
        check_number(scene, ("gel", "swelling_ratio"), gel["swelling_ratio"], low=1.0)
    if "phi_initial" in gel:
        check_field_value(scene, ("gel", "phi_initial"), gel["phi_initial"], low=0.0, high=1.0)
    if "elastic" in gel:
        check_field_value(scene, ("gel", "elastic"), gel["elastic"], low=0.0)
    regions = gel.get("region", [])
    if isinstance(regions, dict):
        regions = [regions]
        gel["region"] = regions
    if not isinstance(regions, list):
        raise scene.error(("gel", "region"), "must be an array of tables ([[gel.region]])")
    for i, reg in enumerate(regions):
        path = ("gel", "region", i)
        check_keys(scene, path, reg, SCENE_KEYS["gel.region"])
        if "where" not in reg:
            raise scene.error(path, "a region needs a where = \"...\" condition")
        if not isinstance(reg["where"], str):
            raise scene.error(path + ("where",), f"must be an expression string, got {reg['where']!r}")
        check_field_value(scene, path + ("where",), reg["where"])
        if not ({"phi_initial", "elastic"} & set(reg)):
            raise scene.error(path, "a region sets phi_initial and/or elastic")
        if "phi_initial" in reg:
            check_field_value(scene, path + ("phi_initial",), reg["phi_initial"], low=0.0, high=1.0)
        if "elastic" in reg:
            check_field_value(scene, path + ("elastic",), reg["elastic"], low=0.0)


def _validate_energies(scene):
    import shapeopt as so

    for i, e in enumerate(check_tables(scene, "energy", SCENE_KEYS["energy"])):
        if not isinstance(e.get("functional"), str):
            raise scene.error(("energy", i, "functional") if "functional" in e else ("energy", i),
                              "an energy needs functional = \"<registered name>\"")
        if e["functional"] not in so.functionals.available():
            raise scene.error(("energy", i, "functional"),
                              f"unknown functional {e['functional']!r}"
                              f"{did_you_mean(e['functional'], so.functionals.available())} "
                              f"(registered: {', '.join(so.functionals.available())})")
        if "prefactor" in e:
            check_number(scene, ("energy", i, "prefactor"), e["prefactor"])
        params = e.get("parameters", {})
        if not isinstance(params, dict):
            raise scene.error(("energy", i, "parameters"), "must be a table of name = value")
        for k, v in params.items():
            ok = (isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)) or (
                isinstance(v, list) and all(isinstance(t, (int, float)) and not isinstance(t, bool) for t in v)) or (
                isinstance(v, str) and _OPTION_NAME.fullmatch(v) is not None)
            if not ok:
                # an expression string could reach a functional's own (sympy) parser: numbers, and
                # option names (per = "current") only
                raise scene.error(("energy", i, "parameters", k),
                                  f"must be a number, a list of numbers or an option name, got {v!r}")


def _validate_solver(scene):
    s = scene.data.get("solver", {})
    check_keys(scene, ("solver",), s, SCENE_KEYS["solver"])
    if "method" in s:
        complaint = check_method(s["method"])
        if complaint is not None:
            raise scene.error(("solver", "method"), complaint)
    if "max_iterations" in s:
        check_number(scene, ("solver", "max_iterations"), s["max_iterations"], low=1, low_open=False, integer=True)
    for k in ("gtol", "ctol"):
        if k in s:
            check_number(scene, ("solver", k), s[k], low=0.0)
    if "etol" in s:
        check_number(scene, ("solver", "etol"), s["etol"], low=0.0, low_open=False)
    if "hold_rotation" in s and not isinstance(s["hold_rotation"], bool):
        raise scene.error(("solver", "hold_rotation"), f"must be true or false, got {s['hold_rotation']!r}")
    if "continuation" in s and s["continuation"] not in CONTINUATIONS:
        raise scene.error(("solver", "continuation"), f"must be one of {', '.join(map(repr, CONTINUATIONS))}, "
                                                      f"got {s['continuation']!r}")
    if "self_contact" in s and not isinstance(s["self_contact"], bool):
        raise scene.error(("solver", "self_contact"), f"must be true or false, got {s['self_contact']!r}")
    if "contact" in s:
        if s["contact"] not in CONTACTS:
            raise scene.error(("solver", "contact"), f"must be one of {', '.join(map(repr, CONTACTS))}, "
                                                     f"got {s['contact']!r}{did_you_mean(s['contact'], CONTACTS)}")


def _validate_output(scene):
    o = scene.data.get("output", {})
    check_keys(scene, ("output",), o, SCENE_KEYS["output"])
    if "dir" in o and not isinstance(o["dir"], str):
        raise scene.error(("output", "dir"), f"must be a directory name, got {o['dir']!r}")
    if "write" in o:
        if not isinstance(o["write"], list) or not all(isinstance(w, str) for w in o["write"]):
            raise scene.error(("output", "write"), f"must be a list of output names ({', '.join(OUTPUTS)})")
        for w in o["write"]:
            if w not in OUTPUTS:
                raise scene.error(("output", "write"),
                                  f"unknown output {w!r}{did_you_mean(w, OUTPUTS)} (known: {', '.join(OUTPUTS)})")
        if {"contact"} & set(o["write"]) and "beads" not in scene.data:
            raise scene.error(("output", "write"), "the contact output needs [beads]")
    if "free_reference" in o and not isinstance(o["free_reference"], bool):
        raise scene.error(("output", "free_reference"), f"must be true or false, got {o['free_reference']!r}")
    if "image_resolution" in o:
        check_number(scene, ("output", "image_resolution"), o["image_resolution"], low=8, low_open=False, integer=True)
    if "sensitivities" in o and not isinstance(o["sensitivities"], bool):
        raise scene.error(("output", "sensitivities"), f"must be true or false, got {o['sensitivities']!r}")
    if "error_estimate" in o and o["error_estimate"] not in ERROR_ESTIMATES:
        raise scene.error(("output", "error_estimate"), f"must be one of {', '.join(map(repr, ERROR_ESTIMATES))}, "
                                                        f"got {o['error_estimate']!r}"
                                                        f"{did_you_mean(str(o['error_estimate']), ERROR_ESTIMATES)}")
