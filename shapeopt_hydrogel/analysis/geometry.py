"""Geometric checks of a confined gel: do its faces stay out of the obstacles?

The optimizer keeps the gel out of an obstacle through one-sided level-set constraints on
the boundary *vertices*.  Between the vertices the boundary is made of flat faces, and a
bead smaller than the faces can slip between the vertices: every vertex is outside, yet
the faces cut deep into the bead, or swallow it whole.  :func:`check_geometry` measures
what the vertex constraints cannot see:

* **penetration of every boundary face** into every obstacle.  For spheres and beads it is
  exact, ``R - dist(c, face)`` with the exact distance from the centre to the triangle
  (segment in 2D); for ellipsoids it is exact in the obstacle's own measure
  (:meth:`~shapeopt_hydrogel.obstacles.Superellipsoid.depth_at`, the distance to the unit
  sphere after scaling each axis by its radius); for a plane the deepest point of a face is
  one of its vertices; superellipsoids (``n > 2``) are sampled at 16 barycentric points per
  face.
* **the tolerance** of each face: flat faces whose vertices lie *on* a sphere of radius
  ``R`` dip into it by the chord error ``R - sqrt(R^2 - rho^2)``, ``rho`` the face's
  circumradius.  That is also the deepest a face can reach while all its vertices are
  outside the sphere (every point of a triangle is within ``rho`` of one of its vertices,
  and every point of an edge within half its length), so it is the honest floor of a
  vertex-constrained solve; a face is allowed ``1.05`` times it plus ``1e-9 R``.  Deeper
  faces either have a vertex inside (the constraint did not hold) or are larger than the
  sphere, which can then slip between their vertices.  A (super)ellipsoid uses its smallest
  radius as ``R`` (for an ellipsoid the bound then holds in the measure of ``depth_at``);
  a plane allows ``1e-9`` times the mesh's bounding-box diagonal.  A face in contact that is
  larger than the sphere (``rho >= R``) has no chord-error allowance, and is itself a
  problem: the contact is not resolved.
* **obstacle centres inside the gel** (beads, spheres, ellipsoids), by a point-in-element
  test on the gel's tetrahedra (triangles in 2D).  The gel then covers the obstacle ``R``
  plus the distance from its centre to the boundary deep, and that is its depth: a gel
  grown over a bead can leave every vertex outside it and its outer faces within their
  tolerance.
* **inverted elements** relative to a reference state and **degenerate** (zero-volume)
  elements.

Everything is vectorized: candidate (bead, face) and (centre, element) pairs come from
KD-trees (``scipy.spatial.cKDTree``), and the distances from one pass over all pairs.
"""

from dataclasses import dataclass, field

import numpy as np

from shapeopt.errors import MeshError, ParameterError, ShapeOptError
from shapeopt.selection import Selection

from ..obstacles import Beads, Plane, Sphere, Superellipsoid

__all__ = [
    "GeometryError", "GeometryReport", "ObstacleCheck", "CenterInside", "check_geometry",
    "closest_points", "chord_error", "circumradii",
]

#: a face may dip this many times its chord error into a sphere
CHORD_FACTOR = 1.05
#: relative floor of every tolerance (times R for a curved obstacle, times the mesh's
#: bounding-box diagonal for a plane)
RELATIVE_FLOOR = 1e-9
#: a face within this distance (times R) of a curved obstacle is in contact with it
CONTACT_GAP = 1e-6
#: an element whose |volume| is below this times its longest edge^dim is degenerate
DEGENERATE_VOLUME = 1e-12
#: barycentric coordinates below -this still count as inside an element
INSIDE_TOLERANCE = 1e-12


class GeometryError(ShapeOptError):
    """A gel's geometry fails :func:`check_geometry`; the message lists the problems.

    Attributes
    ----------
    report : GeometryReport
    problems : list of str
    """

    def __init__(self, report):
        self.report = report
        self.problems = list(report.problems)
        n = len(self.problems)
        lines = "\n".join(f"  - {p}" for p in self.problems)
        super().__init__(f"the gel's geometry fails {n} check{'s' if n != 1 else ''}:\n{lines}")


# -------------------------------------------------------------------------------------------
# geometry kernels
# -------------------------------------------------------------------------------------------
def _dot(a, b):
    return np.einsum("...i,...i->...", a, b)


def _closest_on_segments(P, A, B):
    AB = B - A
    L2 = _dot(AB, AB)
    with np.errstate(invalid="ignore", divide="ignore"):
        t = np.where(L2 > 0, _dot(P - A, AB) / np.where(L2 > 0, L2, 1.0), 0.0)
    return A + np.clip(t, 0.0, 1.0)[:, None] * AB


def _closest_on_triangles(P, A, B, C):
    # the projection onto the plane where it falls inside the triangle, else the closest
    # point on the nearest edge: exact, and robust for degenerate (flat) triangles
    AB, AC, AP = B - A, C - A, P - A
    d00, d01, d11 = _dot(AB, AB), _dot(AB, AC), _dot(AC, AC)
    d20, d21 = _dot(AP, AB), _dot(AP, AC)
    den = d00 * d11 - d01 * d01
    proper = den > 1e-14 * d00 * d11
    safe = np.where(proper, den, 1.0)
    v = (d11 * d20 - d01 * d21) / safe
    w = (d00 * d21 - d01 * d20) / safe
    inside = proper & (v >= 0) & (w >= 0) & (v + w <= 1)
    Q = A + v[:, None] * AB + w[:, None] * AC
    rest = ~inside
    if rest.any():
        p, a, b, c = P[rest], A[rest], B[rest], C[rest]
        edges = np.stack([_closest_on_segments(p, a, b), _closest_on_segments(p, b, c),
                          _closest_on_segments(p, c, a)])
        d2 = _dot(edges - p, edges - p)
        Q[rest] = edges[np.argmin(d2, axis=0), np.arange(p.shape[0])]
    return Q


def closest_points(points, simplices):
    """The point of each simplex closest to each point (exact).

    Parameters
    ----------
    points : array_like (n, dim)
    simplices : array_like (n, k+1, dim)
        Segments (``k = 1``) or triangles (``k = 2``), one per point.

    Returns
    -------
    ndarray (n, dim)
        On a triangle: the orthogonal projection where it falls inside, else the closest
        point of the nearest edge; degenerate simplices are handled as their edges.
    """
    P = np.asarray(points, dtype=float)
    X = np.asarray(simplices, dtype=float)
    if X.ndim != 3 or P.shape != (X.shape[0], X.shape[2]) or X.shape[1] not in (2, 3):
        raise ParameterError(f"closest_points needs points (n, dim) and segments or triangles (n, 2 or 3, dim), "
                             f"got {P.shape} and {X.shape}")
    if X.shape[1] == 2:
        return _closest_on_segments(P, X[:, 0], X[:, 1])
    return _closest_on_triangles(P, X[:, 0], X[:, 1], X[:, 2])


def circumradii(simplices):
    """Circumradius of each segment (half its length) or triangle ``(n,)``; ``inf`` for a
    degenerate triangle."""
    X = np.asarray(simplices, dtype=float)
    if X.shape[1] == 2:
        return 0.5 * np.linalg.norm(X[:, 1] - X[:, 0], axis=1)
    u, v = X[:, 1] - X[:, 0], X[:, 2] - X[:, 0]
    if X.shape[2] == 2:
        twice_area = np.abs(u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0])
    else:
        twice_area = np.linalg.norm(np.cross(u, v), axis=1)
    lengths = np.linalg.norm(u, axis=1) * np.linalg.norm(v, axis=1) * np.linalg.norm(u - v, axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        rho = lengths / (2.0 * twice_area)
    return np.where(twice_area > 0, rho, np.inf)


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
    """Per-face tolerance against a sphere of radius ``radius``: 1.05 times the chord error
    plus ``1e-9 R``; only the floor for faces too large to have a chord error."""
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


# -------------------------------------------------------------------------------------------
# results
# -------------------------------------------------------------------------------------------
def _py(value):
    """Plain Python (JSON-ready) version of numpy scalars and arrays."""
    if isinstance(value, np.ndarray):
        return [_py(v) for v in value.tolist()] if value.dtype.kind == "f" else value.tolist()
    if isinstance(value, (list, tuple)):
        return [_py(v) for v in value]
    if isinstance(value, dict):
        return {k: _py(v) for k, v in value.items()}
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not np.isfinite(value):
        return None
    return value


@dataclass
class ObstacleCheck:
    """How one obstacle (one bead of a :class:`~shapeopt_hydrogel.obstacles.Beads`) meets
    the gel's boundary.

    Attributes
    ----------
    label : str
        What the problems call it: ``"bead 7 (radius 0.3)"``, ``"obstacle 1 (Plane(...))"``.
    kind : str
        ``"bead"``, ``"sphere"``, ``"ellipsoid"``, ``"superellipsoid"`` or ``"plane"``.
    obstacle : int or None
        Its position in the ``obstacles`` given (``None``: from ``bead_centers``).
    bead : int or None
        The bead's index among its obstacle's centres (``None``: not a bead).
    method : str
        ``"exact"`` (spheres, beads, ellipsoids), ``"vertices"`` (planes: exact too) or
        ``"sampled"`` (superellipsoids).
    radius : float or None
        ``R`` of the chord error (the smallest radius of an ellipsoid; ``None`` for a plane).
    center : list of float or None
        Its centre (``None`` for a plane).
    center_element : int or None
        The gel's element that contains its centre (``None``: the centre is outside the gel).
    depth : float or None
        How deep the gel reaches into it: the largest penetration of a boundary face,
        ``R - dist(c, face)``; when its centre is inside the gel, ``R`` plus the distance from
        the centre to the gel's boundary (the gel covers it that deep; ellipsoids in the
        measure of ``depth_at``).  Negative: the clearance.  ``None``: no boundary face comes
        near the obstacle (within ``R`` plus two face sizes; a plane's is always measured).
    tolerance : float or None
        The tolerance of that face (the nearest one when the centre is inside).
    face : int or None
        That face's id, into ``mesh.cells(dim - 1)``.
    point : list of float or None
        Its deepest point.
    faces_beyond : int
        Boundary faces deeper than their tolerance.
    beyond_depth, beyond_tolerance : float or None
        The penetration and tolerance of the deepest of those faces (``None`` if there is
        none; usually the deepest face itself, but a deeper face may be within a larger
        tolerance).
    faces_between : int
        Those of them whose vertices are all within the tolerance: the face cuts into the
        obstacle between its vertices, which vertex constraints cannot prevent.
    vertices_inside : int
        Boundary vertices deeper than the tolerance of one of their faces: the vertex
        constraint itself did not hold.
    vertex_depth : float or None
        The deepest of those vertices (``None`` if there is none).
    oversized_faces : int
        Faces in contact (closer than ``1e-6 R``) whose circumradius is at least ``R``: the
        contact is not resolved.
    largest_contact_face : float or None
        The largest circumradius among those faces.
    """

    label: str
    kind: str
    obstacle: int | None
    bead: int | None
    method: str
    radius: float | None = None
    center: list | None = None
    center_element: int | None = None
    depth: float | None = None
    tolerance: float | None = None
    face: int | None = None
    point: list | None = None
    faces_beyond: int = 0
    beyond_depth: float | None = None
    beyond_tolerance: float | None = None
    faces_between: int = 0
    vertices_inside: int = 0
    vertex_depth: float | None = None
    oversized_faces: int = 0
    largest_contact_face: float | None = None

    @property
    def ok(self):
        return self.center_element is None and self.faces_beyond == 0 and self.oversized_faces == 0

    def problem(self):
        """One sentence saying what is wrong and what to do, or ``None``."""
        if self.ok:
            return None
        curved = self.kind != "plane"
        what = "bead" if self.kind == "bead" else "obstacle"
        parts = []
        if self.center_element is not None:
            c = ", ".join(f"{x:.3g}" for x in self.center)
            parts.append(f"its centre ({c}) is inside the gel (element {self.center_element}), which covers "
                         f"it {self.depth:.3g} deep")
        if self.faces_beyond:
            n = self.faces_beyond
            if not curved:
                allowance = "the rounding floor"
            elif self.beyond_tolerance <= 2 * RELATIVE_FLOOR * self.radius:
                allowance = f"no chord-error allowance for a face larger than the {what}"
            else:
                allowance = "from the chord error"
                if self.kind in ("ellipsoid", "superellipsoid"):
                    allowance += f" with its smallest radius of curvature {self.radius:.3g}"
            if self.method == "sampled":
                allowance += "; sampled, not exact"
            parts.append(f"{n} boundary face{'s cut up to' if n != 1 else ' cuts'} "
                         f"{self.beyond_depth:.3g} into it (tolerance {self.beyond_tolerance:.3g}, {allowance})")
        if self.vertices_inside:
            n = self.vertices_inside
            parts.append(f"{n} boundary vert{'ices are' if n != 1 else 'ex is'} {'inside' if curved else 'behind'} "
                         f"it, up to {self.vertex_depth:.3g} deep: the solve did not keep the gel out of it "
                         f"(not a feasible state; check that the run converged)")
        if self.oversized_faces:
            parts.append(f"the contact is not resolved: boundary faces near the {what} are larger than the {what} "
                         f"({self.oversized_faces} in contact, circumradius up to {self.largest_contact_face:.3g} "
                         f"against radius {self.radius:.3g})")
        if curved and (self.oversized_faces or self.faces_between or self.center_element is not None):
            advice = f"refine the gel's surface (--surface-mesh-size) near {'the beads' if what == 'bead' else 'it'}"
            if self.center_element is not None:
                advice += f", and start with every {what} outside the gel"
            parts.append(advice)
        return f"{self.label}: " + "; ".join(parts)

    def as_dict(self):
        d = {k: _py(getattr(self, k)) for k in self.__dataclass_fields__}
        d["ok"] = self.ok
        return d


@dataclass
class CenterInside:
    """An obstacle's centre that lies inside the gel.

    Attributes
    ----------
    label : str
    obstacle : int or None
    bead : int or None
    center : list of float
    element : int
        A top-grade element of the gel that contains it.
    """

    label: str
    obstacle: int | None
    bead: int | None
    center: list
    element: int

    def problem(self):
        c = ", ".join(f"{x:.3g}" for x in self.center)
        return (f"{self.label}: its centre ({c}) is inside the gel (element {self.element}): the gel has closed "
                f"over it; refine the gel's surface (--surface-mesh-size) near the beads, and start with every "
                f"obstacle outside the gel")

    def as_dict(self):
        return {k: _py(getattr(self, k)) for k in self.__dataclass_fields__}


@dataclass
class GeometryReport:
    """What :func:`check_geometry` found.

    Attributes
    ----------
    obstacles : list of ObstacleCheck
        One per obstacle, one per bead of a :class:`~shapeopt_hydrogel.obstacles.Beads`.
    faces_beyond : int
        Boundary faces deeper than their tolerance into at least one obstacle.
    centers_inside : list of CenterInside
        Every obstacle centre inside the gel (its :class:`ObstacleCheck` says so too).
    inverted : ndarray of int or None
        Top-grade elements whose orientation differs from the reference's (``None``: no
        reference was given).
    degenerate : ndarray of int
        Top-grade elements of zero volume (``|V| <= 1e-12 l_max^dim``).
    problems : list of str
        One sentence per problem, each saying what to do.
    faces_checked, elements_checked : int
    """

    obstacles: list = field(default_factory=list)
    faces_beyond: int = 0
    centers_inside: list = field(default_factory=list)
    inverted: np.ndarray | None = None
    degenerate: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    problems: list = field(default_factory=list)
    faces_checked: int = 0
    elements_checked: int = 0

    @property
    def ok(self):
        """No problem found."""
        return not self.problems

    def raise_if_failed(self):
        """Raise :class:`GeometryError` listing the problems; return the report if none."""
        if self.problems:
            raise GeometryError(self)
        return self

    def as_dict(self):
        """Plain lists, numbers, strings and ``None`` only (``json.dumps`` takes it)."""
        return {
            "ok": self.ok,
            "problems": list(self.problems),
            "faces_checked": int(self.faces_checked),
            "elements_checked": int(self.elements_checked),
            "faces_beyond": int(self.faces_beyond),
            "obstacles": [c.as_dict() for c in self.obstacles],
            "centers_inside": [c.as_dict() for c in self.centers_inside],
            "inverted": None if self.inverted is None else _py(self.inverted),
            "degenerate": _py(self.degenerate),
        }

    def __str__(self):
        head = (f"geometry {'ok' if self.ok else 'FAILS'}: {self.faces_checked} boundary faces against "
                f"{len(self.obstacles)} obstacle{'s' if len(self.obstacles) != 1 else ''}, "
                f"{self.elements_checked} elements")
        return "\n".join([head] + [f"  - {p}" for p in self.problems])


# -------------------------------------------------------------------------------------------
# the check
# -------------------------------------------------------------------------------------------
#: barycentric sample points of a triangle for obstacles without an exact distance:
#: vertices, edge midpoints, edge quarter points, centroid and three inner points (16)
_TRIANGLE_SAMPLES = np.array(
    [[1, 0, 0], [0, 1, 0], [0, 0, 1],
     [0.5, 0.5, 0], [0, 0.5, 0.5], [0.5, 0, 0.5],
     [0.75, 0.25, 0], [0.25, 0.75, 0], [0, 0.75, 0.25], [0, 0.25, 0.75], [0.25, 0, 0.75], [0.75, 0, 0.25],
     [1 / 3, 1 / 3, 1 / 3],
     [2 / 3, 1 / 6, 1 / 6], [1 / 6, 2 / 3, 1 / 6], [1 / 6, 1 / 6, 2 / 3]])
#: ... and of a segment (9)
_SEGMENT_SAMPLES = np.c_[1 - np.linspace(0, 1, 9), np.linspace(0, 1, 9)]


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
            self.reach, self.rho, self.tree = 0.0, np.zeros(0), None

    def near(self, center, radius):
        """Ids (into the faces under test) of every face that may come within ``radius``
        of ``center``, and a few more."""
        if self.tree is None:
            return np.zeros(0, dtype=np.int64)
        return np.asarray(self.tree.query_ball_point(center, radius + 2.0 * self.reach + 1e-12 * radius),
                          dtype=np.int64)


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


def _spheres(faces, centers, radius, checks, elements):
    """Exact penetration of the faces into equal spheres (one check per centre); a centre
    inside the gel (``elements >= 0``) is covered ``R + dist(c, boundary)`` deep."""
    from scipy.spatial import cKDTree

    covered = np.flatnonzero(elements >= 0)
    for b in covered:
        checks[b].center_element = int(elements[b])
    if faces.tree is None:
        return np.zeros(faces.m, dtype=bool)
    if covered.size:
        d, f, Q = _nearest_faces(faces, centers[covered])
        tol = _tolerance(radius, faces.rho[f])
        for j, b in enumerate(covered):  # one step per covered centre
            c = checks[b]
            c.depth, c.tolerance = radius + float(d[j]), float(tol[j])
            c.face, c.point = int(faces.ids[f[j]]), [float(x) for x in Q[j]]
    pairs = cKDTree(centers).sparse_distance_matrix(
        faces.tree, radius + 2.0 * faces.reach + 1e-12 * radius, output_type="ndarray")
    b, f = pairs["i"].astype(np.int64), pairs["j"].astype(np.int64)
    if b.size == 0:
        return np.zeros(faces.m, dtype=bool)
    C = centers[b]
    X = faces.X[f]
    Q = closest_points(C, X)
    depth = radius - np.linalg.norm(Q - C, axis=1)
    vdepth = radius - np.linalg.norm(X - C[:, None], axis=2)
    tol = _tolerance(radius, faces.rho[f])
    return _record(checks, faces, b, f, depth, tol, Q, vdepth, contact_radius=radius, keep=elements >= 0)


def _nearest_faces(faces, points):
    """Exact distance from each point to its nearest face, that face and its closest point."""
    d0 = faces.tree.query(points)[0]  # the nearest centroid: the nearest face is no farther
    lists = faces.tree.query_ball_point(points, d0 + faces.reach * (1 + 1e-9) + 1e-12 * (1 + d0))
    counts = np.fromiter((len(x) for x in lists), dtype=np.int64, count=len(lists))  # one per point
    p = np.repeat(np.arange(points.shape[0]), counts)
    f = np.concatenate([np.asarray(x, dtype=np.int64) for x in lists])
    Q = closest_points(points[p], faces.X[f])
    dist = np.linalg.norm(Q - points[p], axis=1)
    best = _group_worst(p, (-dist,), points.shape[0])
    return dist[best], f[best], Q[best]


def smallest_curvature_radius(obstacle):
    """The smallest radius of curvature of a (super)ellipsoid's surface, which the chord error
    of faces lying on it is measured with: its smallest radius for an ellipsoid; for
    ``sum |u_i|^n = 1`` (``n > 2``) the rounded edges are tighter, ``a sqrt 2 / ((n - 1)
    2^(1/n))`` for the smallest radius ``a`` (0.40 a for n = 4)."""
    a = float(obstacle.radii.min())
    n = float(obstacle.n)
    return a if n == 2 else a * np.sqrt(2.0) / ((n - 1.0) * 2.0 ** (1.0 / n))


def _ellipsoid(faces, obstacle, check, element):
    """Penetration in the ellipsoid's own measure: exact for ``n = 2`` (the distance to the
    unit sphere once each axis is scaled by its radius), sampled otherwise.  A centre inside
    the gel (``element >= 0``) is covered ``R (1 + rho_min)`` deep, ``rho_min`` the scaled
    distance from it to the nearest face: every face is measured then."""
    c, r, R = obstacle.center, obstacle.radii, float(obstacle.radii.min())
    exact = obstacle.n == 2
    covered = element >= 0
    if covered:
        check.center_element = int(element)
    f = np.arange(faces.m) if covered else faces.near(c, float(r.max() if exact else np.linalg.norm(r)))
    if f.size == 0:
        return np.zeros(faces.m, dtype=bool)
    X = faces.X[f]
    if exact:
        U = (X - c) / r
        Qu = closest_points(np.zeros((f.size, c.size)), U)
        depth = (1.0 - np.linalg.norm(Qu, axis=1)) * R
        Q = c + r * Qu
    else:
        B = _TRIANGLE_SAMPLES if X.shape[1] == 3 else _SEGMENT_SAMPLES
        S = np.einsum("sk,mkd->msd", B, X)
        d = obstacle.depth_at(S.reshape(-1, c.size)).reshape(f.size, B.shape[0])
        j = np.argmax(d, axis=1)
        depth, Q = d[np.arange(f.size), j], S[np.arange(f.size), j]
    vdepth = obstacle.depth_at(X.reshape(-1, c.size)).reshape(X.shape[:2])
    tol = _tolerance(smallest_curvature_radius(obstacle), faces.rho[f])
    mask = _record([check], faces, np.zeros(f.size, dtype=np.int64), f, depth, tol, Q, vdepth, contact_radius=R)
    if covered:
        check.depth = 2.0 * R - check.depth  # (1 + rho_min) R from (1 - rho_min) R
    return mask


def _plane(faces, obstacle, check, size):
    """A face goes no deeper behind a plane than its deepest vertex: exact from the vertices."""
    if faces.m == 0:
        return np.zeros(0, dtype=bool)
    vdepth = obstacle.depth_at(faces.X.reshape(-1, faces.X.shape[2])).reshape(faces.X.shape[:2])
    f = np.arange(faces.m)
    j = np.argmax(vdepth, axis=1)
    tol = np.full(faces.m, RELATIVE_FLOOR * size)
    return _record([check], faces, np.zeros(faces.m, dtype=np.int64), f, vdepth[f, j], tol, faces.X[f, j], vdepth)


def _locate(mesh, points):
    """A top-grade element containing each point (barycentric signs), -1 outside."""
    from scipy.spatial import cKDTree

    out = np.full(points.shape[0], -1, dtype=np.int64)
    cells = mesh.cells(mesh.max_grade)
    if points.shape[0] == 0 or cells.shape[0] == 0:
        return out
    X = mesh.vertices[cells]
    centroids = X.mean(axis=1)
    reach = float(np.linalg.norm(X - centroids[:, None], axis=2).max())
    lists = cKDTree(centroids).query_ball_point(points, reach * (1 + 1e-9))
    counts = np.fromiter((len(x) for x in lists), dtype=np.int64, count=len(lists))  # one per point
    if counts.sum() == 0:
        return out
    p = np.repeat(np.arange(points.shape[0]), counts)
    e = np.concatenate([np.asarray(x, dtype=np.int64) for x in lists if x])
    E = X[e, 1:] - X[e, :1]  # (n, dim, dim): edge vectors from vertex 0
    D = points[p] - X[e, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        if mesh.dim == 3:
            det = _dot(E[:, 0], np.cross(E[:, 1], E[:, 2]))
            lam = np.stack([_dot(D, np.cross(E[:, 1], E[:, 2])), _dot(E[:, 0], np.cross(D, E[:, 2])),
                            _dot(E[:, 0], np.cross(E[:, 1], D))], axis=1) / det[:, None]
        else:
            def cross2(a, b):
                return a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]

            det = cross2(E[:, 0], E[:, 1])
            lam = np.stack([cross2(D, E[:, 1]), cross2(E[:, 0], D)], axis=1) / det[:, None]
        inside = (det != 0) & np.all(lam >= -INSIDE_TOLERANCE, axis=1) & (lam.sum(axis=1) <= 1 + INSIDE_TOLERANCE)
    points_inside, first = np.unique(p[inside], return_index=True)
    out[points_inside] = e[inside][first]  # the first element found that contains the point
    return out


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


def _dim_of(obstacle):
    if isinstance(obstacle, Beads):
        return obstacle.centers.shape[1]
    if isinstance(obstacle, Superellipsoid):
        return obstacle.center.size
    return obstacle.normal.size


def check_geometry(mesh, obstacles, reference=None, bead_centers=None, bead_radius=None, boundary=None):
    """Check that a confined gel's boundary *faces*, not only its vertices, stay out of the
    obstacles.

    Parameters
    ----------
    mesh : shapeopt.Mesh
        The confined gel: tetrahedra in 3D (triangles in 2D).
    obstacles : obstacle or iterable of obstacles
        :class:`~shapeopt_hydrogel.obstacles.Sphere`, ``Beads``, ``Plane``, ``Ellipsoid`` or
        ``Superellipsoid`` objects, as given to the one-sided constraints.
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
    if obstacles is None:
        obstacles = []
    elif not isinstance(obstacles, (list, tuple)):
        obstacles = [obstacles] if hasattr(obstacles, "depth_at") else list(obstacles)
    for i, obs in enumerate(obstacles):
        if not isinstance(obs, (Beads, Superellipsoid, Plane)):
            raise ParameterError(f"check_geometry knows the geometry of Sphere, Beads, Plane, Ellipsoid and "
                                 f"Superellipsoid obstacles; obstacle {i} is {obs!r}")
        if _dim_of(obs) != mesh.dim:
            raise ParameterError(f"obstacle {i} ({obs!r}) is {_dim_of(obs)}-dimensional, "
                                 f"the gel {mesh.dim}-dimensional")

    # beads given as arrays: checked once, with the Beads among the obstacles if it is the same
    extra = None
    if bead_radius is not None and bead_centers is None:
        raise ParameterError("bead_radius needs bead_centers")
    if bead_centers is not None:
        C = np.array(bead_centers, dtype=float)
        C = C[None, :] if C.ndim == 1 else C
        if C.ndim != 2 or C.shape[1] != mesh.dim or not np.all(np.isfinite(C)):
            raise ParameterError(f"bead_centers must be a finite (n_beads, {mesh.dim}) array, got shape "
                                 f"{np.shape(bead_centers)}")
        if bead_radius is not None:
            bead_radius = float(bead_radius)
            if not (np.isfinite(bead_radius) and bead_radius > 0):
                raise ParameterError(f"bead_radius must be finite and > 0, got {bead_radius!r}")
        same = any(isinstance(o, Beads) and o.centers.shape == C.shape and np.array_equal(o.centers, C)
                   and (bead_radius is None or o.radius == bead_radius) for o in obstacles)
        if not same and C.shape[0]:
            extra = (C, bead_radius)

    faces = _Faces(mesh, _face_ids(mesh, boundary))
    lo, hi = mesh.bounding_box()
    size = float(np.linalg.norm(hi - lo)) or 1.0
    bead_sets = sum(isinstance(o, Beads) for o in obstacles) + (extra is not None)

    def bead_label(b, radius, source):
        qualifier = f" of {source}" if bead_sets > 1 else ""
        return f"bead {b}{qualifier}" + (f" (radius {radius:.3g})" if radius is not None else "")

    # every centre located in one query, before the faces are measured: a covered centre
    # turns the depth of its obstacle into R + (distance to the boundary)
    sets = []  # (obstacle or None, centres (n, dim), labels, obstacle index)
    for i, obs in enumerate(obstacles):
        if isinstance(obs, Beads):
            sets.append((obs, obs.centers, [bead_label(b, obs.radius, f"obstacle {i}")
                                            for b in range(obs.centers.shape[0])], i))
        elif isinstance(obs, Plane):
            sets.append((obs, np.zeros((0, mesh.dim)), [f"obstacle {i} ({obs!r})"], i))
        else:
            sets.append((obs, obs.center[None, :], [f"obstacle {i} ({obs!r})"], i))
    if extra is not None:
        C, R = extra
        sets.append((None, C, [bead_label(b, R, "bead_centers") for b in range(C.shape[0])], None))
    all_centers = np.concatenate([c for _, c, _, _ in sets]) if sets else np.zeros((0, mesh.dim))
    elements = np.split(_locate(mesh, all_centers), np.cumsum([c.shape[0] for _, c, _, _ in sets])[:-1])

    checks, inside = [], []
    beyond = np.zeros(faces.m, dtype=bool)
    for (obs, C, labels, i), where in zip(sets, elements):
        beads = isinstance(obs, Beads) or obs is None
        for b in np.flatnonzero(where >= 0):
            inside.append(CenterInside(labels[b], i, int(b) if beads else None, [float(x) for x in C[b]],
                                       int(where[b])))
        if obs is None and extra[1] is None:
            continue  # bead centres without a radius: only their place is checked
        if beads:
            R = obs.radius if obs is not None else extra[1]
            group = [ObstacleCheck(labels[b], "bead", i, b, "exact", radius=R, center=[float(x) for x in C[b]])
                     for b in range(C.shape[0])]
            beyond |= _spheres(faces, C, R, group, where)
            checks += group
            continue
        if isinstance(obs, Plane):
            check = ObstacleCheck(labels[0], "plane", i, None, "vertices")
            beyond |= _plane(faces, obs, check, size)
        elif isinstance(obs, Sphere) or (obs.n == 2 and np.all(obs.radii == obs.radii[0])):
            check = ObstacleCheck(labels[0], "sphere", i, None, "exact", radius=float(obs.radii[0]),
                                  center=[float(x) for x in obs.center])
            beyond |= _spheres(faces, C, check.radius, [check], where)
        else:
            check = ObstacleCheck(labels[0], "ellipsoid" if obs.n == 2 else "superellipsoid", i, None,
                                  "exact" if obs.n == 2 else "sampled", radius=smallest_curvature_radius(obs),
                                  center=[float(x) for x in obs.center])
            beyond |= _ellipsoid(faces, obs, check, where[0])
        checks.append(check)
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
