"""Geometric checks of a solved body: do its faces, not only its vertices, stay out of the
obstacles?

Vertex constraints (:class:`~shapeopt.constraints.ObstacleConstraint`, a level set's one-sided
rows) keep the boundary *vertices* out of an obstacle.  Between the vertices the boundary is
made of flat faces, and an obstacle smaller than the faces can slip between the vertices:
every vertex is outside, yet the faces cut deep into the obstacle, or swallow it whole.
:func:`check_geometry` measures what vertex constraints cannot see, asking every obstacle for
its own geometry (the protocol of :class:`shapeopt.geometry.Obstacle`, so a plugin's obstacle
is checked as the built-in ones are); every solve of a problem with obstacles runs it
(:attr:`shapeopt.OptimizeResult.geometry`):

* **penetration of every boundary face** into every obstacle: minus the least signed
  distance over the face (:meth:`~shapeopt.geometry.Obstacle.proximity`), exact for
  spheres, beads and planes, a converged minimization over the face for other shapes.
* **the tolerance** of each face.  An obstacle held on the whole surface
  (:class:`~shapeopt.constraints.SurfaceContact`, ``held="surface"``) allows none: ``1e-6``
  of its size (:data:`~.check_report.SURFACE_FLOOR`).  One held at the vertices allows the
  chord error: flat faces whose vertices lie *on* a sphere of radius ``R`` dip into it by
  ``R - sqrt(R^2 - rho^2)``, ``rho`` the face's circumradius.  That is also the deepest a face
  can reach while all its vertices are outside the sphere (every point of a triangle is
  within ``rho`` of one of its vertices, and every point of an edge within half its length),
  so it is the honest floor of a vertex-constrained solve; a face is allowed ``1.05`` times it
  plus ``1e-9 R``, with ``R`` the obstacle's smallest radius of curvature.  Deeper faces either
  have a vertex inside (the constraint did not hold) or are larger than the obstacle's
  curvature, which can then slip between their vertices.  A flat obstacle allows ``1e-9``
  times the mesh's bounding-box diagonal, and so does one whose curvature is unknown (a
  general level set).  A face in contact that is larger than the curvature (``rho >= R``) has
  no chord-error allowance, and is itself a problem: the contact is not resolved.
* **obstacles inside the body**: a point known to be inside each obstacle (a bead's centre,
  :meth:`~shapeopt.geometry.Obstacle.interior_points`; for an obstacle that knows none, such
  as a level set, a point just inside its surface where it comes closest to the body's
  vertices) located in the body's elements.  The body then covers the obstacle as deep as
  that point's depth in it plus its distance to the body's boundary: a body grown over an
  obstacle can leave every vertex outside it and its outer faces within their tolerance.
* **inverted elements** relative to a reference state and **degenerate** (zero-volume)
  elements.

Everything is vectorized: candidate (part, face) pairs come from the obstacle's broad phase
(:meth:`~shapeopt.geometry.Obstacle.near`: KD-trees for beads), and the distances from one
call per obstacle over all its pairs.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Iterable, Sequence

import numpy as np

from ..errors import MeshError, ParameterError
from .check_report import (BODY, RELATIVE_FLOOR, SURFACE_FLOOR, CenterInside, GeometryReport, ObstacleCheck,
                           Wording)
from .levelset import LevelSetGeometry
from .locate import locate_points
from .obstacle import Obstacle
from ..selection import Selection
from .primitives import circumradii, closest_points

if TYPE_CHECKING:  # annotations only
    from ..mesh import Mesh

__all__ = ["check_geometry", "chord_error", "Measured", "HELD"]

#: how a solve may hold a body's surface against an obstacle
HELD = ("vertices", "surface")

#: a face may dip this many times its chord error into a sphere
CHORD_FACTOR = 1.05
#: a face within this distance (times R) of a curved obstacle is in contact with it
CONTACT_GAP = 1e-6
#: most steps of the walk to a point deep inside an obstacle that knows none
_WALK_STEPS = 80
#: an element whose |volume| is below this times its longest edge^dim is degenerate
DEGENERATE_VOLUME = 1e-12


def chord_error(radius, rho):
    """How deep a flat face of circumradius ``rho`` with its vertices on a sphere of radius
    ``radius`` dips into it, ``R - sqrt(R^2 - rho^2)`` (``nan`` where ``rho >= R``: no such
    face exists)."""
    R = np.asarray(radius, dtype=float)
    rho = np.asarray(rho, dtype=float)
    with np.errstate(invalid="ignore"):
        s = np.sqrt(R * R - rho * rho)
        return np.where(rho < R, rho * rho / (R + s), np.nan)  # = R - s, without cancellation


def _tolerance(radius, rho, held="vertices"):
    """Per-face tolerance against a surface of curvature radius ``radius``: 1.05 times the
    chord error plus ``1e-9 R``; only the floor for faces too large to have a chord error,
    and :data:`SURFACE_FLOOR` times ``R`` where the whole surface is held."""
    if held == "surface":
        return np.full(np.shape(rho), SURFACE_FLOOR * radius)
    small = rho < radius
    chord = chord_error(radius, np.where(small, rho, 0.0))
    return CHORD_FACTOR * np.where(small, chord, 0.0) + RELATIVE_FLOOR * radius


def _group_worst(group, keys, n_groups):
    """Index of the largest entry of each group (-1 for empty groups), ordered by ``keys``
    (a tuple of arrays, the last one primary, as :func:`numpy.lexsort`)."""
    out = np.full(n_groups, -1, dtype=np.int64)
    if group.size:
        order = np.lexsort(tuple(keys) + (group,))
        g = group[order]
        last = np.r_[g[1:] != g[:-1], True]
        out[g[last]] = order[last]
    return out


class _Faces:
    """The boundary faces under test, with what every obstacle check needs."""

    def __init__(self, mesh, ids):
        from scipy.spatial import cKDTree

        self.V = mesh.vertices
        self.ids = ids
        self.cells = mesh.cells(mesh.dim - 1)[ids]
        self.X = self.V[self.cells]  # (m, k+1, dim)
        self.m = ids.size
        if self.m:
            self.centroids = self.X.mean(axis=1)
            self.reach = float(np.linalg.norm(self.X - self.centroids[:, None], axis=2).max())
            self.rho = circumradii(self.X)
            self.tree = cKDTree(self.centroids)
        else:
            self.centroids = np.zeros((0, mesh.dim))
            self.reach, self.rho, self.tree = 0.0, np.zeros(0), None

    def nearest(self, points):
        """Exact distance from each point to its nearest face, that face and its closest point."""
        d0 = self.tree.query(points)[0]  # the nearest centroid: the nearest face is no farther
        lists = self.tree.query_ball_point(points, d0 + self.reach * (1 + 1e-9) + 1e-12 * (1 + d0))
        counts = np.fromiter((len(x) for x in lists), dtype=np.int64, count=len(lists))  # one per point
        p = np.repeat(np.arange(points.shape[0]), counts)
        f = np.concatenate([np.asarray(x, dtype=np.int64) for x in lists])
        Q = closest_points(points[p], self.X[f])
        dist = np.linalg.norm(Q - points[p], axis=1)
        best = _group_worst(p, (-dist,), points.shape[0])
        return dist[best], f[best], Q[best]


def _record(checks, faces, group, f, depth, tol, points, vdepth, contact_radius=None, keep=None):
    """Fill the checks from (group, face) pairs: ``group`` says which check (an obstacle, or
    one bead of it) each pair belongs to, ``f`` the face (index into ``faces``), ``depth``
    its penetration at its deepest point ``points`` and ``tol`` its tolerance; ``vdepth``
    ``(pairs, k+1)`` are the depths of the face's vertices.  ``contact_radius``: the radius
    faces in contact must stay below (curved obstacles); ``keep``: groups whose depth, face
    and point are already set (a covered centre).  Returns the faces beyond their tolerance
    (a mask over ``faces``)."""
    n = len(checks)
    beyond = depth > tol
    vbeyond = vdepth > tol[:, None]
    between = beyond & ~vbeyond.any(axis=1)
    if contact_radius is not None:
        contact = (faces.rho[f] >= contact_radius) & (depth > -CONTACT_GAP * contact_radius)
    else:
        contact = np.zeros(f.size, dtype=bool)
    deepest_face = _group_worst(group, (depth,), n)
    deepest_beyond = _group_worst(group[beyond], (depth[beyond],), n)
    where_beyond = np.flatnonzero(beyond)
    n_beyond = np.bincount(group, weights=beyond, minlength=n)
    n_between = np.bincount(group, weights=between, minlength=n)
    n_contact = np.bincount(group, weights=contact, minlength=n)
    largest = np.full(n, -np.inf)
    np.maximum.at(largest, group[contact], faces.rho[f[contact]])
    # distinct vertices deeper than the tolerance of a face of theirs
    k = vdepth.shape[1]
    span = int(faces.V.shape[0])
    vg = np.repeat(group, k)[vbeyond.ravel()]
    vv = faces.cells[f].ravel()[vbeyond.ravel()]
    vd = vdepth.ravel()[vbeyond.ravel()]
    key = np.unique(vg * span + vv)
    n_vertices = np.bincount(key // span, minlength=n)
    deepest = np.full(n, -np.inf)
    np.maximum.at(deepest, vg, vd)
    for g in np.flatnonzero(deepest_face >= 0):  # one step per obstacle, never per element
        i, c = deepest_face[g], checks[g]
        if keep is None or not keep[g]:
            c.depth, c.tolerance = float(depth[i]), float(tol[i])
            c.face, c.point = int(faces.ids[f[i]]), [float(x) for x in points[i]]
        if deepest_beyond[g] >= 0:
            j = where_beyond[deepest_beyond[g]]
            c.beyond_depth, c.beyond_tolerance = float(depth[j]), float(tol[j])
        c.faces_beyond, c.faces_between = int(n_beyond[g]), int(n_between[g])
        c.oversized_faces = int(n_contact[g])
        c.largest_contact_face = float(largest[g]) if n_contact[g] else None
        c.vertices_inside = int(n_vertices[g])
        c.vertex_depth = float(deepest[g]) if n_vertices[g] else None
    mask = np.zeros(faces.m, dtype=bool)
    mask[f[beyond]] = True
    return mask


def _measure(faces, obstacle, checks, witnesses, located, size, held):
    """One obstacle against the faces: (part, face) pairs from its broad phase (every face for
    a part whose inside point the body covers), their exact or converged proximity, the
    tolerances, and the covered parts' depth.  Returns the faces beyond their tolerance."""
    if faces.m == 0:
        return np.zeros(0, dtype=bool)
    covered = located >= 0
    radius = obstacle.curvature_radius
    curved = radius is not None and np.isfinite(radius)
    f, part = obstacle.near(faces.centroids, 2.0 * faces.reach + RELATIVE_FLOOR * size)
    if covered.any():
        parts = np.unique(witnesses[1][covered])
        everything = np.repeat(parts, faces.m), np.tile(np.arange(faces.m), parts.size)
        f, part = np.concatenate([f, everything[1]]), np.concatenate([part, everything[0]])
        pairs = np.unique(np.c_[part, f], axis=0)
        part, f = pairs[:, 0], pairs[:, 1]
    keep = np.zeros(len(checks), dtype=bool)
    for w in np.flatnonzero(covered):  # one step per covered part
        c = checks[witnesses[1][w]]
        point = witnesses[0][w][None, :]
        d, face, Q = faces.nearest(point)
        depth_inside = -float(obstacle.signed_distance(point, witnesses[1][w:w + 1])[0])
        c.center_element = int(located[w])
        c.depth = depth_inside + float(d[0])
        c.tolerance = float(_tolerance(radius, faces.rho[face], held)[0]) if curved else _floor(held) * size
        c.face, c.point = int(faces.ids[face[0]]), [float(x) for x in Q[0]]
        keep[witnesses[1][w]] = True
    if f.size == 0:
        return np.zeros(faces.m, dtype=bool)
    X = faces.X[f]
    near = obstacle.proximity(X, part)
    kp1, dim = X.shape[1], X.shape[2]
    vdepth = -obstacle.signed_distance(X.reshape(-1, dim), np.repeat(part, kp1)).reshape(-1, kp1)
    tol = _tolerance(radius, faces.rho[f], held) if curved else np.full(f.size, _floor(held) * size)
    return _record(checks, faces, part, f, -near.distance, tol, near.on_simplex, vdepth,
                   contact_radius=radius if curved else None, keep=keep)


def _floor(held):
    """The relative tolerance of a flat obstacle (or one of unknown curvature)."""
    return SURFACE_FLOOR if held == "surface" else RELATIVE_FLOOR


def _near_witnesses(mesh, obstacle, size):
    """Points deep inside an obstacle that knows no inside point of its own, one per part:
    from the closest point of its surface to the vertex nearest that part, a walk inward
    (against the surface normal, the step doubled while the depth grows as fast as the walk
    and halved where it does not) to where the depth stops growing (a sphere's centre) or
    the walk has gone as far as the body is wide.  A body that has swallowed the obstacle
    contains them; one merely touching it, or cutting it by a chord error, does not."""
    if obstacle.n_parts == 1 and isinstance(obstacle, LevelSetGeometry):
        return _level_set_witness(mesh, obstacle, size)
    near = obstacle.point_proximity(mesh.vertices)
    order = np.lexsort((near.distance, near.part))
    first = order[np.r_[True, near.part[order][1:] != near.part[order][:-1]]]
    parts = near.part[first]
    p = near.on_obstacle[first].copy()
    inward = -near.normal[first]
    depth = np.zeros(parts.size)
    step = np.full(parts.size, 1e-3 * size)
    travelled = np.zeros(parts.size)
    for _ in range(_WALK_STEPS):
        walking = (step > 1e-9 * size) & (travelled < size)
        if not walking.any():
            break
        idx = np.flatnonzero(walking)
        trial = p[idx] + step[idx, None] * inward[idx]
        at = obstacle.point_proximity(trial, parts[idx])
        gained = -at.distance - depth[idx]
        good = gained >= 0.5 * step[idx]
        g = idx[good]
        p[g], depth[g], inward[g] = trial[good], -at.distance[good], -at.normal[good]
        travelled[g] += step[g]
        step[g] *= 2.0
        step[idx[~good]] *= 0.25
    inside = depth > 0
    return p[inside], parts[inside]


def _level_set_witness(mesh, level_set, size):
    """A level set's deep point: descent on its function (no projection, which is costly from
    inside) from the vertex where it is lowest, with a backtracking step, no farther than the
    body is wide; kept where the function is negative."""
    values = level_set.values_at(mesh.vertices)
    p = mesh.vertices[int(np.argmin(values))][None, :].copy()
    f = float(values.min())
    start = p.copy()
    for _ in range(_WALK_STEPS):
        g = level_set.gradient_at(p)[0]
        gg = float(g @ g)
        if not gg > 0:
            break
        step = min(abs(f) / gg, size / np.sqrt(gg)) if f != 0 else size * 1e-3 / np.sqrt(gg)
        for _ in range(30):  # Armijo backtracking on f
            trial = p - step * g
            ft = float(level_set.values_at(trial)[0])
            if ft <= f - 1e-4 * step * gg:
                break
            step *= 0.5
        else:
            break
        if np.linalg.norm(trial - start) > size:
            break
        p, f = trial, ft
    return (p, np.zeros(1, dtype=np.int64)) if f < 0 else (np.zeros((0, mesh.dim)), np.zeros(0, dtype=np.int64))


def _element_checks(mesh, reference):
    """Degenerate elements, and those inverted relative to ``reference``."""
    top = mesh.max_grade
    cells = mesh.cells(top)
    X = mesh.vertices[cells]
    vol = mesh.signed_measures(top)
    i, j = np.triu_indices(top + 1, 1)
    lmax = np.linalg.norm(X[:, i] - X[:, j], axis=2).max(axis=1)
    degenerate = np.abs(vol) <= DEGENERATE_VOLUME * lmax ** top
    inverted = None
    if reference is not None:
        if reference.max_grade != top or reference.dim != mesh.dim or not np.array_equal(reference.cells(top), cells):
            raise MeshError(f"the reference {reference!r} does not have the body's elements ({mesh!r}): inversion "
                            "is a sign change of one element between two states of the same mesh")
        ref = np.sign(reference.signed_measures(top))
        inverted = np.flatnonzero((np.sign(vol) != ref) & (ref != 0) & ~degenerate)
    return np.flatnonzero(degenerate), inverted


def _face_ids(mesh, boundary):
    k = mesh.dim - 1
    # a volume's faces are its boundary's; a surface's are all its elements
    outer = np.asarray(mesh.boundary(k), dtype=np.int64) if mesh.max_grade == mesh.dim else np.arange(mesh.count(k))
    if boundary is None:
        return outer
    if isinstance(boundary, Selection):
        return np.intersect1d(boundary.ids(k), outer)
    ids = np.asarray(boundary)
    if ids.ndim != 1 or (ids.size and ids.dtype.kind not in "iu"):
        raise ParameterError(f"boundary must be a Selection or face ids (n,) into mesh.cells({k}), "
                             f"got an array of shape {ids.shape} and type {ids.dtype}")
    ids = np.unique(ids.astype(np.int64))
    n = mesh.count(k)
    if ids.size and (ids[0] < 0 or ids[-1] >= n):
        raise ParameterError(f"boundary face ids must be between 0 and {n - 1} (the mesh's grade-{k} elements)")
    return ids


def _obstacle_list(mesh, obstacles):
    if obstacles is None:
        return []
    obstacles = list(obstacles) if isinstance(obstacles, (list, tuple)) or not isinstance(obstacles, Obstacle) \
        else [obstacles]
    for i, obs in enumerate(obstacles):
        if not isinstance(obs, Obstacle):
            raise ParameterError(f"check_geometry asks each obstacle for its geometry: an obstacle implements "
                                 f"shapeopt.geometry.Obstacle (as every level-set functional and the obstacles of "
                                 f"plugins do); obstacle {i} is {obs!r}")
        if obs.dim is not None and obs.dim != mesh.dim:
            raise ParameterError(f"obstacle {i} ({obs!r}) is {obs.dim}-dimensional, the body {mesh.dim}-dimensional")
    return obstacles


def _held_list(held, n):
    held = ["vertices"] * n if held is None else [held] * n if isinstance(held, str) else list(held)
    if len(held) != n or any(h not in HELD for h in held):
        raise ParameterError(f"held must be one of {HELD} or one per obstacle ({n}), got {held!r}")
    return held


@dataclass
class Measured:
    """One obstacle under test: ``index`` its position among the obstacles given (``None``:
    one an application or a constraint added, named by ``source``), ``held`` how the solve
    held the surface against it (:data:`HELD`), ``boundary`` the faces measured against it
    (a :class:`~shapeopt.selection.Selection`; ``None``: the check's own)."""

    obstacle: Obstacle
    index: int | None
    source: str
    held: str = "vertices"
    boundary: Selection | None = None


def check_geometry(mesh: Mesh, obstacles: Obstacle | Iterable[Obstacle] | None, reference: Mesh | None = None,
                   boundary=None, *, held: str | Sequence[str] | None = None, wording: Wording = BODY,
                   added: Sequence[Measured] = (), loose_centers: tuple | None = None,
                   self_intersecting: bool | None = None) -> GeometryReport:
    """Check that a body's boundary *faces*, not only its vertices, stay out of the obstacles
    (the module docstring says how).

    Parameters
    ----------
    mesh : shapeopt.Mesh
        The body: tetrahedra in 3D (triangles in 2D), or a surface alone (triangles in 3D,
        segments in 2D: every element is a face, and nothing is enclosed).
    obstacles : obstacle or iterable of obstacles
        Anything that implements :class:`shapeopt.geometry.Obstacle`, as given to the
        one-sided constraints.
    reference : shapeopt.Mesh, optional
        The same mesh in its reference state: elements whose orientation differs from it are
        reported as inverted.
    boundary : shapeopt.Selection or array_like of int, optional
        The faces to test: a selection (its boundary faces) or face ids into
        ``mesh.cells(dim - 1)``.  Default: the whole boundary.
    held : str or sequence of str, optional
        How the solve held the surface against each obstacle: ``"vertices"`` (default; a face
        may dip by its chord error) or ``"surface"`` (a face may not reach in).
    wording : Wording, optional
        How the problems name the body and what to refine.
    added : sequence of Measured, optional
        Obstacles an application adds from its own data (beads given as arrays).
    loose_centers : (points (n, dim), source, kind), optional
        Points known to be inside obstacles not otherwise given (bead centres without a
        radius): only their place is checked; ``kind`` names one of them in messages.
    self_intersecting : bool, optional
        Whether the surface intersects itself, as a self-contact found it
        (:meth:`~shapeopt.constraints.SelfContact.intersects`): a problem when True.

    Returns
    -------
    GeometryReport
        ``report.ok``, ``report.problems``; ``report.raise_if_failed()`` raises
        :class:`~.check_report.GeometryError`.
    """
    if mesh.dim not in (2, 3) or mesh.max_grade not in (mesh.dim, mesh.dim - 1):
        raise MeshError(f"check_geometry needs the body as a volume mesh (tetrahedra in 3D, triangles in 2D) or "
                        f"its surface (triangles in 3D, segments in 2D), got {mesh!r}")
    given = _obstacle_list(mesh, obstacles)
    measured = [Measured(obs, i, f"obstacle {i}", h) for i, (obs, h) in enumerate(zip(given, _held_list(held, len(given))))]
    measured += list(added)
    volume = mesh.max_grade == mesh.dim
    faces_of: dict[int, _Faces] = {}

    def faces_for(m):
        """The faces measured against ``m``: its own boundary's, else the check's."""
        key = id(m.boundary) if m.boundary is not None else 0
        if key not in faces_of:
            faces_of[key] = _Faces(mesh, _face_ids(mesh, m.boundary if m.boundary is not None else boundary))
        return faces_of[key]

    faces = faces_for(Measured(None, None, ""))  # type: ignore[arg-type]
    lo, hi = mesh.bounding_box()
    size = float(np.linalg.norm(hi - lo)) or 1.0
    part_sets = sum(any(m.obstacle.part_label(p) is not None for p in range(m.obstacle.n_parts)) for m in measured) \
        + (loose_centers is not None)

    def labels(m):
        own = [m.obstacle.part_label(p) for p in range(m.obstacle.n_parts)]
        if all(label is None for label in own):
            return [f"{m.source} ({m.obstacle!r})"]
        if part_sets > 1:  # which obstacle a part belongs to, when there are several
            own = [label.replace(" (", f" of {m.source} (", 1) if " (" in label else f"{label} of {m.source}"
                   for label in own]
        return own

    # every inside point located in one query, before the faces are measured: a covered part
    # is measured against every face
    witnesses, kinds = [], []
    for m in measured:
        known = m.obstacle.interior_points()
        kinds.append("centre" if known[0].shape[0] else "point")
        witnesses.append(known if known[0].shape[0] else _near_witnesses(mesh, m.obstacle, size))
    if loose_centers is not None:
        witnesses.append((loose_centers[0], np.arange(loose_centers[0].shape[0])))
    points = [w[0] for w in witnesses]
    everything = np.concatenate(points) if points else np.zeros((0, mesh.dim))
    # a surface encloses nothing: only a volume mesh can cover an obstacle
    where = locate_points(mesh, everything) if volume else np.full(everything.shape[0], -1, dtype=np.int64)
    located = np.split(where, np.cumsum([p.shape[0] for p in points])[:-1]) if points else []

    checks, inside = [], []
    beyond = np.zeros(faces.m, dtype=bool)
    for k, m in enumerate(measured):
        obs, names = m.obstacle, labels(m)
        radius = obs.curvature_radius
        group = []
        for p, label in enumerate(names):
            wp = np.flatnonzero(witnesses[k][1] == p)
            center = [float(x) for x in witnesses[k][0][wp[0]]] if wp.size else None
            group.append(ObstacleCheck(label, obs.kind, m.index, p if obs.n_parts > 1 or obs.kind == "bead" else None,
                                       "exact" if obs.exact else "converged",
                                       radius=float(radius) if radius is not None and np.isfinite(radius) else None,
                                       center=center, witness=kinds[k], held=m.held, wording=wording))
        for w in np.flatnonzero(located[k] >= 0):
            c = group[witnesses[k][1][w]]
            inside.append(CenterInside(c.label, m.index, c.bead, [float(x) for x in witnesses[k][0][w]],
                                       int(located[k][w]), wording=wording))
        own = faces_for(m)
        mask = _measure(own, obs, group, witnesses[k], located[k], size, m.held)
        if own is faces:
            beyond |= mask
        else:  # faces of another boundary, counted among the check's own by id
            beyond |= np.isin(faces.ids, own.ids[mask])
        checks += group
    if loose_centers is not None:
        C, source, kind = loose_centers
        for b in np.flatnonzero(located[-1] >= 0):
            label = f"{kind} {b}" + (f" of {source}" if part_sets > 1 else "")
            inside.append(CenterInside(label, None, int(b), [float(x) for x in C[b]], int(located[-1][b]),
                                       wording=wording))
    degenerate, inverted = _element_checks(mesh, reference) if volume else (np.zeros(0, dtype=np.int64), None)

    # one sentence per obstacle, in the order given (the checks say when a centre is
    # inside); then the loose centres
    problems = [p for p in (c.problem() for c in checks) if p is not None]
    checked = {c.label for c in checks}
    problems += [c.problem() for c in inside if c.label not in checked]
    if inverted is not None and inverted.size:
        problems.append(f"{_count(inverted, 'is', 'are')} inverted relative to the reference ({_ids(inverted)}): "
                        f"the state is not a deformation of the reference {wording.body} and must not be used as "
                        "a result")
    if self_intersecting:
        problems.append(f"the {wording.body}'s surface intersects itself: the state is not a body and must not be "
                        "used as a result (keep the self-contact term, and check that the run converged)")
    if degenerate.size:
        problems.append(f"{_count(degenerate, 'has', 'have')} zero volume ({_ids(degenerate)}): the mesh has collapsed "
                        "there and the state must not be used as a result")
    return GeometryReport(obstacles=checks, faces_beyond=int(beyond.sum()), centers_inside=inside,
                          inverted=inverted, degenerate=degenerate, problems=problems,
                          faces_checked=faces.m, elements_checked=mesh.count(mesh.max_grade),
                          self_intersecting=self_intersecting, wording=wording)


def _count(ids, one, many):
    n = ids.size
    return f"1 element {one}" if n == 1 else f"{n} elements {many}"


def _ids(ids, shown=5):
    head = ", ".join(str(int(i)) for i in ids[:shown])
    return f"id{'s' if ids.size > 1 else ''} {head}" + (", ..." if ids.size > shown else "")
