"""Does a straight step carry any part of a surface across an obstacle?

Every vertex of a step moves on a straight line from its start to its end, and every point of
a face with them (its barycentric combination).  The step *crosses* the obstacle where some
face's path goes deeper into it than the step's ends explain:

* **deeper than its ends may be**: at each end the face reaches ``-d`` into the obstacle
  (``d``: its least signed distance, :meth:`~shapeopt.geometry.Obstacle.proximity`); at its
  end it may reach no deeper than the check of a solved state allows
  (:func:`shapeopt.geometry.check_geometry`: its chord error where only the vertices are
  held, nothing where the whole surface is), at its start as deep as it is (a step out of a
  bad start is not refused);
* **plus a chord's sagitta where the face slides**: a face touching the obstacle at both ends
  (a contact sliding along a curved obstacle) has points whose straight paths are chords
  just inside it, ``L^2 / (8 r)`` deep for a path of length ``L`` on a surface of curvature
  radius ``r``.  No straight path with both ends outside a convex obstacle of curvature radius
  at least ``r`` dips deeper than that, so such a face cannot cross it while that sagitta
  stays below the obstacle's tunnel depth (a quarter turn's): it is not searched.
* **by more than a margin**, ``1e-3`` of the obstacle's size (its scale: a sphere's radius;
  else its curvature radius, or the body's size for a flat or unknown one): the search is conservative advancement
  (:meth:`~shapeopt.geometry.Obstacle.first_contact` with a negative gap), which never misses a
  contact the obstacle's distances certify and stops within half the margin of it.

The candidate (face, part) pairs come from the obstacle's broad phase around each face's
start, as far as the face reaches and travels (for an obstacle of converged distances, from
its vertices' distances, one projection each).  Only certified distances are searched: closed
forms (``exact``: spheres, beads, planes) and convex obstacles (``convex``: ellipsoids,
superellipsoids, whose tangent planes bound a face's distance from below); a convex
obstacle's search is a few rounds of minimizations, and a face it has not cleared by then is
refused (the step is shortened: a shorter one clears in fewer rounds).  Before any search, a
chord bound rules most faces out: inside a convex obstacle whose curvature radius is at least
``r``, a chord of length ``L`` with ends at most ``e`` deep dips at most
``e + sagitta(r - e, L)``.  A level set not
known to be convex has converged projections only, which bound nothing over a face and cost
a projection from inside per face and round: its faces' steps are not searched, and the
filter says so once per obstacle (:func:`uncertified`); points (a point cloud's vertices) are,
with the obstacle's own distances, and the check after the solve measures every face
against it.
"""

from __future__ import annotations

import contextlib
import warnings
import weakref
from dataclasses import dataclass

import numpy as np

from .._typing import FloatArray, IntArray
from ..errors import ShapeOptWarning
from .obstacle import Obstacle
from .primitives import circumradii

__all__ = ["Crossing", "step_crossing", "end_allowance", "sagitta", "CROSSING_MARGIN", "uncertified"]

#: a path counts as crossing where it goes this much (times the obstacle's scale, curvature
#: radius or the body's size) deeper than the step's ends and a sliding contact explain
CROSSING_MARGIN = 1e-3

#: rounds of conservative advancement against an obstacle whose distances are converged
#: minimizations (each round one per face): a face not cleared by then is refused
_CONVERGED_ROUNDS = 8
#: where the path of a face that starts too deep is judged
_BAD_START_SAMPLES = (0.25, 0.5, 0.75, 1.0)

#: the obstacles already warned of, by id (a level set need not be hashable) while they live:
#: a new obstacle at a dead one's address is warned of again
_warned: weakref.WeakValueDictionary[int, Obstacle] = weakref.WeakValueDictionary()


@dataclass
class Crossing:
    """Where a step crosses an obstacle: the ``feature`` (a row of the cells given), the
    obstacle's ``part``, the ``fraction`` of the step at which it is ``depth`` deep (beyond
    the ``allowed`` depth of its ends)."""

    feature: int
    part: int
    fraction: float
    depth: float
    allowed: float


def sagitta(radius: float | None, length: FloatArray) -> FloatArray:
    """How deep a chord of length ``length`` dips below a circle of radius ``radius``:
    ``r - sqrt(r^2 - L^2/4)`` (``r`` where the chord is longer than the diameter; 0 for a
    flat surface, ``radius = inf``)."""
    L = np.asarray(length, dtype=float)
    if radius is None or not np.isfinite(radius):
        return np.zeros_like(L)
    half = np.minimum(0.5 * L, radius)
    return half * half / (radius + np.sqrt(radius * radius - half * half))


def uncertified(obstacle: Obstacle) -> bool:
    """Whether the obstacle's distances bound nothing (converged projections onto an obstacle
    not known to be convex), so that its steps are not searched; says so once per obstacle,
    with a :class:`~shapeopt.ShapeOptWarning`."""
    if obstacle.exact or obstacle.convex:
        return False
    key = id(obstacle)
    if _warned.get(key) is not obstacle:
        with contextlib.suppress(TypeError):  # not weakly referable: said again next time
            _warned[key] = obstacle
        warnings.warn(
            f"steps are not searched for faces crossing {obstacle!r} between its vertices: it is not known to be "
            f"convex, so its distances are converged projections that certify nothing (and cost a projection per "
            f"face); its vertex rows still hold and the check after the solve measures every face "
            f"(result.geometry). For certified steps use a closed-form obstacle (Sphere, Beads, Plane) or a convex "
            f"one (Ellipsoid, Superellipsoid), or declare a level set that is convex so (ScalarPotential(f, convex=True))",
            ShapeOptWarning, stacklevel=4)
    return True


class _StartDistances:
    """The least distances of the simplices at a step's start, kept while the start stays:
    a line search tries several ends from one start, and against an obstacle of converged
    distances each face's is a minimization (most of a solve's time against a
    superellipsoid).  Kept per simplex of ``cells`` for one start, checked by value; the
    obstacle is held, so its identity cannot be reused.  Closed forms and obstacles of
    several parts are measured afresh (cheaper than keeping).

    Called, it returns ``(distance, barycentric)``: the attaining points' barycentric
    coordinates (None for a closed form), where the minimization for the step's end may start
    (:func:`step_crossing`)."""

    def __init__(self):
        self.key = None
        self.distances = None
        self.barycentric = None

    def __call__(self, obstacle, start, cells, rows, part, A):
        if obstacle.exact or obstacle.n_parts != 1:
            return obstacle.proximity(A, part).distance, None
        key = self.key
        if not (key is not None and key[0] is obstacle and np.array_equal(key[1], start)
                and np.array_equal(key[2], cells)):
            self.key = (obstacle, start.copy(), cells.copy())
            self.distances = np.full(cells.shape[0], np.nan)
            self.barycentric = np.full(cells.shape, np.nan)
        missing = np.isnan(self.distances[rows])
        if missing.any():
            near = obstacle.proximity(A[missing], part[missing])
            self.distances[rows[missing]] = near.distance
            self.barycentric[rows[missing]] = near.barycentric
        return self.distances[rows], self.barycentric[rows]


_start_distances = _StartDistances()


def end_allowance(obstacle: Obstacle, simplices: FloatArray, held: str) -> FloatArray:
    """How deep each simplex ``(n, k+1, dim)`` may reach into the obstacle in a solved state:
    1.05 times its chord error where only vertices are held (a face larger than the
    obstacle's curvature has none), nothing where the whole surface is."""
    radius = obstacle.curvature_radius
    if held == "surface" or simplices.shape[1] == 1 or radius is None or not np.isfinite(radius):
        return np.zeros(simplices.shape[0])
    rho = circumradii(simplices)
    return np.where(rho < radius, 1.05 * sagitta(radius, 2.0 * np.minimum(rho, radius)), 0.0)


def _deeper_than_start(obstacle, A, B, part, depth, margin):
    """``(row, fraction, depth)`` of the first simplex whose path, sampled at its quarter
    points and its end, goes deeper than ``depth`` (where it starts) by the margin; or None."""
    for t in _BAD_START_SAMPLES:
        deeper = -obstacle.proximity(A + t * (B - A), part).distance
        over = np.flatnonzero(deeper > depth + margin)
        if over.size:
            return int(over[0]), float(t), float(deeper[over[0]])
    return None


def step_crossing(obstacle: Obstacle, cells: IntArray, start: FloatArray, end: FloatArray,
                  size: float, held: str = "vertices", shift: FloatArray | None = None) -> Crossing | None:
    """The first place a straight step from vertex positions ``start`` to ``end`` (both
    ``(nv, dim)``) carries a simplex of ``cells`` (vertex-id rows: points, segments or
    triangles) across ``obstacle`` (module docstring), or None.  ``size``: the body's size,
    the margin's length where the obstacle has none of its own; ``held``: how the surface is
    held against it (``"vertices"`` or ``"surface"``); ``shift``: how far each part of the
    obstacle translates over the step ``(n_parts, dim)`` (movable beads): each simplex is
    followed relative to the part, whose start position ``obstacle`` gives."""
    cells = np.asarray(cells, dtype=np.int64)
    if cells.ndim == 1:
        cells = cells[:, None]
    # a point's distance is the obstacle's own answer; only a face's is a minimization
    if cells.shape[1] > 1 and uncertified(obstacle):
        return None
    A, B = start[cells], end[cells]
    travel = np.linalg.norm(B - A, axis=2).max(axis=1)
    if shift is not None:  # any simplex may move relative to a moving part
        travel = travel + float(np.linalg.norm(shift, axis=1).max(initial=0.0))
    moving = np.flatnonzero(travel > 0)
    if moving.size == 0:
        return None
    radius = obstacle.curvature_radius
    # the obstacle's own size: a superellipsoid's sharpest curvature would make the margin,
    # and the search's steps, needlessly fine
    length = obstacle.scale or (radius if radius is not None and np.isfinite(radius) else size)
    margin = CROSSING_MARGIN * length
    i, j = np.triu_indices(cells.shape[1], 1)
    extent = np.linalg.norm(A[moving][:, i] - A[moving][:, j], axis=2).max(axis=1) if i.size else np.zeros(moving.size)
    if obstacle.n_parts == 1 and not obstacle.exact:
        # a converged obstacle's broad phase from its vertices' distances (one projection per
        # vertex, not a minimization per face): the distance is 1-Lipschitz, and every point
        # of a face is within its longest edge of one of its vertices
        used = np.unique(cells[moving])
        at_vertices = np.full(start.shape[0], np.inf)
        at_vertices[used] = obstacle.signed_distance(start[used])
        lower = at_vertices[cells[moving]].min(axis=1) - extent
        near = np.flatnonzero(lower <= travel[moving] + margin + extent)
        part = np.zeros(near.size, dtype=np.int64)
    else:
        centroids = A[moving].mean(axis=1)
        reach = np.linalg.norm(A[moving] - centroids[:, None], axis=2).max(axis=1) + travel[moving] + margin
        near, part = obstacle.near(centroids, reach)
    if near.size == 0:
        return None
    rows = moving[near]
    A, B = A[rows], B[rows] - (0.0 if shift is None else shift[part][:, None, :])  # one per pair from here
    travel = np.linalg.norm(B - A, axis=2).max(axis=1)
    pairs = np.arange(rows.size)
    d_start, attaining = _start_distances(obstacle, start, cells, rows, part, A)
    # inside a convex obstacle's reach every local minimum of a face's distance is the least
    # one, so the end's minimization may start where the start's was attained (a step moves
    # a face little: a polish where a descent from the lattice would be)
    warm = attaining if attaining is not None and obstacle.convex else None
    d_end = obstacle.proximity(B, part, start=warm).distance
    sliding = (d_start <= margin) & (d_end <= margin)
    dip = sagitta(radius, travel)
    tunnel = obstacle.tunnel_depth
    limit_start = end_allowance(obstacle, A, held)
    limit_end = end_allowance(obstacle, B, held)
    # a face that starts deeper than a solved state allows (a bad start) may only come out:
    # no point of its path deeper than it starts, judged at the path's quarter points
    bad = -d_start > limit_start + margin
    if bad.any():
        stuck = _deeper_than_start(obstacle, A[bad], B[bad], part[bad], -d_start[bad], margin)
        if stuck is not None:
            i = np.flatnonzero(bad)[stuck[0]]
            return Crossing(int(rows[i]), int(part[i]), stuck[1], stuck[2], float(-d_start[i]))
    # a face may reach as deep as its ends may be (no deeper than a solved state allows, so no
    # run of steps creeps in), and a chord's sagitta deeper where it slides
    allowed = np.maximum(np.maximum(np.minimum(-d_start, limit_start), np.minimum(-d_end, limit_end)), 0.0) \
        + np.where(sliding, dip, 0.0)
    # every point of a face moves on a chord: inside a convex obstacle whose curvature radius
    # is at least r (a ball of radius r rolls inside it), a chord of length L whose ends are at
    # most e deep dips at most e + sagitta(r - e, L) (the ball tangent at the deepest point's
    # foot holds a chord of that length); so a face whose bound is within its allowance cannot
    # cross, and a sliding one cannot go through while its sagitta is below the tunnel depth
    ends = np.maximum(np.maximum(-d_start, -d_end), 0.0)
    if radius is not None and np.isfinite(radius):
        inner = radius - ends  # the curvature radius of the parallel surface the ends lie outside
        half = np.minimum(0.5 * travel, np.maximum(inner, 0.0))
        with np.errstate(invalid="ignore", divide="ignore"):
            dip_inside = np.where(inner > 0, half * half / (inner + np.sqrt(np.maximum(inner * inner - half * half, 0.0))),
                                  np.inf)
        bound = ends + dip_inside
    elif radius is not None:
        bound = ends  # flat: a chord between points outside stays outside
    else:
        bound = np.full(ends.shape, np.inf)  # curvature unknown: no bound, every face is searched
    safe = bad | (bound <= allowed + margin) | (sliding & (radius is not None)
                                                 & (dip <= (tunnel if tunnel is not None else 0.0))
                                                 & (-d_end <= limit_end + margin))
    search = np.flatnonzero(~safe)
    if search.size == 0:
        return None
    r = pairs[search]
    if obstacle.exact:
        t = obstacle.first_contact(A[r], B[r], part[search], gap=-(allowed[search] + margin), tolerance=0.5 * margin)
    else:  # a converged minimization per round: a few rounds, and a face not cleared by then is refused
        t = obstacle.first_contact(A[r], B[r], part[search], gap=-(allowed[search] + margin), tolerance=0.5 * margin,
                                   rounds=_CONVERGED_ROUNDS)
    hit = np.flatnonzero(t < 1.0)
    if hit.size == 0:
        return None
    X = A[r[hit]] + t[hit, None, None] * (B[r[hit]] - A[r[hit]])
    depth = -obstacle.proximity(X, part[search][hit]).distance
    # certified: the simplex at that fraction is as deep as the search says; a converged
    # obstacle's face that the rounds did not clear counts too (never a silent pass: the step
    # is shortened, and a shorter one is cleared in fewer rounds)
    deep = np.flatnonzero(depth >= allowed[search][hit] + 0.5 * margin) if obstacle.exact else np.arange(hit.size)
    if deep.size == 0:
        return None
    k = deep[np.argmin(t[hit][deep])]
    i = search[hit[k]]
    return Crossing(int(rows[i]), int(part[i]), float(t[hit[k]]), float(depth[k]), float(allowed[i]))
