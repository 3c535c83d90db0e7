"""Names a package loads on first use (PEP 562), so that importing it stays light.

``import shapeopt`` must not load numpy and scipy: the ``hydrogel`` command reports a bad
option before any solver loads.  A package lists which module defines each of its names and
calls :func:`lazy_names` once; the module is imported the first time the name is asked for,
and the value is kept in the package so later lookups are ordinary attribute reads.
"""

from __future__ import annotations

import importlib
from typing import Any, Callable, Iterable

__all__ = ["lazy_names"]


def lazy_names(package: dict[str, Any], names: dict[str, str], modules: dict[str, str] | None = None,
               computed: dict[str, Callable[[], Any]] | None = None) -> tuple[Callable[[str], Any],
                                                                            Callable[[], Iterable[str]]]:
    """``(__getattr__, __dir__)`` for the package whose ``globals()`` is ``package``.

    ``names`` maps each name to the module defining it (absolute, or relative to the package
    as ``".module"``); ``modules`` maps attribute names to whole modules; ``computed`` maps a
    name to a function giving its value (``__version__``, read from the distribution only
    when asked for).
    """
    modules, computed = modules or {}, computed or {}
    owner = package["__name__"]

    def load(module):
        return importlib.import_module(module, owner) if module.startswith(".") else importlib.import_module(module)

    def __getattr__(name):
        if name in computed:
            value = computed[name]()
        elif name in modules:
            value = load(modules[name])
        elif name in names:
            value = getattr(load(names[name]), name)
        else:
            raise AttributeError(f"module {owner!r} has no attribute {name!r}")
        package[name] = value
        return value

    def __dir__():
        return sorted(set(package) | set(names) | set(modules) | set(computed))

    return __getattr__, __dir__
