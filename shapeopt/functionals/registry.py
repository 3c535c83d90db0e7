"""Functional discovery through the ``shapeopt.functionals`` entry-point group.

Built-ins and plugins are found the same way: each distribution lists ``Name = module:Class``
under ``[project.entry-points."shapeopt.functionals"]``.  Classes load on first use and are
cached; a plugin that fails to import gives a warning naming it, not a crash.
"""

from __future__ import annotations

import warnings
from importlib.metadata import EntryPoint, entry_points

from ..errors import PluginError, ShapeOptWarning

GROUP = "shapeopt.functionals"

_entry_points: dict[str, EntryPoint] | None = None
_loaded: dict[str, type] = {}


def _points() -> dict[str, EntryPoint]:
    global _entry_points
    if _entry_points is None:
        found: dict[str, EntryPoint] = {}
        for ep in entry_points(group=GROUP):
            found.setdefault(ep.name, ep)
        _entry_points = found
    return _entry_points


def refresh() -> None:
    """Forget what was discovered (after installing a plugin in a running session)."""
    global _entry_points
    _entry_points = None
    _loaded.clear()


def available() -> list[str]:
    """Sorted names of every registered functional (built-ins and plugins)."""
    return sorted(_points())


def get(name: str) -> type:
    """The functional class registered under ``name``."""
    if name in _loaded:
        return _loaded[name]
    points = _points()
    if name not in points:
        names = ", ".join(available()) or "none (is shapeopt installed? pip install -e .)"
        raise PluginError(f"no functional named {name!r} is registered; available: {names}")
    ep = points[name]
    try:
        cls = ep.load()
    except Exception as exc:
        warnings.warn(f"the functional plugin {name!r} ({ep.value}) failed to load: {exc}", ShapeOptWarning, stacklevel=2)
        raise PluginError(f"the functional {name!r} is registered by {ep.value} but failed to load: {exc}") from exc
    _loaded[name] = cls
    return cls
