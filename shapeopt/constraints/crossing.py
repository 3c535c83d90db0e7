"""No step carries any part of a body across an obstacle: every trial point of every method
is refused when the straight step to it takes a boundary vertex, edge or face through an
obstacle that a one-sided constraint holds (:func:`shapeopt.geometry.sweep.step_crossing`),
whatever the method (Newton, L-BFGS, CG, relax, a Morpho-style loop) and the constraint
(vertex rows, surface contact, a level set's rows).  The optimizers ask it of every trial
(:meth:`~shapeopt.optimize.ProblemTarget.invalid_reason`), and a constraint's barrier of
every step while the barrier stands in for the constraint.

The simplices followed are the boundary faces the constraint holds (its selection's, or the
whole boundary), the elements of a surface mesh, or the vertices of a point cloud; a face
carries its edges and vertices with it.  An obstacle that moves with the unknowns (movable
beads) is followed part by part: each simplex relative to the part's translation."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..geometry.sweep import step_crossing

if TYPE_CHECKING:
    from typing import Callable, Iterable

    from ..dofs import State
    from ..mesh import Mesh
    from ..selection import Selection
    from .base import Constraint

__all__ = ["crossing_reason", "held_simplices"]


def held_simplices(mesh: Mesh, selection: Selection | None) -> np.ndarray:
    """The simplices a constraint on ``selection`` (``None``: everything) keeps out, as
    vertex-id rows: the boundary faces of a volume mesh whose vertices are all selected (and
    any selected boundary vertex on none of them), every element of a surface or curve, or the
    selected vertices of a point cloud."""
    top = mesh.max_grade
    if top == 0:
        ids = np.arange(mesh.nv) if selection is None else selection.ids(0)
        return np.asarray(ids, dtype=np.int64)[:, None]
    k = mesh.dim - 1 if top == mesh.dim else top
    faces = np.asarray(mesh.boundary(k), dtype=np.int64) if top == mesh.dim else np.arange(mesh.count(k))
    cells = mesh.cells(k)[faces]
    if selection is None:
        return cells
    chosen = np.zeros(mesh.nv, dtype=bool)
    chosen[selection.ids(0)] = True
    held = cells[chosen[cells].all(axis=1)]
    alone = np.setdiff1d(np.flatnonzero(chosen), held.ravel())
    if alone.size == 0:
        return held
    # vertices on no held face: followed as points, padded to the faces' width by repetition
    return np.vstack([held, np.repeat(alone[:, None], held.shape[1] if held.size else 1, axis=1)])


def _part_shift(before, after):
    """How far each part of an obstacle that moves with the unknowns (movable beads) translates
    over the step, from the inside points it knows at both ends (None: it does not move)."""
    if after is None:
        return None
    a, b = before.obstacle.interior_points()[0], after.obstacle.interior_points()[0]
    if a.shape != b.shape or a.shape[0] != before.obstacle.n_parts or np.array_equal(a, b):
        return None
    return b - a


def crossing_reason(constraints: Iterable[Constraint], path: Callable[[float], State]) -> str | None:
    """Why the straight step ``path`` (``path(t)``: the state at fraction ``t``) is refused:
    the first simplex it carries across an obstacle held by one of the one-sided
    ``constraints`` (None: none)."""
    constraints = [c for c in constraints if c.onesided]
    if not constraints:
        return None
    for constraint in constraints:
        reason = constraint.step_reason(path)
        if reason is not None:
            return reason
    old = path(0.0)
    if old.mesh is None:
        return None
    pairs = [(c, m) for c, m in ((c, c.held_obstacle(old)) for c in constraints) if m is not None]
    if not pairs:
        return None
    mesh = old.mesh
    start = mesh.vertices.copy()  # a state's mesh is the layout's own copy, reloaded per state
    cells_of = [held_simplices(mesh, measured.boundary) for _, measured in pairs]
    new = path(1.0)
    end = new.mesh.vertices
    lo, hi = start.min(axis=0), start.max(axis=0)
    size = float(np.linalg.norm(hi - lo)) or 1.0
    for (constraint, measured), cells in zip(pairs, cells_of):
        crossing = step_crossing(measured.obstacle, cells, start, end, size, measured.held,
                                 _part_shift(measured, constraint.held_obstacle(new)))
        if crossing is not None:
            label = measured.obstacle.part_label(crossing.part) or repr(measured.obstacle)
            ids = ", ".join(str(v) for v in np.unique(cells[crossing.feature]))
            return (f"the step would carry the simplex of vertices {ids} through {label}: {crossing.depth:.3g} deep "
                    f"at {crossing.fraction:.3g} of its length, where its ends allow {crossing.allowed:.3g}")
    return None
