"""Checks of the numbers a user passes, shared across the framework and its plugins: each
returns the value in the form the code computes with, or raises a
:class:`~shapeopt.errors.ParameterError` that names the argument and what it must be."""

from __future__ import annotations

import math
from typing import Any

from .errors import ParameterError

__all__ = ["positive"]


def positive(name: str, value: Any) -> float:
    """``value`` as a positive finite float."""
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a positive number, got {value!r}") from None
    if not math.isfinite(value) or value <= 0:
        raise ParameterError(f"{name} must be a positive finite number, got {value!r}")
    return value
