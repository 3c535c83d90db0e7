"""How the optimizers say they took a fallback the user did not ask for: a
:class:`~shapeopt.ShapeOptWarning` pointed at the user's own line, unless the user named the
fallback (:class:`Unchosen` tells a default from a choice)."""

from __future__ import annotations

import sys
import warnings
from typing import TYPE_CHECKING, Any

from ..errors import ShapeOptWarning

if TYPE_CHECKING:
    from types import FrameType

__all__ = ["Unchosen", "fallback_chosen", "warn_fallback", "choose_method_hint"]


class Unchosen(str):
    """An option's default that the user did not choose: equal to (and printed as) the plain
    string, but recognisable, so that a fallback taken on it is announced, while one the
    user named (even the same one) runs silently."""

    __slots__ = ()


def fallback_chosen(options: Any) -> bool:
    """Whether the user named Newton's ``fallback`` (then taking it needs no warning)."""
    return not isinstance(options.fallback, Unchosen)


def warn_fallback(message: str) -> None:
    """``message`` as a :class:`~shapeopt.ShapeOptWarning` attributed to the first caller
    outside shapeopt (the line of the script that started the run), however deep in the
    library the fallback was taken."""
    frame: FrameType | None = sys._getframe(1)
    level = 2
    while frame is not None and frame.f_globals.get("__name__", "").partition(".")[0] == "shapeopt":
        frame, level = frame.f_back, level + 1
    warnings.warn(message, ShapeOptWarning, stacklevel=level)


def choose_method_hint(fallback):
    """The end of every fallback warning: how to choose the method and silence it."""
    return (f"or choose the method yourself: opt.{fallback}(n), or newton(n, fallback={fallback!r}) to take this "
            "fallback without a warning")
