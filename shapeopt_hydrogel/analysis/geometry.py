"""Geometric checks of a confined gel: do its faces stay out of the obstacles?

The optimizer keeps the gel out of an obstacle through one-sided level-set constraints on
the boundary *vertices*.  Between the vertices the boundary is made of flat faces, and a
bead smaller than the faces can slip between the vertices: every vertex is outside, yet
the faces cut deep into the bead, or swallow it whole.  :func:`check_geometry` measures
what the vertex constraints cannot see, asking every obstacle for its own geometry (the
protocol of :class:`shapeopt.geometry.Obstacle`, so a plugin's obstacle is checked as the
built-in ones are):

* **penetration of every boundary face** into every obstacle: minus the least signed
  distance over the face (:meth:`~shapeopt.geometry.Obstacle.proximity`), exact for
  spheres, beads and planes, a converged minimization over the face for other shapes.
* **the tolerance** of each face: flat faces whose vertices lie *on* a sphere of radius
  ``R`` dip into it by the chord error ``R - sqrt(R^2 - rho^2)``, ``rho`` the face's
  circumradius.  That is also the deepest a face can reach while all its vertices are
  outside the sphere (every point of a triangle is within ``rho`` of one of its vertices,
  and every point of an edge within half its length), so it is the honest floor of a
  vertex-constrained solve; a face is allowed ``1.05`` times it plus ``1e-9 R``, with ``R``
  the obstacle's smallest radius of curvature.  Deeper faces either have a vertex inside (the
  constraint did not hold) or are larger than the obstacle's curvature, which can then slip
  between their vertices.  A flat obstacle allows ``1e-9`` times the mesh's bounding-box
  diagonal, and so does one whose curvature is unknown (a general level set).  A face in
  contact that is larger than the curvature (``rho >= R``) has no chord-error allowance, and
  is itself a problem: the contact is not resolved.
* **obstacles inside the gel**: the points an obstacle knows to be inside it (a bead's centre,
  :meth:`~shapeopt.geometry.Obstacle.interior_points`) located in the gel's tetrahedra
  (triangles in 2D).  The gel then covers the obstacle as deep as that point's depth in it
  plus its distance to the gel's boundary: a gel grown over a bead can leave every vertex
  outside it and its outer faces within their tolerance.
* **inverted elements** relative to a reference state and **degenerate** (zero-volume)
  elements.

Everything is vectorized: candidate (part, face) pairs come from the obstacle's broad phase
(:meth:`~shapeopt.geometry.Obstacle.near`: KD-trees for beads), and the distances from one
call per obstacle over all its pairs.
"""

import numpy as np

from shapeopt.errors import MeshError, ParameterError
from shapeopt.geometry import Obstacle, circumradii, closest_points, locate_points
from shapeopt.selection import Selection

from ..obstacles import Beads
from .geometry_report import RELATIVE_FLOOR, CenterInside, GeometryError, GeometryReport, ObstacleCheck

__all__ = [
    "GeometryError", "GeometryReport", "ObstacleCheck", "CenterInside", "check_geometry",
    "closest_points", "chord_error", "circumradii",
]

#: a face may dip this many times its chord error into a sphere
CHORD_FACTOR = 1.05
#: a face within this distance (times R) of a curved obstacle is in contact with it
CONTACT_GAP = 1e-6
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


def _tolerance(radius, rho):
    """Per-face tolerance against a surface of curvature radius ``radius``: 1.05 times the
    chord error plus ``1e-9 R``; only the floor for faces too large to have a chord error."""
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


def _measure(faces, obstacle, checks, witnesses, located, size):
    """One obstacle against the faces: (part, face) pairs from its broad phase (every face for
    a part whose inside point the gel covers), their exact or converged proximity, the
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
        c.tolerance = float(_tolerance(radius, faces.rho[face])[0]) if curved else RELATIVE_FLOOR * size
        c.face, c.point = int(faces.ids[face[0]]), [float(x) for x in Q[0]]
        keep[witnesses[1][w]] = True
    if f.size == 0:
        return np.zeros(faces.m, dtype=bool)
    X = faces.X[f]
    near = obstacle.proximity(X, part)
    kp1, dim = X.shape[1], X.shape[2]
    vdepth = -obstacle.signed_distance(X.reshape(-1, dim), np.repeat(part, kp1)).reshape(-1, kp1)
    tol = _tolerance(radius, faces.rho[f]) if curved else np.full(f.size, RELATIVE_FLOOR * size)
    return _record(checks, faces, part, f, -near.distance, tol, near.on_simplex, vdepth,
                   contact_radius=radius if curved else None, keep=keep)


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
            raise MeshError(f"the reference {reference!r} does not have the gel's elements ({mesh!r}): inversion "
                            "is a sign change of one element between two states of the same mesh")
        ref = np.sign(reference.signed_measures(top))
        inverted = np.flatnonzero((np.sign(vol) != ref) & (ref != 0) & ~degenerate)
    return np.flatnonzero(degenerate), inverted


def _face_ids(mesh, boundary):
    k = mesh.dim - 1
    if boundary is None:
        return np.asarray(mesh.boundary(k), dtype=np.int64)
    if isinstance(boundary, Selection):
        return np.intersect1d(boundary.ids(k), mesh.boundary(k))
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
                                 f"shapeopt.geometry.Obstacle (as Sphere, Beads, Plane, Ellipsoid, Superellipsoid "
                                 f"and every ScalarPotential do); obstacle {i} is {obs!r}")
        if obs.dim is not None and obs.dim != mesh.dim:
            raise ParameterError(f"obstacle {i} ({obs!r}) is {obs.dim}-dimensional, the gel {mesh.dim}-dimensional")
    return obstacles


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
    same = any(o.kind == "bead" and o.interior_points()[0].shape == C.shape and np.array_equal(o.interior_points()[0], C)
               and (bead_radius is None or o.scale == bead_radius) for o in obstacles)
    return None if same or not C.shape[0] else (C, bead_radius)


def check_geometry(mesh, obstacles, reference=None, bead_centers=None, bead_radius=None, boundary=None):
    """Check that a confined gel's boundary *faces*, not only its vertices, stay out of the
    obstacles.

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

    Returns
    -------
    GeometryReport
        ``report.ok``, ``report.problems``; ``report.raise_if_failed()`` raises
        :class:`GeometryError`.
    """
    if mesh.dim not in (2, 3) or mesh.max_grade != mesh.dim:
        raise MeshError(f"check_geometry needs the gel as a volume mesh (tetrahedra in 3D, triangles in 2D), "
                        f"got {mesh!r}")
    obstacles = _obstacle_list(mesh, obstacles)
    extra = _bead_arrays(mesh, obstacles, bead_centers, bead_radius)
    faces = _Faces(mesh, _face_ids(mesh, boundary))
    lo, hi = mesh.bounding_box()
    size = float(np.linalg.norm(hi - lo)) or 1.0
    measured = [(obs, i) for i, obs in enumerate(obstacles)]
    if extra is not None and extra[1] is not None:
        measured.append((Beads(*extra), None))
    bead_sets = sum(o.kind == "bead" for o, _ in measured) + (extra is not None and extra[1] is None)

    def labels(obs, i):
        source = "bead_centers" if i is None else f"obstacle {i}"
        own = [obs.part_label(p) for p in range(obs.n_parts)]
        if all(label is None for label in own):
            return [f"obstacle {i} ({obs!r})"]
        if bead_sets > 1:  # which packing a bead belongs to, when there are several
            own = [label.replace(" (", f" of {source} (", 1) if " (" in label else f"{label} of {source}"
                   for label in own]
        return own

    # every inside point located in one query, before the faces are measured: a covered part
    # is measured against every face
    witnesses = [obs.interior_points() for obs, _ in measured]
    if extra is not None and extra[1] is None:  # bead centres without a radius: only their place is checked
        witnesses.append((extra[0], np.arange(extra[0].shape[0])))
    points = [w[0] for w in witnesses]
    located = np.split(locate_points(mesh, np.concatenate(points) if points else np.zeros((0, mesh.dim))),
                       np.cumsum([p.shape[0] for p in points])[:-1]) if points else []

    checks, inside = [], []
    beyond = np.zeros(faces.m, dtype=bool)
    for k, (obs, i) in enumerate(measured):
        names = labels(obs, i)
        radius = obs.curvature_radius
        group = []
        for p, label in enumerate(names):
            wp = np.flatnonzero(witnesses[k][1] == p)
            center = [float(x) for x in witnesses[k][0][wp[0]]] if wp.size else None
            group.append(ObstacleCheck(label, obs.kind, i, p if obs.n_parts > 1 or obs.kind == "bead" else None,
                                       "exact" if obs.exact else "converged",
                                       radius=float(radius) if radius is not None and np.isfinite(radius) else None,
                                       center=center))
        for w in np.flatnonzero(located[k] >= 0):
            c = group[witnesses[k][1][w]]
            inside.append(CenterInside(c.label, i, c.bead, [float(x) for x in witnesses[k][0][w]], int(located[k][w])))
        beyond |= _measure(faces, obs, group, witnesses[k], located[k], size)
        checks += group
    if extra is not None and extra[1] is None:
        C = extra[0]
        for b in np.flatnonzero(located[-1] >= 0):
            label = f"bead {b}" + (" of bead_centers" if bead_sets > 1 else "")
            inside.append(CenterInside(label, None, int(b), [float(x) for x in C[b]], int(located[-1][b])))
    degenerate, inverted = _element_checks(mesh, reference)

    # one sentence per obstacle, in the order given (the checks say when a centre is
    # inside); then the centres of beads known only by their centres
    problems = [p for p in (c.problem() for c in checks) if p is not None]
    checked = {c.label for c in checks}
    problems += [c.problem() for c in inside if c.label not in checked]
    if inverted is not None and inverted.size:
        problems.append(f"{_count(inverted, 'is', 'are')} inverted relative to the reference ({_ids(inverted)}): "
                        "the state is not a deformation of the reference gel and must not be used as a result")
    if degenerate.size:
        problems.append(f"{_count(degenerate, 'has', 'have')} zero volume ({_ids(degenerate)}): the mesh has collapsed "
                        "there and the state must not be used as a result")
    return GeometryReport(obstacles=checks, faces_beyond=int(beyond.sum()), centers_inside=inside,
                          inverted=inverted, degenerate=degenerate, problems=problems,
                          faces_checked=faces.m, elements_checked=mesh.count(mesh.max_grade))


def _count(ids, one, many):
    n = ids.size
    return f"1 element {one}" if n == 1 else f"{n} elements {many}"


def _ids(ids, shown=5):
    head = ", ".join(str(int(i)) for i in ids[:shown])
    return f"id{'s' if ids.size > 1 else ''} {head}" + (", ..." if ids.size > shown else "")
