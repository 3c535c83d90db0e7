"""Scene files: a declarative TOML description of a gel, its obstacles, extra energies,
solver settings and outputs, run by ``hydrogel run SCENE.toml``.

A scene is untrusted input.  It is parsed with ``tomllib`` (``tomli`` before Python 3.11),
then every key and value is validated before anything is built or written: an unknown key or
a bad value raises :class:`SceneError` naming the key and its line in the file.  Expressions
(spatially varying fields and region conditions) are parsed by a small interpreter over
Python's ``ast`` that accepts only numbers, the coordinates ``x, y, z, r``, the constants
``pi, e``, arithmetic, comparisons, ``and/or/not`` and a fixed list of math functions;
nothing is ever passed to ``eval``.  Only what the scene names is built (energies,
constraints, the free reference state, the analyses of the requested outputs), and it runs
through the study's one pipeline (:mod:`shapeopt_hydrogel.study.pipeline`).

The modules: :mod:`.expression` (the restricted interpreter), :mod:`.document` (a scene file,
its errors and their lines), :mod:`.values` (the value checks), :mod:`.obstacle_kinds` (the
one table of obstacle kinds), :mod:`.schema` (the allowed keys and the validation),
:mod:`.build` (a validated scene -> the pipeline's case), :mod:`.run` (:func:`run_scene`),
:mod:`.result` (:class:`SceneResult`), :mod:`.grid` (a sweep over a scene's keys:
:func:`scene_cases`, run by the study's sweep).

See docs/study.md for the reference of every key and a complete example.
"""

from typing import TYPE_CHECKING

from shapeopt.lazy import lazy_names

if TYPE_CHECKING:  # what the lazy names below are, for type checkers and the API reference
    from .build import build_case
    from .document import Scene, SceneError
    from .expression import Expression
    from .grid import scene_cases
    from .obstacle_kinds import OBSTACLE_KINDS, ObstacleKind
    from .result import SceneResult
    from .run import run_scene
    from .schema import SCENE_KEYS, load_scene, parse_scene

# name -> the module defining it, imported on first use: ``hydrogel run`` reads and checks
# a scene (:mod:`.schema`) before the study's solvers load, so a typo fails at once
_LAZY = {
    "build_case": "build",
    "Scene": "document",
    "SceneError": "document",
    "Expression": "expression",
    "scene_cases": "grid",
    "OBSTACLE_KINDS": "obstacle_kinds",
    "ObstacleKind": "obstacle_kinds",
    "SceneResult": "result",
    "run_scene": "run",
    "SCENE_KEYS": "schema",
    "load_scene": "schema",
    "parse_scene": "schema",
}

__all__ = ["SceneError", "Scene", "SceneResult", "Expression", "load_scene", "parse_scene", "run_scene",
           "SCENE_KEYS", "OBSTACLE_KINDS", "ObstacleKind", "build_case", "scene_cases"]


__getattr__, __dir__ = lazy_names(globals(), {name: "." + module for name, module in _LAZY.items()})
