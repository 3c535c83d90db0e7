"""Scene files: a declarative TOML description of a gel, its obstacles, extra energies,
solver settings and outputs, run by ``hydrogel run SCENE.toml``.

A scene is untrusted input.  It is parsed with ``tomllib`` (``tomli`` before Python 3.11),
then every key and value is validated before anything is built or written: an unknown key or
a bad value raises :class:`SceneError` naming the key and its line in the file.  Expressions
(spatially varying fields and region conditions) are parsed by a small interpreter over
Python's ``ast`` that accepts only numbers, the coordinates ``x, y, z, r``, the constants
``pi, e``, arithmetic, comparisons, ``and/or/not`` and a fixed list of math functions;
nothing is ever passed to ``eval``.  Only what the scene names is built (energies,
constraints, the free reference state, the analyses of the requested outputs).

See docs/study.md for the reference of every key and a complete example.
"""

import ast
import math
import re
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from shapeopt.errors import ParameterError, ShapeOptError

from .progress import StageProgress

__all__ = ["SceneError", "Scene", "SceneResult", "Expression", "load_scene", "parse_scene", "run_scene",
           "SCENE_KEYS"]


class SceneError(ParameterError):
    """A scene file that cannot be run; the message names the file, line and key."""


# ---------------------------------------------------------------------------------------
# restricted expressions
# ---------------------------------------------------------------------------------------
_FUNCTIONS = {
    "sin": np.sin, "cos": np.cos, "tan": np.tan, "exp": np.exp, "log": np.log, "sqrt": np.sqrt,
    "abs": np.abs, "tanh": np.tanh, "sinh": np.sinh, "cosh": np.cosh, "arctan": np.arctan,
    "atan": np.arctan, "atan2": np.arctan2, "arcsin": np.arcsin, "arccos": np.arccos,
    "min": np.minimum, "max": np.maximum, "floor": np.floor, "ceil": np.ceil,
}
_CONSTANTS = {"pi": math.pi, "e": math.e}
_VARIABLES = ("x", "y", "z", "r")
_BINARY = {ast.Add: np.add, ast.Sub: np.subtract, ast.Mult: np.multiply, ast.Div: np.divide,
           ast.Pow: np.power, ast.Mod: np.mod}
_COMPARE = {ast.Lt: np.less, ast.LtE: np.less_equal, ast.Gt: np.greater, ast.GtE: np.greater_equal,
            ast.Eq: np.equal, ast.NotEq: np.not_equal}
_MAX_EXPRESSION = 500


class Expression:
    """A restricted arithmetic expression in ``x, y, z`` (and ``r = |x|``), e.g.
    ``"0.3 + 0.1 * z"`` or ``"r < 0.5 and z > 0"``.

    Parameters
    ----------
    text : str
    name : str
        Used in error messages (the scene key).

    Raises
    ------
    ValueError
        Anything outside the grammar: unknown names, attributes, subscripts, calls of
        functions not in the list, strings, lambdas, ...
    """

    def __init__(self, text, name="expression"):
        if not isinstance(text, str) or not text.strip():
            raise ValueError("an expression must be a non-empty string")
        if len(text) > _MAX_EXPRESSION:
            raise ValueError(f"an expression may have at most {_MAX_EXPRESSION} characters")
        try:
            tree = ast.parse(text.strip(), mode="eval")
        except SyntaxError as err:
            raise ValueError(f"cannot parse {text!r}: {err.msg}") from None
        self.text = text
        self.name = name
        self._check(tree.body)
        self._tree = tree.body

    def _check(self, node):
        if isinstance(node, ast.Constant):
            if isinstance(node.value, bool) or not isinstance(node.value, (int, float)):
                raise ValueError(f"only numbers are allowed as constants, got {node.value!r}")
        elif isinstance(node, ast.Name):
            if node.id not in _VARIABLES and node.id not in _CONSTANTS:
                raise ValueError(f"unknown name {node.id!r} (allowed: {', '.join(_VARIABLES + tuple(_CONSTANTS))} "
                                 f"and the functions {', '.join(sorted(_FUNCTIONS))})")
        elif isinstance(node, ast.BinOp):
            if type(node.op) not in _BINARY:
                raise ValueError(f"operator {type(node.op).__name__} is not allowed")
            self._check(node.left)
            self._check(node.right)
        elif isinstance(node, ast.UnaryOp):
            if not isinstance(node.op, (ast.UAdd, ast.USub, ast.Not)):
                raise ValueError(f"operator {type(node.op).__name__} is not allowed")
            self._check(node.operand)
        elif isinstance(node, ast.BoolOp):
            for v in node.values:
                self._check(v)
        elif isinstance(node, ast.Compare):
            if not all(type(op) in _COMPARE for op in node.ops):
                raise ValueError("only <, <=, >, >=, ==, != comparisons are allowed")
            self._check(node.left)
            for c in node.comparators:
                self._check(c)
        elif isinstance(node, ast.Call):
            if not isinstance(node.func, ast.Name) or node.func.id not in _FUNCTIONS:
                shown = node.func.id if isinstance(node.func, ast.Name) else ast.dump(node.func)[:40]
                raise ValueError(f"function {shown!r} is not allowed (allowed: {', '.join(sorted(_FUNCTIONS))})")
            if node.keywords:
                raise ValueError("keyword arguments are not allowed")
            for a in node.args:
                self._check(a)
        else:
            raise ValueError(f"{type(node).__name__} is not allowed in an expression")

    def __call__(self, points):
        """Evaluate on points ``(n, 3)``; returns an array ``(n,)``."""
        P = np.asarray(points, dtype=float)
        env = {"x": P[:, 0], "y": P[:, 1] if P.shape[1] > 1 else np.zeros(len(P)),
               "z": P[:, 2] if P.shape[1] > 2 else np.zeros(len(P))}
        env["r"] = np.sqrt(np.sum(P * P, axis=1))
        with np.errstate(all="ignore"):
            out = self._eval(self._tree, env)
        return np.broadcast_to(np.asarray(out, dtype=float), (len(P),)).copy()

    def _eval(self, node, env):
        if isinstance(node, ast.Constant):
            return float(node.value)
        if isinstance(node, ast.Name):
            return env[node.id] if node.id in env else _CONSTANTS[node.id]
        if isinstance(node, ast.BinOp):
            return _BINARY[type(node.op)](self._eval(node.left, env), self._eval(node.right, env))
        if isinstance(node, ast.UnaryOp):
            v = self._eval(node.operand, env)
            if isinstance(node.op, ast.Not):
                return np.logical_not(v)
            return -v if isinstance(node.op, ast.USub) else v
        if isinstance(node, ast.BoolOp):
            values = [np.asarray(self._eval(v, env), dtype=bool) for v in node.values]
            combine = np.logical_and if isinstance(node.op, ast.And) else np.logical_or
            out = values[0]
            for v in values[1:]:
                out = combine(out, v)
            return out
        if isinstance(node, ast.Compare):
            left = self._eval(node.left, env)
            out = True
            for op, comp in zip(node.ops, node.comparators):
                right = self._eval(comp, env)
                out = np.logical_and(out, _COMPARE[type(op)](left, right))
                left = right
            return out
        return _FUNCTIONS[node.func.id](*(self._eval(a, env) for a in node.args))

    def __repr__(self):
        return f"Expression({self.text!r})"


# ---------------------------------------------------------------------------------------
# schema
# ---------------------------------------------------------------------------------------
#: table -> allowed keys (the scene-file reference in docs/study.md lists them all)
SCENE_KEYS = {
    "": {"name", "description", "gel", "beads", "wall", "sphere", "ellipsoid", "superellipsoid", "energy",
         "solver", "output"},
    "gel": {"mesh", "radius", "mesh_size", "seed", "chi", "phi_ref", "elastic", "swelling_ratio", "network",
            "phi_initial", "region"},
    "gel.region": {"where", "phi_initial", "elastic"},
    "beads": {"count", "centers", "radius", "seed"},
    "wall": {"normal", "offset"},
    "sphere": {"center", "radius"},
    "ellipsoid": {"center", "radii"},
    "superellipsoid": {"center", "radii", "n"},
    "energy": {"functional", "prefactor", "parameters"},
    "solver": {"method", "max_iterations", "etol", "ctol"},
    "output": {"dir", "write", "free_reference", "image_resolution"},
}


def _line_of(text, path):
    """The line (1-based) of the key ``path`` (e.g. ``("gel", "region", 1, "where")``) in the
    TOML ``text``, or of its nearest enclosing key/table found; ``None`` if none is."""
    found = {}
    counts = {}
    header = ()
    for lineno, raw in enumerate(text.splitlines(), 1):
        line = raw.strip()
        m = re.match(r"^\[\[\s*([A-Za-z0-9_.\- ]+?)\s*\]\]", line) or re.match(r"^\[\s*([A-Za-z0-9_.\- ]+?)\s*\]", line)
        if m:
            names = [n.strip() for n in m.group(1).split(".")]
            resolved = []
            for i, n in enumerate(names):
                resolved.append(n)
                key = tuple(names[:i + 1])
                if key in counts and i < len(names) - 1:
                    resolved.append(counts[key])
            if line.startswith("[["):
                key = tuple(names)
                counts[key] = counts.get(key, -1) + 1
                resolved.append(counts[key])
            header = tuple(resolved)
            found.setdefault(header, lineno)
            if line.startswith("[[") and header[:-1] not in found:
                found[header[:-1]] = lineno
            continue
        m = re.match(r"^([A-Za-z0-9_\-]+)\s*=", line)
        if m:
            key = header + (m.group(1),)
            found.setdefault(key, lineno)
            rest = line[m.end():]
            for sub in re.finditer(r"([A-Za-z0-9_\-]+)\s*=", rest):  # inline-table keys
                found.setdefault(key + (sub.group(1),), lineno)
    path = tuple(path)
    for n in range(len(path), 0, -1):
        if path[:n] in found:
            return found[path[:n]]
    return None


def _key_text(path):
    out = ""
    for p in path:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else p)
    return out or "(top level)"


@dataclass
class Scene:
    """A validated scene (from :func:`load_scene` or :func:`parse_scene`).

    Attributes
    ----------
    data : dict
        The parsed TOML, every key checked.
    path : Path or None
        The scene file (relative mesh paths and the default output directory follow it).
    text : str
        The file's text (for line numbers in later errors).
    """

    data: dict
    path: Path = None
    text: str = ""

    @property
    def name(self):
        return self.data.get("name") or (self.path.stem if self.path else "scene")

    def error(self, key_path, message):
        """A :class:`SceneError` for the key at ``key_path``, with its line."""
        line = _line_of(self.text, key_path)
        where = f"{self.path or '<scene>'}" + (f":{line}" if line else "")
        return SceneError(f"{where}: {_key_text(key_path)}: {message}")

    def get(self, *path, default=None):
        d = self.data
        for p in path:
            try:
                d = d[p]
            except (KeyError, IndexError, TypeError):
                return default
        return d


def _toml():
    if sys.version_info >= (3, 11):
        import tomllib
    else:
        import tomli as tomllib
    return tomllib


def load_scene(path):
    """Read and validate the scene file ``path``; returns a :class:`Scene`.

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
    """Validate the TOML ``text`` of a scene; returns a :class:`Scene` (see :func:`load_scene`)."""
    tomllib = _toml()
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise SceneError(f"{path or '<scene>'}: not valid TOML: {err}") from None
    scene = Scene(data, Path(path) if path is not None else None, text)
    _validate(scene)
    return scene


# -- value checks -------------------------------------------------------------------------
def _number(scene, path, value, low=None, high=None, low_open=True, integer=False):
    ok = isinstance(value, (int, float)) and not isinstance(value, bool)
    if ok and integer:
        ok = isinstance(value, int)
    if ok:
        ok = math.isfinite(value) and (low is None or (value > low if low_open else value >= low)) and (
            high is None or value < high)
    if not ok:
        kind = "an integer" if integer else "a finite number"
        bounds = []
        if low is not None:
            bounds.append(f"{'>' if low_open else '>='} {low}")
        if high is not None:
            bounds.append(f"< {high}")
        raise scene.error(path, f"must be {kind}{' ' + ' and '.join(bounds) if bounds else ''}, got {value!r}")
    return value


def _vector(scene, path, value, size=3, positive=False):
    if isinstance(value, (int, float)) and not isinstance(value, bool) and positive:
        value = [value] * size
    if not isinstance(value, list) or len(value) != size or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in value):
        raise scene.error(path, f"must be a list of {size} finite numbers, got {value!r}")
    if positive and min(value) <= 0:
        raise scene.error(path, f"must be > 0, got {value!r}")
    return [float(v) for v in value]


def _field_value(scene, path, value, low=None, high=None):
    """A number or a restricted expression string."""
    if isinstance(value, str):
        try:
            return Expression(value, _key_text(path))
        except ValueError as err:
            raise scene.error(path, f"bad expression: {err}") from None
    return _number(scene, path, value, low=low, high=high)


def _keys(scene, path, table, schema):
    if not isinstance(table, dict):
        raise scene.error(path, f"must be a table, got {type(table).__name__}")
    for key in table:
        if key not in SCENE_KEYS[schema]:
            raise scene.error(tuple(path) + (key,), f"unknown key (allowed here: {', '.join(sorted(SCENE_KEYS[schema]))})")


def _tables(scene, key):
    value = scene.data.get(key, [])
    if isinstance(value, dict):
        value = [value]
    if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
        raise scene.error((key,), "must be a table or an array of tables ([[" + key + "]])")
    for i, t in enumerate(value):
        _keys(scene, (key, i), t, key)
    return value


def _validate(scene):
    from .study import OUTPUTS, _METHODS

    d = scene.data
    _keys(scene, (), d, "")
    for key in ("name", "description"):
        if key in d and not isinstance(d[key], str):
            raise scene.error((key,), f"must be a string, got {d[key]!r}")
    gel = d.get("gel")
    if gel is None:
        raise scene.error(("gel",), "a scene needs a [gel] table")
    _keys(scene, ("gel",), gel, "gel")
    if "mesh" in gel:
        if not isinstance(gel["mesh"], str):
            raise scene.error(("gel", "mesh"), f"must be a file name, got {gel['mesh']!r}")
        for k in ("radius", "mesh_size"):
            if k in gel:
                raise scene.error(("gel", k), "is for a generated ball; this scene reads its mesh from a file")
    for k in ("radius", "mesh_size", "phi_ref"):
        if k in gel:
            _number(scene, ("gel", k), gel[k], low=0.0)
    if "seed" in gel:
        _number(scene, ("gel", "seed"), gel["seed"], low=0, low_open=False, integer=True)
    if "chi" in gel:
        _number(scene, ("gel", "chi"), gel["chi"])
    if "swelling_ratio" in gel and "phi_initial" in gel:
        raise scene.error(("gel", "phi_initial"), "give either swelling_ratio or phi_initial, not both")
    if "swelling_ratio" in gel:
        _number(scene, ("gel", "swelling_ratio"), gel["swelling_ratio"], low=1.0)
    if "phi_initial" in gel:
        _field_value(scene, ("gel", "phi_initial"), gel["phi_initial"], low=0.0, high=1.0)
    if "elastic" in gel:
        _field_value(scene, ("gel", "elastic"), gel["elastic"], low=0.0)
    regions = gel.get("region", [])
    if isinstance(regions, dict):
        regions = [regions]
        gel["region"] = regions
    if not isinstance(regions, list):
        raise scene.error(("gel", "region"), "must be an array of tables ([[gel.region]])")
    for i, reg in enumerate(regions):
        path = ("gel", "region", i)
        _keys(scene, path, reg, "gel.region")
        if "where" not in reg:
            raise scene.error(path, "a region needs a where = \"...\" condition")
        if not isinstance(reg["where"], str):
            raise scene.error(path + ("where",), f"must be an expression string, got {reg['where']!r}")
        _field_value(scene, path + ("where",), reg["where"])
        if not ({"phi_initial", "elastic"} & set(reg)):
            raise scene.error(path, "a region sets phi_initial and/or elastic")
        if "phi_initial" in reg:
            _field_value(scene, path + ("phi_initial",), reg["phi_initial"], low=0.0, high=1.0)
        if "elastic" in reg:
            _field_value(scene, path + ("elastic",), reg["elastic"], low=0.0)
    if "beads" in d:
        b = d["beads"]
        _keys(scene, ("beads",), b, "beads")
        if ("count" in b) == ("centers" in b):
            raise scene.error(("beads",), "give exactly one of count or centers")
        if "radius" not in b:
            raise scene.error(("beads",), "beads need a radius")
        _number(scene, ("beads", "radius"), b["radius"], low=0.0)
        if "count" in b:
            _number(scene, ("beads", "count"), b["count"], low=1, low_open=False, integer=True)
        else:
            if not isinstance(b["centers"], list) or not b["centers"]:
                raise scene.error(("beads", "centers"), "must be a non-empty list of [x, y, z] centres")
            for i, c in enumerate(b["centers"]):
                _vector(scene, ("beads", "centers"), c)
        if "seed" in b:
            _number(scene, ("beads", "seed"), b["seed"], low=0, low_open=False, integer=True)
    for i, w in enumerate(_tables(scene, "wall")):
        for k in ("normal", "offset"):
            if k not in w:
                raise scene.error(("wall", i), f"a wall needs {k}")
        _vector(scene, ("wall", i, "normal"), w["normal"])
        if not any(w["normal"]):
            raise scene.error(("wall", i, "normal"), "must not be zero")
        _number(scene, ("wall", i, "offset"), w["offset"])
    for kind, size_key in (("sphere", "radius"), ("ellipsoid", "radii"), ("superellipsoid", "radii")):
        for i, t in enumerate(_tables(scene, kind)):
            for k in ("center", size_key):
                if k not in t:
                    raise scene.error((kind, i), f"a {kind} needs {k}")
            _vector(scene, (kind, i, "center"), t["center"])
            if size_key == "radius":
                _number(scene, (kind, i, "radius"), t["radius"], low=0.0)
            else:
                _vector(scene, (kind, i, "radii"), t["radii"], positive=True)
            if kind == "superellipsoid":
                _number(scene, (kind, i, "n"), t.get("n", 4), low=2, low_open=False)
    for i, e in enumerate(_tables(scene, "energy")):
        if not isinstance(e.get("functional"), str):
            raise scene.error(("energy", i, "functional") if "functional" in e else ("energy", i),
                              "an energy needs functional = \"<registered name>\"")
        import shapeopt as so

        if e["functional"] not in so.functionals.available():
            raise scene.error(("energy", i, "functional"), f"unknown functional {e['functional']!r} "
                                                           f"(registered: {', '.join(so.functionals.available())})")
        if "prefactor" in e:
            _number(scene, ("energy", i, "prefactor"), e["prefactor"])
        params = e.get("parameters", {})
        if not isinstance(params, dict):
            raise scene.error(("energy", i, "parameters"), "must be a table of name = value")
        for k, v in params.items():
            ok = (isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)) or (
                isinstance(v, list) and all(isinstance(t, (int, float)) and not isinstance(t, bool) for t in v))
            if not ok:
                # strings could reach a functional's own (sympy) parser: numbers only
                raise scene.error(("energy", i, "parameters", k), f"must be a number or a list of numbers, got {v!r}")
    s = d.get("solver", {})
    _keys(scene, ("solver",), s, "solver")
    if "method" in s and (not isinstance(s["method"], str) or not all(m in _METHODS for m in s["method"].split("+"))):
        raise scene.error(("solver", "method"), f"must be one of {', '.join(_METHODS)} (or several joined by '+'), "
                                                f"got {s['method']!r}")
    if "max_iterations" in s:
        _number(scene, ("solver", "max_iterations"), s["max_iterations"], low=1, low_open=False, integer=True)
    for k in ("etol", "ctol"):
        if k in s:
            _number(scene, ("solver", k), s[k], low=0.0)
    o = d.get("output", {})
    _keys(scene, ("output",), o, "output")
    if "dir" in o and not isinstance(o["dir"], str):
        raise scene.error(("output", "dir"), f"must be a directory name, got {o['dir']!r}")
    if "write" in o:
        if not isinstance(o["write"], list) or not all(isinstance(w, str) for w in o["write"]):
            raise scene.error(("output", "write"), f"must be a list of output names ({', '.join(OUTPUTS)})")
        for w in o["write"]:
            if w not in OUTPUTS:
                raise scene.error(("output", "write"), f"unknown output {w!r} (known: {', '.join(OUTPUTS)})")
        if {"contact"} & set(o["write"]) and "beads" not in d:
            raise scene.error(("output", "write"), "the contact output needs [beads]")
    if "free_reference" in o and not isinstance(o["free_reference"], bool):
        raise scene.error(("output", "free_reference"), f"must be true or false, got {o['free_reference']!r}")
    if "image_resolution" in o:
        _number(scene, ("output", "image_resolution"), o["image_resolution"], low=8, low_open=False, integer=True)


# ---------------------------------------------------------------------------------------
# building and running
# ---------------------------------------------------------------------------------------
@dataclass
class SceneResult:
    """What :func:`run_scene` produced.

    Attributes
    ----------
    scene : Scene
    out_dir : Path
    reference, free, confined : shapeopt.Mesh
        ``free`` is ``None`` unless the scene asked for the free reference state.
    bead_centers : ndarray or None
    V_i, V_free, V_conf : float (``V_free`` None without a free state)
    c : float or None
        Swelling suppression (percent) when the free state was computed.
    stages : dict of StageResult
    analysis : shapeopt_hydrogel.study.Analysis
    timings : dict
    files : list of Path
    """

    scene: Scene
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

    def summary(self):
        """The JSON-ready summary written to ``summary.json``."""
        from .study import _jsonable, closest_distance, mesh_statistics, package_versions

        out = {"scene": self.scene.data, "scene_file": str(self.scene.path) if self.scene.path else None,
               "built": self.built, "mesh": mesh_statistics(self.reference),
               "V_i": self.V_i, "V_free": self.V_free, "V_conf": self.V_conf, "c": self.c,
               "solver": {k: v.as_dict() for k, v in self.stages.items()}, "timings": self.timings,
               "versions": package_versions()}
        if self.bead_centers is not None:
            out["beads"] = {"centers": self.bead_centers, "closest_distance": closest_distance(self.bead_centers)}
        if self.analysis.hertz is not None:
            h = self.analysis.hertz
            out["hertz"] = {"a": h.a, "d0": h.d0, "r_squared": h.r_squared, "n_points": h.n_points}
        return _jsonable(out)

    def table(self):
        """The terminal table."""
        from .study import _format_table

        rows = [("V_i", f"{self.V_i:.6f}")]
        if self.V_free is not None:
            rows.append(("V_free", f"{self.V_free:.6f}  (V/V_i = {self.V_free / self.V_i:.4f})"))
        rows.append(("V_conf", f"{self.V_conf:.6f}  (V/V_i = {self.V_conf / self.V_i:.4f})"))
        if self.c is not None:
            rows.append(("c", f"{self.c:.2f} %"))
        for name, st in self.stages.items():
            rows.append((f"{name} solve", f"{st.iterations} it, {st.seconds:.2f} s, "
                                          f"{'converged' if st.converged else 'NOT converged'} ({st.criterion})"))
        rows.append(("wall time", "  ".join(f"{k} {v:.2f}s" for k, v in self.timings.items())))
        return _format_table(rows, f"hydrogel run: {self.scene.name}")


def _region_field(scene, reference, base, key, low, high, centroids, regions):
    """Per-element values of ``key`` (phi_initial or elastic): the gel's base value, then
    each region that sets it, in order (later regions win)."""
    from shapeopt import Field

    def values(v, path):
        if isinstance(v, (int, float)):
            return np.full(len(centroids), float(v))
        out = Expression(v, _key_text(path))(centroids)
        bad = ~np.isfinite(out) | (out <= low) | ((out >= high) if high is not None else False)
        if np.any(bad):
            i = int(np.flatnonzero(bad)[0])
            rng = f"({low}, {high})" if high is not None else f"> {low}"
            raise scene.error(path, f"evaluates to {out[i]!r} at the element centroid {centroids[i].round(4).tolist()}, "
                                    f"outside {rng}")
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


def _build(scene, progress):
    """Everything the scene names, without writing anything: reference mesh, gel, obstacles,
    energies.  Errors name the key."""
    import shapeopt as so

    from .analysis import element_centroids
    from .beads import place_beads
    from .hydrogel import Hydrogel, phi0_for_swelling_ratio
    from .obstacles import Beads, Ellipsoid, Plane, Sphere, Superellipsoid

    gel = scene.data["gel"]
    built = {"energies": ["Hydrogel"], "constraints": []}
    if "mesh" in gel:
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
    else:
        try:
            reference = so.meshgen.ball(radius=float(gel.get("radius", 1.0)), h=float(gel.get("mesh_size", 0.3)),
                                        seed=int(gel.get("seed", 0)))
        except ShapeOptError as err:
            raise scene.error(("gel", "mesh_size"), str(err)) from None
    chi = float(gel.get("chi", 0.499))
    phi_ref = float(gel.get("phi_ref", 0.0359465))
    elastic_base = gel.get("elastic", 1.0)
    if "phi_initial" in gel:
        phi_base = gel["phi_initial"]
    else:
        if not isinstance(elastic_base, (int, float)):
            raise scene.error(("gel", "swelling_ratio"), "needs a uniform elastic; with a varying elastic give phi_initial")
        try:
            phi_base = phi0_for_swelling_ratio(float(gel.get("swelling_ratio", 3.0)), chi=chi, phi_ref=phi_ref,
                                               elastic=float(elastic_base))
        except ShapeOptError as err:
            raise scene.error(("gel", "swelling_ratio"), str(err)) from None
    regions = gel.get("region", [])
    centroids = element_centroids(reference)
    phi0 = _region_field(scene, reference, phi_base, "phi_initial", 0.0, 1.0, centroids, regions)
    elastic = _region_field(scene, reference, elastic_base, "elastic", -1e-300, None, centroids, regions)
    try:
        hydrogel = Hydrogel.flory_rehner(reference, chi=chi, phi_initial=phi0, phi_ref=phi_ref, elastic=elastic)
    except ShapeOptError as err:
        raise scene.error(("gel",), str(err)) from None
    built["phi0"] = phi0 if isinstance(phi0, float) else "field"
    network = gel.get("network", "neo-hookean")
    if network not in ("neo-hookean", "isotropic"):
        raise scene.error(("gel", "network"), f"must be 'neo-hookean' or 'isotropic', got {network!r}")
    built["network"] = network

    obstacles, centers, bead_radius = [], None, None
    if "beads" in scene.data:
        b = scene.data["beads"]
        bead_radius = float(b["radius"])
        if "centers" in b:
            centers = np.array(b["centers"], dtype=float)
        else:
            R = float(np.linalg.norm(reference.vertices[reference.boundary(0)], axis=1).max())
            with StageProgress("beads", None, progress):
                centers = place_beads(int(b["count"]), bead_radius, R, seed=int(b.get("seed", 0)))
        obstacles.append(Beads(centers, bead_radius))
        built["constraints"].append(f"Beads({len(centers)}, radius={bead_radius:g})")
    for w in scene.data.get("wall", []):
        obstacles.append(Plane(w["normal"], w["offset"]))
        built["constraints"].append(repr(obstacles[-1]))
    for t in scene.data.get("sphere", []):
        obstacles.append(Sphere(t["center"], t["radius"]))
        built["constraints"].append(repr(obstacles[-1]))
    for t in scene.data.get("ellipsoid", []):
        obstacles.append(Ellipsoid(t["center"], _vector(scene, (), t["radii"], positive=True)))
        built["constraints"].append(repr(obstacles[-1]))
    for t in scene.data.get("superellipsoid", []):
        obstacles.append(Superellipsoid(t["center"], _vector(scene, (), t["radii"], positive=True), n=t.get("n", 4)))
        built["constraints"].append(repr(obstacles[-1]))
    # a bead or obstacle that already cuts into the reference gel cannot be satisfied from there
    bnd = reference.vertices[reference.boundary(0)]
    for obstacle, label in zip(obstacles, built["constraints"]):
        if np.any(obstacle.values_at(bnd) < -1e-9):
            raise SceneError(f"{scene.path or '<scene>'}: the obstacle {label} overlaps the initial gel "
                             f"(a boundary vertex starts inside it); move it outwards")

    extra = []
    if network == "neo-hookean":
        from .shear import NetworkShear

        extra.append((NetworkShear.for_gel(hydrogel), 1.0))
        built["energies"].append("NetworkShear")
    for i, e in enumerate(scene.data.get("energy", [])):
        cls = so.functionals.get(e["functional"])
        params = {k: (np.array(v, dtype=float) if isinstance(v, list) else v) for k, v in e.get("parameters", {}).items()}
        try:
            functional = cls(**params)
        except TypeError as err:
            raise scene.error(("energy", i, "parameters"), f"{e['functional']} does not take these parameters: {err}") from None
        except ShapeOptError as err:
            raise scene.error(("energy", i, "parameters"), str(err)) from None
        extra.append((functional, float(e.get("prefactor", 1.0))))
        built["energies"].append(e["functional"])
    return reference, hydrogel, obstacles, centers, bead_radius, extra, built


def run_scene(scene, out_dir=None, progress=True):
    """Build and run a validated :class:`Scene`; returns a :class:`SceneResult`.

    The output directory is ``out_dir``, else the scene's ``output.dir`` (relative to the
    scene file), else ``results/<scene name>``.  It is created only after the whole scene is
    built (every error in the scene comes before any file is written).
    """
    import shapeopt as so

    from .study import analyze, confine, solve_equilibrium, swelling_suppression, write_outputs

    t0 = time.perf_counter()
    timings = {}
    out = scene.get("output", default={})
    outputs = list(out.get("write", ["summary", "meshes"]))
    if out_dir is None:
        if "dir" in out:
            out_dir = Path(out["dir"])
            if not out_dir.is_absolute() and scene.path is not None:
                out_dir = scene.path.parent / out_dir
        else:
            out_dir = Path("results") / scene.name
    out_dir = Path(out_dir)
    with StageProgress("build", None, progress) as bar:
        reference, gel, obstacles, centers, bead_radius, extra, built = _build(scene, progress)
    timings["build"] = bar.seconds
    s = scene.get("solver", default={})
    solver = {"method": s.get("method", "newton"), "max_iterations": int(s.get("max_iterations", 500)),
              "etol": float(s.get("etol", 1e-10)), "ctol": float(s.get("ctol", 1e-10))}
    need_free = bool(out.get("free_reference", False)) or bool({"slice", "profiles"} & set(outputs))
    stages = {}
    free = None
    if need_free:
        free = reference.copy()
        problem = so.OptimizationProblem(free)
        problem.add_energy(gel)
        for functional, prefactor in extra:
            problem.add_energy(functional, prefactor=prefactor)
        stages["free"] = solve_equilibrium(problem, free, "free", progress=progress, **solver)
        timings["free"] = stages["free"].seconds
    confined, stages["confined"] = confine(reference, gel, obstacles, progress=progress, extra_energies=extra, **solver)
    timings["confined"] = stages["confined"].seconds
    with StageProgress("analysis", None, progress) as bar:
        analysis = analyze(free, confined, gel, centers, bead_radius, outputs=outputs,
                           image_resolution=int(out.get("image_resolution", 128)))
    timings["analysis"] = bar.seconds
    vol = so.Volume()
    V_i, V_conf = float(vol.total(reference)), float(vol.total(confined))
    V_free = float(vol.total(free)) if free is not None else None
    c = swelling_suppression(V_i, V_free, V_conf) if free is not None and V_free > V_i else None
    result = SceneResult(scene, out_dir, reference, free, confined, centers, V_i, V_free, V_conf, c, stages,
                         analysis, timings, built=built)
    with StageProgress("output", None, progress) as bar:
        result.files = write_outputs(out_dir, [o for o in outputs if o != "summary"], gel, free, confined, centers,
                                     bead_radius, analysis, history=stages, label=scene.name)
    timings["output"] = bar.seconds
    timings["total"] = time.perf_counter() - t0
    if "summary" in outputs:
        from .study import _write_json

        result.files.append(_write_json(out_dir / "summary.json", result.summary()))
    return result
