"""Meshes: the :class:`Mesh` container, simplex measures and connectivity."""

from .mesh import Mesh
from . import measure, topology

__all__ = ["Mesh", "measure", "topology"]
