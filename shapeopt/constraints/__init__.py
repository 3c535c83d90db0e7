"""Constraints: the protocol, the functional-based constraints, obstacles held at vertices or
on the whole surface, the surface kept from itself (:class:`SelfContact`, a barrier term),
their rows, and the algebra (projection, active sets, reprojection) on flat vectors."""

from .barrier import RowBarrier
from .base import Constraint
from .functional import ConstraintBarrier, GlobalConstraint, LocalConstraint
from .obstacle import ObstacleConstraint
from .surface import SurfaceContact
from .projection import (
    active_rows,
    constraint_violation,
    gram_solve,
    project,
    project_with_active_set,
    reproject,
)
from .rotation import MeanRotation
from .rows import ConstraintRows
from .self_contact import SelfContact

__all__ = [
    "Constraint", "GlobalConstraint", "LocalConstraint", "ConstraintBarrier", "ConstraintRows", "MeanRotation",
    "ObstacleConstraint", "RowBarrier", "SelfContact", "SurfaceContact",
    "active_rows", "constraint_violation", "gram_solve", "project", "project_with_active_set", "reproject",
]
