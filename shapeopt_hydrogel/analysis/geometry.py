"""Geometric checks of a confined gel: the framework's :func:`shapeopt.geometry.check_geometry`
(do the gel's boundary *faces*, not only its vertices, stay out of the obstacles?), worded for
a gel, and with beads the study keeps as arrays (centres and one radius) checked as the
:class:`~shapeopt_hydrogel.obstacles.Beads` they stand for."""

import numpy as np

from shapeopt.errors import ParameterError
from shapeopt.geometry import circumradii, closest_points
from shapeopt.geometry.check import Measured, chord_error
from shapeopt.geometry.check import check_geometry as check_body_geometry
from shapeopt.geometry.check_report import CenterInside, GeometryError, GeometryReport, ObstacleCheck, Wording

from ..obstacles import Beads

__all__ = [
    "GeometryError", "GeometryReport", "ObstacleCheck", "CenterInside", "check_geometry",
    "closest_points", "chord_error", "circumradii", "GEL",
]

#: how the problems name a gel and what to refine: the mesher's option for the surface
GEL = Wording(body="gel", refine="refine the gel's surface (--surface-mesh-size) near {where}")
#: the same where the beads held the gel at its vertices only: holding the whole surface
#: (--contact surface) keeps every face out, however large the faces grow
GEL_AT_VERTICES = Wording(body="gel", refine="refine the gel's surface (--surface-mesh-size) near {where}, or hold "
                                              "its whole surface (--contact surface)")


def _bead_arrays(mesh, obstacles, bead_centers, bead_radius):
    """The beads given as arrays, unless the same :class:`Beads` is among the obstacles:
    ``(centres, radius or None)`` or None."""
    if bead_radius is not None and bead_centers is None:
        raise ParameterError("bead_radius needs bead_centers")
    if bead_centers is None:
        return None
    C = np.array(bead_centers, dtype=float)
    C = C[None, :] if C.ndim == 1 else C
    if C.ndim != 2 or C.shape[1] != mesh.dim or not np.all(np.isfinite(C)):
        raise ParameterError(f"bead_centers must be a finite (n_beads, {mesh.dim}) array, got shape "
                             f"{np.shape(bead_centers)}")
    if bead_radius is not None:
        bead_radius = float(bead_radius)
        if not (np.isfinite(bead_radius) and bead_radius > 0):
            raise ParameterError(f"bead_radius must be finite and > 0, got {bead_radius!r}")
    same = any(getattr(o, "kind", None) == "bead" and o.interior_points()[0].shape == C.shape
               and np.array_equal(o.interior_points()[0], C) and (bead_radius is None or o.scale == bead_radius)
               for o in obstacles)
    return None if same or not C.shape[0] else (C, bead_radius)


def check_geometry(mesh, obstacles, reference=None, bead_centers=None, bead_radius=None, boundary=None,
                   held=None, self_intersecting=None):
    """Check that a confined gel's boundary *faces*, not only its vertices, stay out of the
    obstacles (:func:`shapeopt.geometry.check_geometry`, whose docstring says how).

    Parameters
    ----------
    mesh : shapeopt.Mesh
        The confined gel: tetrahedra in 3D (triangles in 2D).
    obstacles : obstacle or iterable of obstacles
        Anything that implements :class:`shapeopt.geometry.Obstacle` (``Sphere``, ``Beads``,
        ``Plane``, ``Ellipsoid``, ``Superellipsoid``, any ``ScalarPotential``, a plugin's
        obstacle), as given to the one-sided constraints.
    reference : shapeopt.Mesh, optional
        The same mesh in its reference state: elements whose orientation differs from it are
        reported as inverted.
    bead_centers : array_like (n_beads, dim), optional
        Beads known as arrays (as the study stores them): checked like
        ``Beads(bead_centers, bead_radius)`` (once, if that obstacle is among ``obstacles``);
        without ``bead_radius`` only their centres are tested for lying inside the gel.
    bead_radius : float, optional
    boundary : shapeopt.Selection or array_like of int, optional
        The faces to test: a selection (its boundary faces) or face ids into
        ``mesh.cells(dim - 1)``.  Default: the whole boundary.
    held : str or sequence of str, optional
        How the solve held the surface against each obstacle: ``"vertices"`` (default) or
        ``"surface"``.
    self_intersecting : bool, optional
        Whether the gel's surface intersects itself, where the solve kept it from itself
        (:class:`shapeopt.constraints.SelfContact`): a problem when True.

    Returns
    -------
    GeometryReport
        ``report.ok``, ``report.problems``; ``report.raise_if_failed()`` raises
        :class:`GeometryError`.
    """
    listed = [] if obstacles is None else list(obstacles) if isinstance(obstacles, (list, tuple)) \
        or not hasattr(obstacles, "point_proximity") else [obstacles]
    extra = _bead_arrays(mesh, listed, bead_centers, bead_radius)
    added, loose = [], None
    if extra is not None and extra[1] is not None:
        added.append(Measured(Beads(*extra), None, "bead_centers"))
    elif extra is not None:
        loose = (extra[0], "bead_centers", "bead")
    at_vertices = held is None or held == "vertices" or (not isinstance(held, str) and "vertices" in held)
    return check_body_geometry(mesh, listed, reference, boundary, held=held,
                               wording=GEL_AT_VERTICES if at_vertices else GEL, added=added, loose_centers=loose,
                               self_intersecting=self_intersecting)
