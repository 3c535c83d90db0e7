"""Mesh generation (``so.meshgen``): balls, spheres, boxes, lines and level-set domains.

Every generator returns a :class:`~shapeopt.mesh.Mesh` with no unused vertices whose
top-dimensional elements (edges on a line, triangles in the plane, tetrahedra in space) are
all positively oriented; closed surfaces have outward normals.  Results are deterministic:
the same arguments (and ``seed``) give the same mesh.

Unstructured meshes come from a DistMesh-style algorithm (Persson & Strang 2004): points
start on a well-shaped lattice (hexagonal in 2D, body-centred cubic in 3D), repel each other
along the edges of their Delaunay triangulation (``scipy.spatial.Delaunay``) until the
edge lengths even out, and points that leave the domain are projected back onto its
boundary.  The final triangulation is cleaned: elements outside the domain and flat
boundary elements are removed, interior slivers are broken up by nudging their vertices and
re-triangulating, boundary vertices are projected onto the boundary one last time.
"""

import math
from itertools import combinations

import numpy as np
from scipy.spatial import ConvexHull, Delaunay, cKDTree

from ..errors import MeshError, ParameterError
from .mesh import Mesh
from .quality import MeshQuality, min_angles, quality, radius_ratios
from .refine import Refinement, refine

__all__ = [
    "ball", "nested_balls", "onto_sphere", "point_sizing", "sphere", "box", "line", "circle", "from_levelset",
    "refine", "Refinement", "quality", "radius_ratios", "min_angles", "MeshQuality",
]

_GOLDEN_ANGLE = math.pi * (3.0 - math.sqrt(5.0))
# below this normalized radius ratio an element counts as a sliver to be repaired
_SLIVER_RATIO = 0.2
# points moving farther than this (times h) since the last triangulation trigger a new one
_RETRIANGULATE = 0.2
# default surface edge length of 3D balls, relative to the radius: the inscribed polyhedron
# of a uniform h = 0.3 mesh misses 3.4% of the volume, at 0.18 R it misses about 1.2%
_SURFACE_H = 0.18
# a graded ball refuses a size field that would need more points than this (the Delaunay
# triangulations of the relaxation grow with it): ~40x the default ball's
_MAX_GRADED_POINTS = 400_000
# lattice points generated at once while a graded ball thins its fine lattice (memory bound)
_LATTICE_CHUNK = 500_000


# ---------------------------------------------------------------------------------------
# argument checks
# ---------------------------------------------------------------------------------------
def _positive(name, value):
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a positive number, got {value!r}") from None
    if not math.isfinite(value) or value <= 0:
        raise ParameterError(f"{name} must be a positive finite number, got {value!r}")
    return value


def _point(name, value, dim):
    if value is None:
        return np.zeros(dim)
    p = np.asarray(value, dtype=float).ravel()
    if p.shape != (dim,) or not np.all(np.isfinite(p)):
        raise ParameterError(f"{name} must be {dim} finite coordinates, got {value!r}")
    return p


def _dimension(dim):
    if dim not in (1, 2, 3):
        raise ParameterError(f"dim must be 1, 2 or 3, got {dim!r}")
    return int(dim)


# ---------------------------------------------------------------------------------------
# simplex helpers
# ---------------------------------------------------------------------------------------
def _signed_volumes(points, cells):
    """Signed measure (times k!) of k-simplices in k dimensions."""
    X = points[cells]
    E = X[:, 1:] - X[:, :1]
    if E.shape[1] == 1:
        return E[:, 0, 0]
    return np.linalg.det(E)


def _orient_positive(points, cells):
    """Swap two vertices of every negatively oriented top-dimensional element."""
    cells = cells.copy()
    negative = _signed_volumes(points, cells) < 0
    cells[negative, -2:] = cells[negative, -1:-3:-1]
    return cells


def _compact(points, cells):
    """Drop vertices no element uses and renumber the elements."""
    used = np.unique(cells)
    new_id = np.full(points.shape[0], -1, dtype=np.int64)
    new_id[used] = np.arange(used.size)
    return points[used], new_id[cells]


def _edges(cells, nv):
    """Unique edges (m, 2) of a set of simplices."""
    pairs = cells[:, list(combinations(range(cells.shape[1]), 2))].reshape(-1, 2)
    pairs = np.sort(pairs, axis=1)
    keys = np.unique(pairs[:, 0] * np.int64(nv) + pairs[:, 1])
    return np.stack([keys // nv, keys % nv], axis=1)


def _boundary_vertices(cells, nv):
    """Vertices on faces that belong to exactly one element."""
    k = cells.shape[1]
    faces = np.sort(cells[:, list(combinations(range(k), k - 1))].reshape(-1, k - 1), axis=1)
    _, inverse, counts = np.unique(faces, axis=0, return_inverse=True, return_counts=True)
    single = counts[inverse.ravel()] == 1
    mask = np.zeros(nv, dtype=bool)
    mask[faces[single].ravel()] = True
    return mask


def _simplex_quality(points, cells):
    """Radius ratios of top-dimensional simplices (without building a Mesh)."""
    dim = points.shape[1]
    if dim == 1:
        return np.ones(cells.shape[0])
    return radius_ratios(Mesh(points, cells)) if cells.size else np.zeros(0)


# ---------------------------------------------------------------------------------------
# lattices
# ---------------------------------------------------------------------------------------
def _lattice(lower, upper, h):
    """Well-shaped point lattice filling the box [lower, upper] with spacing ~h."""
    dim = lower.size
    if dim == 1:
        n = max(int(math.ceil((upper[0] - lower[0]) / h)), 1)
        return np.linspace(lower[0], upper[0], n + 1)[:, None]
    if dim == 2:
        # hexagonal lattice: equilateral triangles of side h
        dy = h * math.sqrt(3.0) / 2.0
        ys = np.arange(lower[1], upper[1] + 0.5 * dy, dy)
        xs = np.arange(lower[0], upper[0] + h, h)
        X, Y = np.meshgrid(xs, ys)
        X = X + 0.5 * h * (np.arange(ys.size) % 2)[:, None]
        return np.column_stack([X.ravel(), Y.ravel()])
    # body-centred cubic: its Delaunay tetrahedra are all congruent and well shaped; the
    # cube side a gives edges a and a*sqrt(3)/2, mean ~ h for a = 1.08 h
    a = 1.08 * h
    axes = [np.arange(lower[i] - a, upper[i] + a, a) for i in range(3)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    return np.vstack([grid, grid + 0.5 * a])


def _sphere_points(n):
    """n nearly uniform points on the unit sphere (Fibonacci spiral)."""
    i = np.arange(n) + 0.5
    z = 1.0 - 2.0 * i / n
    r = np.sqrt(np.clip(1.0 - z * z, 0.0, None))
    phi = _GOLDEN_ANGLE * i
    return np.column_stack([r * np.cos(phi), r * np.sin(phi), z])


# ---------------------------------------------------------------------------------------
# the DistMesh-style engine
# ---------------------------------------------------------------------------------------
def _delaunay(points):
    return Delaunay(points, qhull_options="Qbb Qc Qz Q12" if points.shape[1] > 1 else "").simplices


def _triangulate(points, inside, geps):
    """Delaunay simplices whose centroid lies inside the domain."""
    cells = _delaunay(points).astype(np.int64)
    centroids = points[cells].mean(axis=1)
    return cells[inside(centroids) > -geps]


def _relax(points, inside, project, pinned, h, iterations, geps, size=None, fixed=None):
    """Spring relaxation of ``points`` (DistMesh): repulsive bars, boundary projection.

    ``pinned`` marks points that always lie on the boundary (they slide along it); other
    points are projected onto it only when they leave the domain.  ``size(x)`` is the
    relative target edge length at points x (uniform when None); ``fixed`` marks points
    that do not move at all.
    """
    dim = points.shape[1]
    fscale = 1.0 + 0.4 / 2 ** (dim - 1)
    deltat = 0.2
    p = points.copy()
    last = np.full_like(p, np.inf)
    bars = None
    nv = p.shape[0]
    for _ in range(iterations):
        if bars is None or np.max(np.sum((p - last) ** 2, axis=1)) > (_RETRIANGULATE * h) ** 2:
            last = p.copy()
            bars = _edges(_triangulate(p, inside, geps), nv)
        vec = p[bars[:, 0]] - p[bars[:, 1]]
        L = np.sqrt(np.einsum("ij,ij->i", vec, vec))
        if size is None:
            L0 = fscale * (np.mean(L**dim)) ** (1.0 / dim)
        else:
            target = size(0.5 * (p[bars[:, 0]] + p[bars[:, 1]]))
            L0 = target * fscale * (np.sum(L**dim) / np.sum(target**dim)) ** (1.0 / dim)
        F = np.maximum(L0 - L, 0.0) / L
        Fvec = F[:, None] * vec
        force = np.zeros_like(p)
        for j in range(dim):
            force[:, j] = np.bincount(bars[:, 0], Fvec[:, j], nv) - np.bincount(bars[:, 1], Fvec[:, j], nv)
        if fixed is not None:
            force[fixed] = 0.0
        old = p
        p = p + deltat * force
        outside = (inside(p) < 0) | pinned
        if outside.any():
            p[outside] = project(p[outside])
        move = np.sqrt(np.sum((p - old) ** 2, axis=1))[~outside]
        if move.size and move.max() < 1e-3 * h:
            break
    return p


def _finish(points, inside, project, h, geps, seed, max_repairs=12, size=None):
    """Final triangulation, cleaning and sliver repair; returns (points, cells).

    ``size(x)``, when given, is the relative target edge length: a sliver's vertices are
    nudged by a fraction of the local size instead of ``h`` (a graded mesh's coarse
    elements need larger nudges than its finest).
    """
    rng = np.random.default_rng(seed)
    dim = points.shape[1]
    p = points.copy()
    for attempt in range(max_repairs + 1):
        cells = _triangulate(p, inside, geps)
        p_used, cells = _compact(p, cells)
        bnd = _boundary_vertices(cells, p_used.shape[0])
        q = p_used.copy()
        q[bnd] = project(q[bnd])
        cells = _orient_positive(q, cells)
        ratios = _simplex_quality(q, cells)
        bad = ratios < _SLIVER_RATIO
        # flat elements with every vertex on the boundary are removed: the surface behind
        # them is still closed (their inner faces take over) and the lost volume is tiny
        all_boundary = bnd[cells].all(axis=1)
        drop = bad & all_boundary
        if drop.any():
            cells = cells[~drop]
            q, cells = _compact(q, cells)
            bnd = _boundary_vertices(cells, q.shape[0])
            ratios = _simplex_quality(q, cells)
            bad = ratios < _SLIVER_RATIO
        if not bad.any() or attempt == max_repairs or dim == 1:
            return q, cells
        # interior slivers: nudge the interior vertices of each bad element by a random
        # step (a fraction of h) and re-triangulate; Delaunay then connects them differently
        victims = np.unique(cells[bad].ravel())
        victims = victims[~bnd[victims]]
        if victims.size == 0:
            return q, cells
        p = q.copy()
        step = rng.normal(size=(victims.size, dim))
        local_h = h if size is None else size(p[victims])[:, None]
        step *= (0.15 * local_h) / np.linalg.norm(step, axis=1, keepdims=True)
        p[victims] += step
        out = inside(p) < 0
        p[out] = project(p[out])
    return q, cells


def _numeric_projector(f, h, iterations=8):
    """Projection onto the zero level set of f by Newton steps with a numerical gradient."""
    eps = 1e-7 * h

    def project(x):
        x = np.array(x, dtype=float)
        if x.shape[0] == 0:
            return x
        dim = x.shape[1]
        for _ in range(iterations):
            d = f(x)
            grad = np.empty_like(x)
            for j in range(dim):
                e = np.zeros(dim)
                e[j] = eps
                grad[:, j] = (f(x + e) - f(x - e)) / (2 * eps)
            g2 = np.einsum("ij,ij->i", grad, grad)
            g2[g2 == 0] = 1.0
            x = x - (d / g2)[:, None] * grad
            if np.max(np.abs(d)) < 1e-14 * max(h, 1.0):
                break
        return x

    return project


def _vectorized(f, dim):
    def inside(x):
        values = np.asarray(f(x), dtype=float)
        if values.shape != (x.shape[0],):
            raise ParameterError(
                f"the level-set function must map (n, {dim}) points to n values, "
                f"got shape {values.shape}"
            )
        return values

    return inside


def _mesh_interval_pieces(inside, lower, upper, h):
    """1D level set: mesh every interval where f > 0 with edges of length <= h."""
    n_probe = max(int(math.ceil((upper - lower) / h)) * 8, 16)
    xs = np.linspace(lower, upper, n_probe + 1)
    vals = inside(xs[:, None])
    positive = vals > 0
    pieces = []

    def root(a, b):
        fa = inside(np.array([[a]]))[0]
        for _ in range(80):
            m = 0.5 * (a + b)
            fm = inside(np.array([[m]]))[0]
            if (fm > 0) == (fa > 0):
                a, fa = m, fm
            else:
                b = m
        return 0.5 * (a + b)

    i = 0
    while i <= n_probe:
        if not positive[i]:
            i += 1
            continue
        j = i
        while j + 1 <= n_probe and positive[j + 1]:
            j += 1
        a = xs[i] if i == 0 else root(xs[i], xs[i - 1])
        b = xs[j] if j == n_probe else root(xs[j], xs[j + 1])
        pieces.append((a, b))
        i = j + 1
    if not pieces:
        raise MeshError("the level-set function is nowhere positive inside the bounding box")
    vertices, cells, offset = [], [], 0
    for a, b in pieces:
        n = max(int(math.ceil((b - a) / h)), 1)
        vertices.append(np.linspace(a, b, n + 1))
        cells.append(offset + np.column_stack([np.arange(n), np.arange(1, n + 1)]))
        offset += n + 1
    return Mesh(np.concatenate(vertices)[:, None], {1: np.vstack(cells)})


def from_levelset(f, bbox, h, iterations=None, seed=0):
    """Mesh the domain ``f(x) > 0`` inside a bounding box.

    Parameters
    ----------
    f : callable
        Vectorized level-set function: ``f(x)`` with ``x`` of shape ``(n, dim)`` returns
        ``n`` values, positive inside the domain, zero on its boundary.  A signed distance
        (positive inside) gives the best boundary; any smooth function works.
    bbox : array_like, shape (2, dim)
        ``(lower, upper)`` corners of a box containing the domain; ``dim`` = 1, 2 or 3.
    h : float
        Target edge length.
    iterations : int, optional
        Maximum number of relaxation steps (default 200 in 2D, 80 in 3D); the loop stops
        earlier once points stop moving.
    seed : int
        Seed of the random nudges that break up slivers; same seed, same mesh.

    Returns
    -------
    Mesh
        Edges (1D), triangles (2D) or tetrahedra (3D), positively oriented, with boundary
        vertices projected onto the zero level set.

    Examples
    --------
    >>> import numpy as np, shapeopt as so
    >>> ring = lambda x: np.minimum(1 - np.hypot(x[:, 0], x[:, 1]), np.hypot(x[:, 0], x[:, 1]) - 0.5)
    >>> m = so.meshgen.from_levelset(ring, [[-1, -1], [1, 1]], h=0.2)
    >>> abs(so.Area().total(m) - np.pi * 0.75) < 0.05
    True
    """
    box_ = np.asarray(bbox, dtype=float)
    if box_.ndim != 2 or box_.shape[0] != 2 or box_.shape[1] not in (1, 2, 3):
        raise ParameterError(f"bbox must be [lower, upper] with 1 to 3 coordinates each, got {bbox!r}")
    lower, upper = box_
    if not np.all(upper > lower):
        raise ParameterError(f"bbox upper corner {upper.tolist()} must exceed lower corner {lower.tolist()}")
    h = _positive("h", h)
    dim = lower.size
    inside = _vectorized(f, dim)
    if dim == 1:
        return _mesh_interval_pieces(inside, lower[0], upper[0], h)
    project = _numeric_projector(inside, h)
    points = _lattice(lower, upper, h)
    points = points[np.all((points >= lower) & (points <= upper), axis=1)]
    geps = 1e-3 * h
    points = points[inside(points) > geps]
    if points.shape[0] < dim + 1:
        raise MeshError(
            f"the level-set domain holds fewer than {dim + 1} lattice points at h={h}; "
            "decrease h or check the sign of f (positive inside)"
        )
    iterations = (200 if dim == 2 else 80) if iterations is None else int(iterations)
    pinned = np.zeros(points.shape[0], dtype=bool)
    points = _relax(points, inside, project, pinned, h, iterations, geps)
    V, cells = _finish(points, inside, project, h, geps, seed)
    return Mesh(V, {dim: cells})


# ---------------------------------------------------------------------------------------
# balls and spheres
# ---------------------------------------------------------------------------------------
def _sphere_surface_points(h, iterations=30):
    """Unit-sphere points with spacing ~h, relaxed along the sphere; (points, triangles)."""
    # a closed triangulated surface with N vertices has 2N - 4 triangles of area ~ sqrt(3)/4 h^2
    n = max(int(round(8.0 * math.pi / (math.sqrt(3.0) * h * h))) + 2, 12)
    p = _sphere_points(n)
    p = _spread_on_sphere(p, iterations, lambda p, bars, L: 1.2 * np.sqrt(np.mean(L**2)))
    return p, ConvexHull(p).simplices


def _spread_on_sphere(p, iterations, rest_lengths):
    """Unit-sphere points ``p`` pushed apart along the edges of their convex hull: springs
    that only repel, towards ``rest_lengths(p, bars, L)`` (one number or one per edge),
    moving along the sphere; the hull is recomputed every 5 steps.  Returns the points."""
    n = p.shape[0]
    tri = ConvexHull(p).simplices
    for it in range(iterations):
        bars = _edges(tri, n)
        vec = p[bars[:, 0]] - p[bars[:, 1]]
        L = np.sqrt(np.einsum("ij,ij->i", vec, vec))
        L0 = rest_lengths(p, bars, L)
        F = (np.maximum(L0 - L, 0.0) / L)[:, None] * vec
        force = np.zeros_like(p)
        for j in range(3):
            force[:, j] = np.bincount(bars[:, 0], F[:, j], n) - np.bincount(bars[:, 1], F[:, j], n)
        # only the tangential part moves points along the sphere
        force -= np.einsum("ij,ij->i", force, p)[:, None] * p
        p = p + 0.2 * force
        p /= np.linalg.norm(p, axis=1, keepdims=True)
        if it % 5 == 4:
            tri = ConvexHull(p).simplices
    return p


def _outward(points, tri, center):
    X = points[tri]
    normal = np.cross(X[:, 1] - X[:, 0], X[:, 2] - X[:, 0])
    inward = np.einsum("ij,ij->i", normal, X.mean(axis=1) - center) < 0
    tri = tri.copy()
    tri[inward, 1:] = tri[inward, :0:-1]
    return tri


def sphere(radius=1.0, h=0.2, center=None):
    """Triangulated sphere (a closed surface: grade 2 in 3D) with outward normals.

    Parameters
    ----------
    radius : float
    h : float
        Target edge length.
    center : array_like of 3 floats, optional
        Default the origin.

    Returns
    -------
    Mesh
        Vertices exactly on the sphere, triangles of near-uniform size.

    Examples
    --------
    >>> import shapeopt as so
    >>> m = so.meshgen.sphere(1.0, h=0.3)
    >>> round(so.Area().total(m), 1)
    12.3
    """
    radius = _positive("radius", radius)
    h = _positive("h", h)
    c = _point("center", center, 3)
    p, tri = _sphere_surface_points(h / radius)
    V = c + radius * p
    return Mesh(V, {2: _outward(V, tri.astype(np.int64), c)})


def _unit_ball_mesh(shell, inner, h, iterations, seed, center, radius, relax_size=None, finish_size=None):
    """The unit ball's points (``shell`` on the sphere, held there, and ``inner``) relaxed,
    triangulated and repaired, then scaled to ``radius`` about ``center``."""
    points = np.vstack([shell, inner])
    pinned = np.zeros(points.shape[0], dtype=bool)
    pinned[: shell.shape[0]] = True

    def inside(x):
        return 1.0 - np.sqrt(np.einsum("ij,ij->i", x, x))

    def project(x):
        return x / np.linalg.norm(x, axis=1, keepdims=True)

    geps = 1e-3 * h
    points = _relax(points, inside, project, pinned, h, iterations, geps, size=relax_size)
    V, cells = _finish(points, inside, project, h, geps, seed, size=finish_size)
    return Mesh(center + radius * V, {3: cells})


def _ball3(radius, h, surface_h, center, seed, iterations):
    hi = h / radius
    hs = surface_h / radius
    shell, _ = _sphere_surface_points(hs)
    rng = np.random.default_rng(seed)
    width = 2.0 * hi  # depth over which the edge length grows from surface_h to h

    def size(x):
        depth = 1.0 - np.sqrt(np.einsum("ij,ij->i", x, x))
        return hs + (hi - hs) * np.clip(depth / width, 0.0, 1.0)

    # interior lattice kept about one layer below the surface, where the relaxation will
    # settle it; the surface points are pinned to the sphere and slide along it
    core = _lattice(np.full(3, -1.0), np.full(3, 1.0), hi)
    r_core = np.linalg.norm(core, axis=1)
    if hs < hi:
        # graded layer: a fine lattice thinned to the local density (DistMesh rejection)
        core = core[r_core < 1.0 - width]
        fine = _lattice(np.full(3, -1.0), np.full(3, 1.0), hs)
        r_fine = np.linalg.norm(fine, axis=1)
        fine = fine[(r_fine >= 1.0 - width) & (r_fine < 1.0 - 0.7 * hs)]
        keep = rng.random(fine.shape[0]) < (hs / size(fine)) ** 3
        inner = np.vstack([core, fine[keep]])
    else:
        inner = core[r_core < 1.0 - 0.7 * hi]
    return _unit_ball_mesh(shell, inner, hs, iterations, seed, center, radius, relax_size=size if hs < hi else None)


def _graded_sphere_points(size, h_min, rng, iterations=30):
    """Unit-sphere points spaced by ``size(x)`` (relative lengths, smallest about ``h_min``),
    relaxed along the sphere; returns the points.

    A Fibonacci spiral at the finest spacing is thinned to the local density (DistMesh
    rejection: a point survives with probability ``(h_min / size)^2``), then the points
    repel each other along the edges of their convex hull towards edge lengths proportional
    to ``size`` at the edges' midpoints.
    """
    n = max(int(round(8.0 * math.pi / (math.sqrt(3.0) * h_min * h_min))) + 2, 12)
    p = _sphere_points(n)
    p = p[rng.random(n) < (h_min / size(p)) ** 2]

    def rest_lengths(p, bars, L):
        target = size(0.5 * (p[bars[:, 0]] + p[bars[:, 1]]))
        return 1.2 * target * np.sqrt(np.sum(L**2) / np.sum(target**2))

    return _spread_on_sphere(p, iterations, rest_lengths)


def _thinned_lattice(size, h_coarse, h_min, rng):
    """Interior points of the unit ball for the size field ``size`` (relative lengths):
    the body-centred lattice of spacing ``h_coarse`` where the field asks for no less, and
    a lattice of spacing ``h_min`` thinned to the local density (a point survives with
    probability ``(h_min / size)^3``) where it asks for finer elements.  Points closer to
    the sphere than 0.7 of their size are left out: the pinned surface points are there.

    The fine lattice is generated slab by slab (at most ``_LATTICE_CHUNK`` points at once),
    so a fine field near a few points does not hold the whole fine lattice in memory.
    """
    coarse_enough = h_coarse * (1.0 - 1e-9)
    core = _lattice(np.full(3, -1.0), np.full(3, 1.0), h_coarse)
    s = size(core)
    core = core[(s >= coarse_enough) & (np.linalg.norm(core, axis=1) < 1.0 - 0.7 * s)]
    a = 1.08 * h_min  # the spacing _lattice uses for h_min
    axes = [np.arange(-1.0 - a, 1.0 + a, a) for _ in range(3)]
    yz = np.stack(np.meshgrid(axes[1], axes[2], indexing="ij"), axis=-1).reshape(-1, 2)
    per_slab = max(_LATTICE_CHUNK // (2 * yz.shape[0]), 1)
    kept = [core]
    for start in range(0, axes[0].size, per_slab):
        xs = axes[0][start:start + per_slab]
        grid = np.column_stack([np.repeat(xs, yz.shape[0]), np.tile(yz, (xs.size, 1))])
        for sub in (grid, grid + 0.5 * a):
            r = np.linalg.norm(sub, axis=1)
            sub, r = sub[r < 1.0], r[r < 1.0]
            if not sub.size:
                continue
            s = size(sub)
            wanted = (s < coarse_enough) & (r < 1.0 - 0.7 * s)
            sub, s = sub[wanted], s[wanted]
            kept.append(sub[rng.random(sub.shape[0]) < (h_min / s) ** 3])
        if sum(k.shape[0] for k in kept) > _MAX_GRADED_POINTS:
            break
    return np.vstack(kept)


def _ball3_graded(radius, h, surface_h, center, seed, iterations, user_size):
    """The 3D ball of :func:`ball` with the edge length ``min(user_size(x), the ungraded
    ball's)`` at every point ``x`` (absolute coordinates)."""
    hi = h / radius
    hs = surface_h / radius
    width = 2.0 * hi
    rng = np.random.default_rng(seed)

    def layer(x):  # the ungraded ball's field: surface_h on the sphere, h from 2 h deep
        depth = 1.0 - np.sqrt(np.einsum("ij,ij->i", x, x))
        return hs + (hi - hs) * np.clip(depth / width, 0.0, 1.0)

    def size(x):
        values = np.asarray(user_size(center + radius * x), dtype=float)
        if values.shape != (x.shape[0],):
            raise ParameterError(f"size must map (n, 3) points to n edge lengths, got shape {values.shape}")
        bad = ~(np.isfinite(values) & (values > 0))
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise ParameterError(f"size must give positive finite edge lengths; it gives {values[i]!r} at "
                                 f"{(center + radius * x[i]).round(6).tolist()}")
        return np.minimum(values / radius, layer(x))

    # the finest edge the field asks for, probed on the sphere at the ungraded spacing and
    # then at the finest one found (a finer feature smaller than that spacing is missed)
    h_min = hs
    for _ in range(2):
        n_probe = max(int(round(8.0 * math.pi / (math.sqrt(3.0) * h_min * h_min))) + 2, 12)
        surface_size = size(_sphere_points(n_probe))
        volume_probe = _lattice(np.full(3, -1.0), np.full(3, 1.0), max(h_min, 0.5 * hi))
        volume_size = size(volume_probe[np.linalg.norm(volume_probe, axis=1) < 1.0])
        h_min = min(h_min, float(surface_size.min()), float(volume_size.min()))
    # refuse a field that needs too many points before building any: the sphere's area and
    # the ball's volume over each point's share at the local size (triangulated surface:
    # sqrt(3)/2 s^2 per point; body-centred lattice of side 1.08 s: 2 points per cube)
    expected = (4.0 * math.pi * np.mean(2.0 / (math.sqrt(3.0) * surface_size**2))
                + 4.0 / 3.0 * math.pi * np.mean(2.0 / (1.08 * volume_size) ** 3))
    if expected > _MAX_GRADED_POINTS:
        raise ParameterError(
            f"the size field asks for about {expected:,.0f} points, more than {_MAX_GRADED_POINTS:,} "
            f"(finest edge {h_min * radius:.3g}); raise its smallest edge length or confine the fine region")
    shell = _graded_sphere_points(size, h_min, rng)
    inner = _thinned_lattice(size, hi, h_min, rng)
    points = np.vstack([shell, inner])
    if points.shape[0] > _MAX_GRADED_POINTS:
        raise ParameterError(
            f"the size field asks for more than {_MAX_GRADED_POINTS:,} points (finest edge {h_min * radius:.3g}); "
            "raise its smallest edge length or confine the fine region")
    return _unit_ball_mesh(shell, inner, h_min, iterations, seed, center, radius, relax_size=size, finish_size=size)


def point_sizing(points, near, far, radius=0.0, grading=0.3):
    """A size field for :func:`ball`'s ``size``: edge length ``near`` within ``radius`` of
    any of ``points``, growing by ``grading`` per unit of distance beyond, ``far`` at most.

    The field is Lipschitz with constant ``grading``: neighbouring elements differ in size by
    about that fraction of their own, which keeps the graded mesh's elements well shaped
    (0.3, the default, changes the edge length by 30 % per edge length of distance).

    Parameters
    ----------
    points : array_like (m, dim)
        Where the mesh must be fine (for a ball meshed around the contacts of an obstacle:
        the surface points facing the obstacle).
    near, far : float
        Edge lengths at the points and far from them (``near <= far``).
    radius : float
        Distance from the points within which the edge length stays ``near``.
    grading : float
        Growth of the edge length per unit distance, in (0, 1].

    Returns
    -------
    callable
        ``size(x)``: ``(n, dim)`` points -> ``n`` edge lengths.

    Examples
    --------
    >>> import numpy as np, shapeopt as so
    >>> size = so.meshgen.point_sizing([[0, 0, 1]], near=0.05, far=0.3, radius=0.2)
    >>> size(np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 0.5], [0.0, 0.0, -1.0]])).round(3).tolist()
    [0.05, 0.14, 0.3]
    """
    P = np.asarray(points, dtype=float)
    if P.ndim != 2 or P.shape[0] == 0 or not np.all(np.isfinite(P)):
        raise ParameterError(f"points must be a non-empty (m, dim) array of finite coordinates, got shape {P.shape}")
    near = _positive("near", near)
    far = _positive("far", far)
    if near > far:
        raise ParameterError(f"near ({near:g}) must not exceed far ({far:g}): near is the finer edge length")
    radius = float(radius)
    if not math.isfinite(radius) or radius < 0:
        raise ParameterError(f"radius must be a finite number >= 0, got {radius!r}")
    grading = _positive("grading", grading)
    if grading > 1.0:
        raise ParameterError(f"grading must be in (0, 1] (edge length growth per unit distance), got {grading:g}")
    tree = cKDTree(P)

    def size(x):
        distance, _ = tree.query(np.asarray(x, dtype=float), k=1)
        return np.minimum(far, near + grading * np.maximum(distance - radius, 0.0))

    return size


def _ball2(radius, h, center, seed, iterations):
    unit_h = h / radius
    n = max(int(math.ceil(2.0 * math.pi / unit_h)), 3)
    t = 2.0 * math.pi * np.arange(n) / n
    rim = np.column_stack([np.cos(t), np.sin(t)])
    inner = _lattice(np.full(2, -1.0), np.full(2, 1.0), unit_h)
    inner = inner[np.linalg.norm(inner, axis=1) < 1.0 - 0.6 * unit_h]
    points = np.vstack([rim, inner])
    pinned = np.zeros(points.shape[0], dtype=bool)
    pinned[:n] = True

    def inside(x):
        return 1.0 - np.sqrt(np.einsum("ij,ij->i", x, x))

    def project(x):
        return x / np.linalg.norm(x, axis=1, keepdims=True)

    geps = 1e-3 * unit_h
    # the rim stays equally spaced: the disk is then exactly the inscribed regular n-gon
    points = _relax(points, inside, project, pinned, unit_h, iterations, geps, fixed=pinned)
    V, cells = _finish(points, inside, project, unit_h, geps, seed)
    return Mesh(center + radius * V, {2: cells})


def ball(radius=1.0, h=0.2, dim=3, center=None, seed=0, iterations=None, surface_h=None, size=None):
    """Mesh of a ball: tetrahedra in 3D, a triangulated disk in 2D, an interval in 1D.

    Parameters
    ----------
    radius : float
    h : float
        Target edge length.
    dim : {1, 2, 3}
    center : array_like of ``dim`` floats, optional
        Default the origin.
    seed : int
        Seed of the random nudges that repair slivers; same arguments, same mesh.
    iterations : int, optional
        Maximum number of relaxation steps (default 40 in 3D, 150 in 2D).
    surface_h : float, optional
        3D only: edge length on the sphere, at most ``h``; the elements grow from it to
        ``h`` over a depth of ``2 h``.  Default ``min(h, 0.18 * radius)``: a uniform
        ``h = 0.3`` ball (``surface_h=0.3``) misses 3.4% of the volume, the default 1.3%.
    size : callable, optional
        3D only: a graded mesh.  ``size(x)`` maps points ``x`` of shape ``(n, 3)`` (absolute
        coordinates, inside the ball) to ``n`` target edge lengths; the mesh has edges of
        about ``min(size(x), h, the surface_h layer)`` at ``x``, so it refines where ``size``
        asks for less and is never coarser than without it.  The field should vary slowly
        (a change of at most ~0.3 edge lengths per edge length of distance keeps the
        elements' quality); :func:`point_sizing` builds one that is fine near given points.
        Without ``size`` the mesh is the ungraded one, unchanged.

    Returns
    -------
    Mesh
        Positively oriented elements; boundary vertices lie on the sphere (circle) to
        rounding error, so radii measured from ``center`` are exact there.  Elements are
        repaired until none has a radius ratio below 0.2 (flat boundary elements are
        dropped, interior slivers re-triangulated after nudging their vertices).

    Examples
    --------
    >>> import numpy as np, shapeopt as so
    >>> m = so.meshgen.ball(1.0, h=0.3)
    >>> abs(so.Volume().total(m) / (4 / 3 * np.pi) - 1) < 0.03
    True
    >>> fine_top = so.meshgen.point_sizing([[0, 0, 1]], near=0.08, far=0.4, radius=0.2)
    >>> g = so.meshgen.ball(1.0, h=0.4, size=fine_top)
    >>> so.meshgen.quality(g).min_radius_ratio > 0.1
    True
    """
    radius = _positive("radius", radius)
    h = _positive("h", h)
    dim = _dimension(dim)
    c = _point("center", center, dim)
    if size is not None and (dim != 3 or not callable(size)):
        raise ParameterError("size grades 3D balls only and must be a callable h(x) on (n, 3) points, "
                             f"got {size!r} with dim={dim}")
    if dim == 1:
        return line(c - radius, c + radius, h=h)
    if dim == 2:
        return _ball2(radius, h, c, seed, 150 if iterations is None else int(iterations))
    surface_h = min(h, _SURFACE_H * radius) if surface_h is None else _positive("surface_h", surface_h)
    surface_h = min(surface_h, h)
    iterations = 40 if iterations is None else int(iterations)
    if size is not None:
        return _ball3_graded(radius, h, surface_h, c, seed, iterations, size)
    return _ball3(radius, h, surface_h, c, seed, iterations)


def onto_sphere(radius=1.0, center=None):
    """The projection ``x -> c + R (x - c) / |x - c|`` onto a sphere, for :func:`refine`."""
    radius = _positive("radius", radius)

    def project(points):
        c = np.zeros(points.shape[1]) if center is None else np.asarray(center, dtype=float)
        d = points - c
        return c + radius * d / np.linalg.norm(d, axis=1, keepdims=True)

    return project


def nested_balls(radius=1.0, h=0.4, levels=3, center=None, seed=0, surface_h=None):
    """A nested family of ball meshes: ``ball(radius, h, ...)`` and ``levels - 1`` uniform
    refinements of it, the new boundary vertices projected onto the sphere.

    Level ``l`` has edge length about ``h / 2^l`` and ``8^l`` times the base's tetrahedra;
    each level's elements are unions of the next one's, so a quantity computed along the
    family converges along one sequence (see ``shapeopt_hydrogel.study.convergence``).

    Examples
    --------
    >>> import numpy as np, shapeopt as so
    >>> coarse, fine = so.meshgen.nested_balls(1.0, h=0.5, levels=2)
    >>> fine.count(3) == 8 * coarse.count(3)
    True
    >>> err = [abs(so.Volume().total(m) / (4 / 3 * np.pi) - 1) for m in (coarse, fine)]
    >>> err[1] < err[0] / 3
    True
    """
    levels = int(levels)
    if levels < 1:
        raise ParameterError(f"levels must be >= 1, got {levels}")
    meshes = [ball(radius, h=h, center=center, seed=seed, surface_h=surface_h)]
    project = onto_sphere(radius, _point("center", center, 3))
    for _ in range(levels - 1):
        meshes.append(refine(meshes[-1], project=project))
    return meshes


# ---------------------------------------------------------------------------------------
# structured meshes
# ---------------------------------------------------------------------------------------
def _divisions(lower, upper, h):
    return [max(int(math.ceil((u - l) / h - 1e-9)), 1) for l, u in zip(lower, upper)]


def box(lower, upper, h):
    """Structured mesh of the box ``[lower, upper]``: edges, triangles or tetrahedra.

    The dimension is ``len(lower)``.  Each axis is split into ``ceil(length / h)`` equal
    intervals; squares are cut into 2 triangles (alternating diagonals), cubes into 6
    tetrahedra around their main diagonal (Kuhn), so the volume is exact.

    Parameters
    ----------
    lower, upper : array_like of 1 to 3 floats
    h : float
        Maximum grid spacing along each axis.

    Returns
    -------
    Mesh

    Examples
    --------
    >>> import shapeopt as so
    >>> m = so.meshgen.box([0, 0, 0], [2, 1, 1], h=0.5)
    >>> m.count(3), so.Volume().total(m)
    (96, 2.0)
    """
    lo = np.asarray(lower, dtype=float).ravel()
    hi = np.asarray(upper, dtype=float).ravel()
    if lo.size not in (1, 2, 3) or hi.shape != lo.shape:
        raise ParameterError(f"lower and upper must both have 1 to 3 coordinates, got {lower!r}, {upper!r}")
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)) and np.all(hi > lo)):
        raise ParameterError(f"upper {hi.tolist()} must exceed lower {lo.tolist()} in every coordinate")
    h = _positive("h", h)
    dim = lo.size
    n = _divisions(lo, hi, h)
    axes = [np.linspace(lo[i], hi[i], n[i] + 1) for i in range(dim)]
    V = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, dim)
    shape = [k + 1 for k in n]
    idx = np.arange(V.shape[0]).reshape(shape)
    if dim == 1:
        cells = np.column_stack([idx[:-1], idx[1:]])
    elif dim == 2:
        a, b = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel()
        c, d = idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
        i, j = np.meshgrid(np.arange(n[0]), np.arange(n[1]), indexing="ij")
        flip = ((i + j) % 2 == 1).ravel()
        t1 = np.where(flip[:, None], np.column_stack([a, b, d]), np.column_stack([a, b, c]))
        t2 = np.where(flip[:, None], np.column_stack([b, c, d]), np.column_stack([a, c, d]))
        cells = np.vstack([t1, t2])
    else:
        corner = {}
        for dx in (0, 1):
            for dy in (0, 1):
                for dz in (0, 1):
                    corner[(dx, dy, dz)] = idx[dx:n[0] + dx, dy:n[1] + dy, dz:n[2] + dz].ravel()
        tets = []
        # Kuhn: one tetrahedron per ordering of the axes, walking from (0,0,0) to (1,1,1)
        for order in ((0, 1, 2), (0, 2, 1), (1, 0, 2), (1, 2, 0), (2, 0, 1), (2, 1, 0)):
            step = [0, 0, 0]
            path = [corner[tuple(step)]]
            for axis in order:
                step[axis] = 1
                path.append(corner[tuple(step)])
            tets.append(np.column_stack(path))
        cells = np.vstack(tets)
    return Mesh(V, {dim: _orient_positive(V, cells)})


def line(start, end, n=None, h=None):
    """A straight polyline from ``start`` to ``end`` made of equal edges.

    Parameters
    ----------
    start, end : float or array_like of 1 to 3 floats
    n : int, optional
        Number of edges.
    h : float, optional
        Maximum edge length (``n = ceil(length / h)``); give ``n`` or ``h``.

    Returns
    -------
    Mesh
        Grade-1 mesh with vertices ordered from start to end and edges ``[i, i+1]``.

    Examples
    --------
    >>> import shapeopt as so
    >>> m = so.meshgen.line([0, 0], [3, 4], n=5)
    >>> m.count(1), so.Length().total(m)
    (5, 5.0)
    """
    a = np.atleast_1d(np.asarray(start, dtype=float)).ravel()
    b = np.atleast_1d(np.asarray(end, dtype=float)).ravel()
    if a.size not in (1, 2, 3) or b.shape != a.shape:
        raise ParameterError(f"start and end must both have 1 to 3 coordinates, got {start!r}, {end!r}")
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
        raise ParameterError("start and end must be finite")
    length = float(np.linalg.norm(b - a))
    if length == 0:
        raise ParameterError("start and end coincide: a line needs two distinct points")
    n = _count(n, h, length)
    t = np.linspace(0.0, 1.0, n + 1)[:, None]
    V = a + t * (b - a)
    V[-1] = b
    cells = np.column_stack([np.arange(n), np.arange(1, n + 1)])
    return Mesh(V, {1: cells})


def _count(n, h, length):
    if (n is None) == (h is None):
        raise ParameterError("give exactly one of n (number of edges) or h (edge length)")
    if n is not None:
        if int(n) != n or n < 1:
            raise ParameterError(f"n must be a positive integer, got {n!r}")
        return int(n)
    h = _positive("h", h)
    return max(int(math.ceil(length / h - 1e-9)), 1)


def circle(radius=1.0, n=None, h=None, center=None):
    """A closed polygon of ``n`` equal edges inscribed in a circle (2D, counter-clockwise).

    Parameters
    ----------
    radius : float
    n : int, optional
        Number of edges (at least 3).
    h : float, optional
        Maximum edge length instead of ``n``.
    center : array_like of 2 floats, optional

    Returns
    -------
    Mesh
        Grade-1 closed loop; vertices exactly on the circle.

    Examples
    --------
    >>> import shapeopt as so
    >>> m = so.meshgen.circle(1.0, n=6)
    >>> m.count(1), round(so.Length().total(m), 12)
    (6, 6.0)
    """
    radius = _positive("radius", radius)
    c = _point("center", center, 2)
    if n is None and h is not None:
        h = _positive("h", h)
        n = max(int(math.ceil(math.pi / math.asin(min(h / (2 * radius), 1.0)) - 1e-9)), 3)
    n = _count(n, None, 2 * math.pi * radius)
    if n < 3:
        raise ParameterError(f"a closed loop needs at least 3 edges, got n={n}")
    t = 2.0 * math.pi * np.arange(n) / n
    V = c + radius * np.column_stack([np.cos(t), np.sin(t)])
    cells = np.column_stack([np.arange(n), (np.arange(n) + 1) % n])
    return Mesh(V, {1: cells})
