"""Functionals: the protocol, the built-ins and the plugin registry.

``so.functionals.get(name)``, ``so.functionals.available()`` and attribute access
(``so.functionals.Hydrogel``) resolve names through the ``shapeopt.functionals`` entry points.
"""

from __future__ import annotations

from .base import Elements, Functional
from .packed import PackedHessians
from .registry import available, get, refresh

__all__ = ["Elements", "Functional", "PackedHessians", "available", "get", "refresh"]


def __getattr__(name: str) -> type:
    if name.startswith("_"):
        raise AttributeError(name)
    from ..errors import PluginError

    try:
        return get(name)
    except PluginError as exc:
        raise AttributeError(str(exc)) from None


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(available()))
