"""A sweep over keys of a scene: the scene with each combination of grid values set, as
:class:`~shapeopt_hydrogel.study.grid.SweepCase` s that the study's sweep runs
(:func:`~shapeopt_hydrogel.study.sweep.sweep`); each case builds its scene whole (free state
included) with :func:`scene_case`."""

import copy
from itertools import product
from pathlib import Path

from shapeopt.errors import ParameterError

from ..study.grid import SweepCase, range_values
from ..study.records import parameter_hash
from .build import build_case
from .document import Scene, toml_module
from .schema import validate

__all__ = ["scene_cases", "scene_case"]


def _toml_value(text):
    """A grid value given on the command line, read as TOML would (``0.3``, ``20``,
    ``true``, ``"newton"``), a bare word as a string."""
    try:
        return toml_module().loads(f"v = {text}")["v"]
    except Exception:
        return text


def _grid_values(key, values):
    """The values of ``--grid key=...``: a list, or its text (comma-separated TOML values
    and ranges ``start:stop:step``)."""
    if isinstance(values, str):
        items = [t.strip() for t in values.split(",") if t.strip()]
        values = []
        for item in items:
            if ":" in item:
                number = float if any(c in item for c in ".eE") else int
                values.extend(range_values(item, number, f"--grid {key}"))
            else:
                values.append(_toml_value(item))
    if not values:
        raise ParameterError(f"--grid {key} needs at least one value")
    return list(values)


def scene_cases(scene, grid):
    """The cases of a sweep over keys of a scene: ``grid`` maps a dotted key
    (``"beads.count"``, ``"gel.mesh_size"``, ``"beads.seed"``) to its values (a list, or
    the text of :func:`~shapeopt_hydrogel.study.grid.parse_values`' forms).  Every case's
    scene is validated before any runs (a bad key or value is a
    :class:`~shapeopt_hydrogel.scene.SceneError`)."""
    if not grid:
        raise ParameterError("a scene sweep needs at least one --grid KEY=VALUES")
    keys = list(grid)
    values = [_grid_values(key, grid[key]) for key in keys]
    path = None if scene.path is None else str(scene.path)
    cases = []
    for combo in product(*values):
        data = copy.deepcopy(scene.data)
        for key, value in zip(keys, combo):
            *tables, last = key.split(".")
            d = data
            for t in tables:
                d = d.setdefault(t, {})
                if not isinstance(d, dict):
                    raise ParameterError(f"--grid {key}: {t} is not a table of the scene")
            d[last] = value
        validate(Scene(data, scene.path, scene.text))
        cases.append(SweepCase(grid=dict(zip(keys, combo)), hash=parameter_hash({"scene": data}),
                               identity={"scene": data}, build=scene_case, arguments=(data, path, scene.text)))
    return cases


def scene_case(data, path, text):
    """The case of the scene ``data`` (read from the file ``path``, whose ``text`` it is):
    every stage it names, no files.  Returns ``(case, timings)`` (a sweep's case builder)."""
    case, _ = build_case(Scene(data, None if path is None else Path(path), text), False)
    return case, {}
