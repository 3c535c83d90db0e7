"""Geometry the solvers and checks ask for: obstacles that know their own geometry
(:class:`Obstacle`, and :class:`LevelSetGeometry` for any level set), exact closest points of
segments and triangles, point location in a mesh, and the check of a solved body against its
obstacles (:func:`check_geometry`: no face inside an obstacle, no obstacle inside the body).

See :mod:`shapeopt.geometry.obstacle` for the protocol an obstacle implements.
"""

from .check import check_geometry
from .check_report import GeometryError, GeometryReport
from .levelset import LevelSetGeometry
from .locate import locate_points
from .obstacle import QUARTER_TURN_SAGITTA, Obstacle, Proximity
from .primitives import barycentric_lattice, circumradii, closest_barycentric, closest_points, project_to_simplex

__all__ = ["Obstacle", "Proximity", "LevelSetGeometry", "QUARTER_TURN_SAGITTA", "closest_points",
           "closest_barycentric", "circumradii", "project_to_simplex", "barycentric_lattice", "locate_points",
           "check_geometry", "GeometryReport", "GeometryError"]
