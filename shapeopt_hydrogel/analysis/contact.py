"""Contact forces, contact pressure and the Hertz fit (paper §3, Fig. 4).

The paper obtains "the swelling force at each mesh vertex by taking the gradient of the free
energy with respect to the vertex positions".  Here the force on a vertex is ``-dE/dx``: at
a confined equilibrium it vanishes on free boundary vertices and, at vertices held by a bead,
it is the push of the gel on the bead.  Dividing its magnitude by the boundary area that the
vertex represents gives a pressure, which, binned by the arc length ``d`` from the contact
centre on the bead surface and averaged over beads, is compared with the Hertz profile
``p = a sqrt(1 - (d/d0)^2)``.
"""

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from shapeopt.errors import MeshError, ParameterError

__all__ = [
    "bead_torque_fraction", "boundary_facets", "vertex_areas", "vertex_normals", "contact_forces", "contact_pressure",
    "ContactPressure", "contact_profile", "ContactProfile", "hertz_pressure", "fit_hertz",
    "HertzFit", "gel_centroid", "held_reaction", "touching_parts",
]


def _surface_is_whole_mesh(mesh):
    return mesh.max_grade == mesh.dim - 1


def boundary_facets(mesh):
    """Boundary facets of a mesh as vertex-id rows, oriented with outward normals.

    For a full-dimensional mesh (tetrahedra in 3D, triangles in 2D) these are the faces of
    the top grade that belong to exactly one element, each oriented so that its normal
    (``cross(b - a, c - a)`` for a triangle; the edge direction rotated clockwise for an
    edge) points out of the mesh.  For a surface mesh (triangles in 3D, edges in 2D) the
    top-grade elements themselves are returned as stored.  (The oriented faces of a volume
    mesh come from :meth:`shapeopt.Mesh.oriented_boundary`, cached with the topology.)

    Returns
    -------
    ndarray (n_facets, dim)
    """
    if mesh.dim not in (2, 3):
        raise MeshError(f"boundary facets need a mesh in 2D or 3D, got {mesh.dim}D")
    if _surface_is_whole_mesh(mesh):
        return mesh.cells(mesh.max_grade)
    if mesh.max_grade != mesh.dim:
        raise MeshError(f"boundary facets need a volume or surface mesh, got {mesh!r}")
    return mesh.oriented_boundary()


def _facet_normals(V, facets):
    """Unnormalized facet normals: |n| = area (3D triangles) or length (2D edges)."""
    X = V[facets]
    if facets.shape[1] == 3:
        return 0.5 * np.cross(X[:, 1] - X[:, 0], X[:, 2] - X[:, 0])
    t = X[:, 1] - X[:, 0]
    return np.c_[t[:, 1], -t[:, 0]]


def _scatter(facets, per_facet, nv):
    """Sum per-facet quantities (n, ...) to each of the facet's vertices."""
    k = facets.shape[1]
    flat = per_facet.reshape(per_facet.shape[0], -1)
    out = np.zeros((nv, flat.shape[1]))
    for j in range(flat.shape[1]):  # loop over components only
        out[:, j] = np.bincount(facets.ravel(), weights=np.repeat(flat[:, j], k), minlength=nv)
    return out.reshape((nv,) + per_facet.shape[1:])


def vertex_areas(mesh):
    """Boundary area represented by each vertex (zero for interior vertices).

    Each boundary triangle gives a third of its area to each of its vertices (in 2D each
    boundary edge gives half its length to each end), so the areas sum to the boundary's
    area (length).

    Parameters
    ----------
    mesh : shapeopt.Mesh
        A tetrahedral (triangle) mesh, or a surface (curve) mesh.

    Returns
    -------
    ndarray (nv,)
    """
    facets = boundary_facets(mesh)
    size = np.linalg.norm(_facet_normals(mesh.vertices, facets), axis=1)
    return _scatter(facets, size / facets.shape[1], mesh.nv)


def vertex_normals(mesh):
    """Outward unit normals at boundary vertices (area-weighted facet normals; zero inside)."""
    facets = boundary_facets(mesh)
    n = _scatter(facets, _facet_normals(mesh.vertices, facets), mesh.nv)
    length = np.linalg.norm(n, axis=1, keepdims=True)
    return np.divide(n, length, out=np.zeros_like(n), where=length > 0)


def total_gradient(energies, mesh):
    """``sum prefactor * functional.gradient(mesh)`` over ``energies``, ``(functional,
    prefactor)`` pairs (or functionals): the gradient of the whole problem's energy."""
    grad = np.zeros_like(mesh.vertices)
    for item in energies:
        functional, prefactor = item if isinstance(item, tuple) else (item, 1.0)
        grad += prefactor * np.asarray(functional.gradient(mesh), dtype=float)
    return grad


def held_reaction(gradient, jacobian, contacts):
    """The force that equality rows besides the obstacles exert at an equilibrium (a held
    rotation, :class:`shapeopt.constraints.MeanRotation`): ``J^T lambda`` with the
    multipliers ``lambda`` fitted by least squares to the whole energy's ``gradient`` on the
    vertices that touch nothing (``~contacts``), where that gradient is theirs alone.

    Parameters
    ----------
    gradient : array_like (nv, dim)
    jacobian : sparse or array (m, nv * dim)
        The rows' Jacobian over the vertex coordinates (vertex-major).
    contacts : array_like of bool (nv,)

    Returns
    -------
    (reaction (nv, dim), multipliers (m,))
        Subtract ``reaction`` from ``gradient`` to get what the obstacles balance.
    """
    grad = np.asarray(gradient, dtype=float)
    J = jacobian.toarray() if hasattr(jacobian, "toarray") else np.asarray(jacobian, dtype=float)
    free = np.repeat(~np.asarray(contacts, dtype=bool), grad.shape[1])
    multipliers = np.linalg.lstsq(J[:, free].T, grad.ravel()[free], rcond=None)[0]
    return (J.T @ multipliers).reshape(grad.shape), multipliers


def _contact_length(mesh, obstacle, tolerance):
    """How near a vertex must come to ``obstacle`` to touch it: ``tolerance`` times its scale
    (a bead's radius), or times the gel's bounding-box diagonal for an unbounded obstacle."""
    scale = obstacle.scale
    if scale is None:
        lo, hi = mesh.bounding_box()
        scale = float(np.linalg.norm(hi - lo)) or 1.0
    return tolerance * float(scale)


def _touching_facets(mesh, obstacle, reach, on_surface=False):
    """``(facets, parts)``: the boundary facets (vertex-id rows) whose least signed distance
    to a part of ``obstacle`` is at most ``reach`` (with ``on_surface``: within ``reach`` of
    zero, not dipping deeper, as faces held on the whole surface touch): a contact held on
    the whole surface sits on a face or an edge as often as on a vertex."""
    facets = boundary_facets(mesh)
    X = mesh.vertices[facets]
    centroids = X.mean(axis=1)
    size = np.linalg.norm(X - centroids[:, None], axis=2).max(axis=1)
    index, part = obstacle.near(centroids, reach + size)
    if index.size == 0:
        return facets[:0], part
    distance = obstacle.proximity(X[index], part).distance
    touching = (distance <= reach) & ((distance >= -reach) if on_surface else True)
    return facets[index[touching]], part[touching]


def untouched_obstacles(mesh, obstacles, tolerance=1e-7):
    """Labels of the obstacles (each bead of a packing on its own) that no boundary facet of
    ``mesh`` (face, or a vertex of one) comes within ``tolerance`` of (relative to the
    obstacle's scale, or to the gel's size for an unbounded one): a scene's obstacle that
    never meets the gel confines nothing."""
    labels = []
    for obstacle in obstacles:
        _, part = _touching_facets(mesh, obstacle, _contact_length(mesh, obstacle, tolerance))
        touched = np.zeros(obstacle.n_parts, dtype=bool)
        touched[part] = True
        for p in np.flatnonzero(~touched):
            labels.append(obstacle.part_label(int(p)) or repr(obstacle))
    return labels


def contact_vertices(mesh, obstacles, tolerance=1e-7):
    """Boolean mask of the vertices that touch an obstacle: signed distance at most
    ``tolerance`` times its scale (an optimizer leaves its contacts on their bound to ``ctol``,
    1e-10 by default; see :func:`untouched_obstacles`), and the vertices of the boundary faces
    that touch it without dipping in (a contact held on the whole surface pushes on the
    vertices of its face; a face held at its vertices dips by its chord error instead)."""
    touching = np.zeros(mesh.nv, dtype=bool)
    for obstacle in obstacles:
        touching |= touching_parts(mesh, obstacle, tolerance).any(axis=1)
    return touching


def touching_parts(mesh, obstacle, tolerance=1e-7):
    """Boolean ``(nv, n_parts)``: which vertices touch which part of ``obstacle`` (each bead
    of a packing on its own), by the rule of :func:`contact_vertices`."""
    reach = _contact_length(mesh, obstacle, tolerance)
    out = np.zeros((mesh.nv, obstacle.n_parts), dtype=bool)
    index, part = obstacle.near(mesh.vertices, reach)
    if index.size:
        keep = obstacle.point_proximity(mesh.vertices[index], part).distance <= reach
        out[index[keep], part[keep]] = True
    if mesh.max_grade == mesh.dim:
        facets, parts = _touching_facets(mesh, obstacle, reach, on_surface=True)
        out[facets.ravel(), np.repeat(parts, facets.shape[1])] = True
    return out


def obstacle_normals(mesh, obstacles):
    """Unit normal of the obstacle nearest each vertex (the one it touches, for a contact
    vertex), pointing out of the obstacle, ``(nv, dim)``."""
    near = [o.point_proximity(mesh.vertices) for o in obstacles]
    nearest = np.argmin(np.stack([p.distance for p in near]), axis=0)
    return np.stack([p.normal for p in near])[nearest, np.arange(mesh.nv)]


def tangential_fraction(forces, normals):
    """The share of ``forces`` along the surfaces ``normals`` do not span: the sum of the
    tangential magnitudes over the sum of the magnitudes (0: every force along its normal,
    as at a frictionless contact)."""
    magnitude = np.linalg.norm(forces, axis=1)
    total = float(magnitude.sum())
    if total == 0:
        return 0.0
    normal = np.einsum("nd,nd->n", forces, normals)
    return float(np.sqrt(np.maximum(magnitude**2 - normal**2, 0.0)).sum()) / total


def bead_torque_fraction(points, forces, centers):
    """How far ``forces`` at ``points`` are from frictionless pushes on spheres centred at
    ``centers``: each point's force is given to its nearest centre, and the result is the
    sum over spheres of ``|sum (x - c) x f|`` over the sum of ``|x - c| |f|`` (0: no torque
    about any centre).

    A frictionless push on a sphere acts along the normal at its contact point, through
    the centre, so it has no torque about it.  This holds for the vertex forces of a surface
    held outside the sphere too (:class:`shapeopt.constraints.SurfaceContact`), where
    :func:`tangential_fraction` does not: a face's push at a point of its interior is shared
    among its vertices by the point's barycentric weights, each share along the normal at
    the contact point, not at the vertex, yet the shares' torque about the centre is the
    push's, zero.  Points that touch two spheres at once make it nonzero."""
    points, forces = np.asarray(points, dtype=float), np.asarray(forces, dtype=float)
    centers = np.asarray(centers, dtype=float).reshape(-1, points.shape[1])
    pushing = np.linalg.norm(forces, axis=1) > 0
    if not pushing.any() or centers.shape[0] == 0:
        return 0.0
    from scipy.spatial import cKDTree

    x, f = points[pushing], forces[pushing]
    _, nearest = cKDTree(centers).query(x)
    arm = x - centers[nearest]
    moment = np.cross(arm, f).reshape(len(x), -1)  # (n, 3) in 3D, (n, 1) in 2D
    torque = np.zeros((centers.shape[0], moment.shape[1]))
    np.add.at(torque, nearest, moment)
    total = float((np.linalg.norm(arm, axis=1) * np.linalg.norm(f, axis=1)).sum())
    return float(np.linalg.norm(torque, axis=1).sum()) / total if total > 0 else 0.0


def contact_forces(functional_or_gradient, mesh, boundary_only=True, contacts=None):
    """Per-vertex contact forces: minus the gradient of the energy.

    Parameters
    ----------
    functional_or_gradient : object with ``gradient(mesh)``, a list of ``(functional,
    prefactor)``, or array_like (nv, dim)
        The energy whose gradient the obstacles balance: at an equilibrium, the *whole*
        problem's (gel, network shear, tension, gravity...: pass the list, or its
        :func:`total_gradient`).  A single functional gives its own part only.
    mesh : shapeopt.Mesh
        The (confined) equilibrium.
    boundary_only : bool
        Zero the force at interior vertices (which balance at equilibrium anyway), as the
        paper plots the force on the boundary.
    contacts : array_like of bool (nv,), optional
        The vertices that touch something (:func:`contact_vertices`): the force is zero
        elsewhere, where the whole energy's gradient vanishes at equilibrium anyway.

    Returns
    -------
    ndarray (nv, dim)
        ``-dE/dx`` at each vertex: the force that the gel exerts outward on whatever holds
        the vertex (a bead, a wall).
    """
    if isinstance(functional_or_gradient, list):
        grad = total_gradient(functional_or_gradient, mesh)
    elif hasattr(functional_or_gradient, "gradient"):
        grad = functional_or_gradient.gradient(mesh)
    else:
        grad = functional_or_gradient
    grad = np.asarray(grad, dtype=float)
    if grad.shape != mesh.vertices.shape:
        raise ParameterError(f"the gradient must have the shape of the vertices {mesh.vertices.shape}, got {grad.shape}")
    forces = -grad
    if boundary_only and not _surface_is_whole_mesh(mesh):
        interior = np.ones(mesh.nv, dtype=bool)
        interior[np.unique(boundary_facets(mesh))] = False
        forces[interior] = 0.0
    if contacts is not None:
        forces[~np.asarray(contacts, dtype=bool)] = 0.0
    return forces


class ContactPressure(NamedTuple):
    """Pressure at each vertex (zero where the vertex has no boundary area).

    Attributes
    ----------
    magnitude : ndarray (nv,)
        ``|force| / vertex area``.
    normal : ndarray (nv,)
        ``(force . n) / vertex area`` with ``n`` the outward unit vertex normal: positive
        where the gel pushes outward on an obstacle.
    """

    magnitude: np.ndarray
    normal: np.ndarray


def contact_pressure(forces, mesh):
    """Contact pressure = force / boundary vertex area.

    Parameters
    ----------
    forces : array_like (nv, dim)
        E.g. :func:`contact_forces`.
    mesh : shapeopt.Mesh

    Returns
    -------
    ContactPressure
        ``magnitude = |f| / A`` and ``normal = (f . n) / A`` (``n`` the outward unit vertex
        normal, so the normal pressure is positive where the gel pushes outward on an
        obstacle); both zero at vertices with no boundary area.
    """
    F = np.asarray(forces, dtype=float)
    if F.shape != mesh.vertices.shape:
        raise ParameterError(f"forces must have the shape of the vertices {mesh.vertices.shape}, got {F.shape}")
    area = vertex_areas(mesh)
    has_area = area > 0
    magnitude = np.divide(np.linalg.norm(F, axis=1), area, out=np.zeros(mesh.nv), where=has_area)
    normal_force = np.einsum("nd,nd->n", F, vertex_normals(mesh))
    normal = np.divide(normal_force, area, out=np.zeros(mesh.nv), where=has_area)
    return ContactPressure(magnitude, normal)


def gel_centroid(mesh):
    """Centroid of a mesh's top-grade elements, weighted by their measures."""
    X = mesh.vertices[mesh.cells(mesh.max_grade)].mean(axis=1)
    w = mesh.measures()
    return (w @ X) / w.sum()


@dataclass(frozen=True)
class ContactProfile:
    """Contact pressure against normalized arc length ``d / R_b``, averaged over beads.

    Attributes
    ----------
    d : ndarray (bins,)
        Bin centres of ``d / R_b``.
    mean, std : ndarray (bins,)
        Mean and spread of the pressure in each bin (NaN in empty bins).
    count : ndarray (bins,)
    edges : ndarray (bins + 1,)
    samples_d, samples_p : ndarray (m,)
        Every contributing (vertex, bead) pair within the binned range: its ``d / R_b`` and
        pressure.
    samples_vertex, samples_bead : ndarray (m,)
        Which vertex and which bead each sample comes from.
    """

    d: np.ndarray
    mean: np.ndarray
    std: np.ndarray
    count: np.ndarray
    edges: np.ndarray
    samples_d: np.ndarray
    samples_p: np.ndarray
    samples_vertex: np.ndarray
    samples_bead: np.ndarray

    def as_table(self):
        """Columns ``d/R_b, mean, std, count`` as one ``(bins, 4)`` array."""
        return np.column_stack([self.d, self.mean, self.std, self.count])


def contact_profile(mesh, pressure, bead_centers, bead_radius, bins=20, shell_tolerance=None,
                    max_arc=None, center=None):
    """The pressure profile of the gel–bead contacts against arc length from their centres.

    For bead ``i`` with centre ``c_i`` the contact centre is the point of its surface facing
    the gel: along the unit axis ``e_i`` from ``c_i`` towards the gel centroid.  A boundary
    vertex ``x`` within ``shell_tolerance`` of the bead surface (``| |x - c_i| - R_b | <= tol``)
    is at arc length ``d = R_b * angle(x - c_i, e_i)`` from the contact centre.  The pressures
    of all such (vertex, bead) pairs are binned by ``d / R_b`` and averaged, which averages
    over beads; a vertex near two overlapping beads counts for both.

    Parameters
    ----------
    mesh : shapeopt.Mesh
        The confined equilibrium.
    pressure : array_like (nv,)
        Pressure per vertex, e.g. ``contact_pressure(forces, mesh).magnitude``.
    bead_centers : array_like (n_beads, dim)
    bead_radius : float or array_like (n_beads,)
    bins : int or array_like
        Number of bins on ``[0, max_arc]`` or explicit edges of ``d / R_b``.
    shell_tolerance : float, optional
        Distance from a bead's surface within which boundary vertices count (default
        ``0.05 * R_b``).
    max_arc : float, optional
        Largest ``d / R_b`` binned (default: the largest found).
    center : array_like (dim,), optional
        The gel centre that defines the contact axes (default: :func:`gel_centroid`).

    Returns
    -------
    ContactProfile
    """
    from scipy.spatial import cKDTree

    p = np.asarray(pressure, dtype=float).ravel()
    if p.shape != (mesh.nv,):
        raise ParameterError(f"pressure must have one value per vertex ({mesh.nv}), got {p.size}")
    C = np.atleast_2d(np.asarray(bead_centers, dtype=float))
    if C.shape[1] != mesh.dim:
        raise ParameterError(f"bead centres must have {mesh.dim} coordinates, got shape {C.shape}")
    R = np.broadcast_to(np.asarray(bead_radius, dtype=float), (C.shape[0],))
    if np.any(~(R > 0)):
        raise ParameterError(f"bead radii must be positive, got {bead_radius!r}")
    tol = 0.05 * R if shell_tolerance is None else np.broadcast_to(float(shell_tolerance), R.shape)
    g = gel_centroid(mesh) if center is None else np.asarray(center, dtype=float).ravel()

    boundary = np.unique(boundary_facets(mesh))
    Xb = mesh.vertices[boundary]
    tree = cKDTree(Xb)
    near = tree.query_ball_point(C, R + tol)  # one KD-tree query for all beads
    counts = np.fromiter((len(n) for n in near), dtype=np.int64, count=len(near))
    bead = np.repeat(np.arange(C.shape[0]), counts)
    local = np.fromiter((j for n in near for j in n), dtype=np.int64, count=int(counts.sum()))
    rel = Xb[local] - C[bead]
    dist = np.linalg.norm(rel, axis=1)
    keep = np.abs(dist - R[bead]) <= tol[bead]
    bead, local, rel, dist = bead[keep], local[keep], rel[keep], dist[keep]

    axes = g - C
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    cos = np.einsum("nd,nd->n", rel, axes[bead]) / dist
    angle = np.arccos(np.clip(cos, -1.0, 1.0))  # = d / R_b
    vertex = boundary[local]
    values = p[vertex]

    if np.ndim(bins) == 0:
        top = float(angle.max()) if max_arc is None and angle.size else (np.pi if max_arc is None else float(max_arc))
        edges = np.linspace(0.0, top if top > 0 else 1.0, int(bins) + 1)
    else:
        edges = np.asarray(bins, dtype=float)
    n_bins = edges.size - 1
    inside = (angle >= edges[0]) & (angle <= edges[-1])
    angle, values, vertex, bead = angle[inside], values[inside], vertex[inside], bead[inside]
    idx = np.clip(np.searchsorted(edges, angle, side="right") - 1, 0, n_bins - 1)
    v_in = values
    count = np.bincount(idx, minlength=n_bins)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.bincount(idx, weights=v_in, minlength=n_bins) / count
        std = np.sqrt(np.bincount(idx, weights=(v_in - mean[idx]) ** 2, minlength=n_bins) / count)
    return ContactProfile(
        d=0.5 * (edges[1:] + edges[:-1]), mean=mean, std=std, count=count, edges=edges,
        samples_d=angle, samples_p=values, samples_vertex=vertex, samples_bead=bead,
    )


def hertz_pressure(d, a, d0):
    """The Hertz contact pressure ``a sqrt(1 - (d/d0)^2)`` for ``|d| < d0``, zero beyond."""
    d = np.asarray(d, dtype=float)
    return a * np.sqrt(np.clip(1.0 - (d / d0) ** 2, 0.0, None))


@dataclass(frozen=True)
class HertzFit:
    """Least-squares fit of ``p = a sqrt(1 - (d/d0)^2)``.

    Attributes
    ----------
    a : float
        Peak pressure (at the contact centre).
    d0 : float
        Contact radius (in the units of ``d``; ``d / R_b`` units for a :class:`ContactProfile`).
    r_squared : float
        Coefficient of determination of the fit on the fitted points.
    covariance : ndarray (2, 2)
        Covariance of ``(a, d0)`` from ``scipy.optimize.curve_fit``.
    n_points : int
    """

    a: float
    d0: float
    r_squared: float
    covariance: np.ndarray
    n_points: int

    def __call__(self, d):
        """The fitted profile at ``d``."""
        return hertz_pressure(d, self.a, self.d0)

    def label(self):
        """A short legend text with the parameters and R^2."""
        return f"Hertz fit: a = {self.a:.3g}, $d_0$ = {self.d0:.3g}, $R^2$ = {self.r_squared:.3f}"


def fit_hertz(d, p, d_max=None):
    """Fit the Hertz profile ``p = a sqrt(1 - (d/d0)^2)`` (zero for ``d > d0``) to data.

    Parameters
    ----------
    d : array_like (n,)
        Distances from the contact centre (e.g. ``ContactProfile.d``).
    p : array_like (n,)
        Pressures; NaN entries (empty bins) are ignored.
    d_max : float, optional
        Fit only points with ``d <= d_max`` (the paper fits near the contact centre).

    Returns
    -------
    HertzFit

    Examples
    --------
    >>> import numpy as np
    >>> d = np.linspace(0, 0.5, 30)
    >>> fit = fit_hertz(d, hertz_pressure(d, 2.0, 0.4))
    >>> round(fit.a, 6), round(fit.d0, 6), fit.r_squared > 0.999
    (2.0, 0.4, True)
    """
    from scipy.optimize import curve_fit

    d = np.asarray(d, dtype=float).ravel()
    p = np.asarray(p, dtype=float).ravel()
    if d.shape != p.shape:
        raise ParameterError(f"d and p must have the same length, got {d.size} and {p.size}")
    ok = np.isfinite(d) & np.isfinite(p)
    if d_max is not None:
        ok &= d <= float(d_max)
    d, p = d[ok], p[ok]
    if d.size < 3:
        raise ParameterError(f"a Hertz fit needs at least 3 finite points, got {d.size}")
    p_peak = float(np.max(p))
    if not p_peak > 0:
        raise ParameterError("a Hertz fit needs some positive pressure")
    # initial contact radius: where the pressure falls below a tenth of its peak
    significant = d[p >= 0.1 * p_peak]
    d0_guess = float(significant.max()) if significant.size else float(d.max())
    d0_guess = max(d0_guess, 1e-6 * max(float(np.max(np.abs(d))), 1.0))
    span = max(float(np.max(np.abs(d))), d0_guess)
    params, cov = curve_fit(
        hertz_pressure, d, p, p0=[p_peak, d0_guess],
        bounds=([0.0, 1e-9 * span], [np.inf, 100.0 * span]), method="trf",
    )
    a, d0 = (float(x) for x in params)
    residual = p - hertz_pressure(d, a, d0)
    total = np.sum((p - p.mean()) ** 2)
    r2 = float(1.0 - np.sum(residual**2) / total) if total > 0 else float("nan")
    return HertzFit(a=a, d0=d0, r_squared=r2, covariance=np.asarray(cov), n_points=int(d.size))
