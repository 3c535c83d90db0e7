"""Argument checks shared by the generators: each returns the argument in the form the
generators compute with, or raises a :class:`~shapeopt.errors.ParameterError` naming it."""

from __future__ import annotations

from typing import Any

import numpy as np

from .._typing import FloatArray
from ..arguments import positive
from ..errors import ParameterError

__all__ = ["dimension", "point", "positive"]


def point(name: str, value: Any, dim: int) -> FloatArray:
    """``value`` as ``dim`` finite coordinates; ``None`` is the origin."""
    if value is None:
        return np.zeros(dim)
    p = np.asarray(value, dtype=float).ravel()
    if p.shape != (dim,) or not np.all(np.isfinite(p)):
        raise ParameterError(f"{name} must be {dim} finite coordinates, got {value!r}")
    return p


def dimension(dim: Any) -> int:
    """``dim`` as one of the dimensions a generator meshes: 1, 2 or 3."""
    if dim not in (1, 2, 3):
        raise ParameterError(f"dim must be 1, 2 or 3, got {dim!r}")
    return int(dim)
