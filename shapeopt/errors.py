"""The exceptions and warnings of shapeopt.

Every error the library raises on bad input is a :class:`ShapeOptError`, so a script can
catch them all at once; the subclasses say which layer complained.  Messages name the
offending element, parameter, file or line, and say what to change.
"""

from __future__ import annotations


class ShapeOptError(Exception):
    """Base class of every error raised by shapeopt and its plugins."""


class MeshError(ShapeOptError, ValueError):
    """A mesh is malformed: bad shapes, ids out of range, repeated vertices, NaNs."""


class SelectionError(ShapeOptError, ValueError):
    """A selection does not fit its mesh."""


class FieldError(ShapeOptError, ValueError):
    """A field's values do not fit its mesh, grade or partner field."""


class FunctionalError(ShapeOptError, ValueError):
    """A functional cannot be evaluated on the mesh it was given."""


class ParameterError(ShapeOptError, ValueError):
    """A parameter is NaN, of the wrong type, or outside its valid range."""


class PluginError(ShapeOptError, LookupError):
    """A functional name is not registered, or its plugin failed to load."""


class MeshFormatError(ShapeOptError, ValueError):
    """A mesh file is malformed; the message names the file and the line."""

    def __init__(self, message: str, path: str | None = None, line: int | None = None) -> None:
        self.path: str | None = path
        self.line: int | None = line
        where = ""
        if path is not None:
            where = f"{path}"
            if line is not None:
                where += f":{line}"
            where += ": "
        super().__init__(where + message)


class OptimizationError(ShapeOptError, RuntimeError):
    """An optimizer cannot proceed (e.g. an infeasible constraint set)."""


class ShapeOptWarning(UserWarning):
    """A suspicious but recoverable state (an element close to inverting, a slow solver)."""


class InsufficientMemoryError(ShapeOptError, MemoryError):
    """A computation would need more memory than this machine has available; raised before
    allocating, with the estimate and what to change."""
