"""Angular averages and planar slices of per-element quantities (paper Fig. 3D–F, H–I)."""

from dataclasses import dataclass

import numpy as np

from shapeopt.errors import MeshError, ParameterError

__all__ = [
    "element_centroids", "radial_profile", "RadialProfile", "slice_elements", "MeshSlice",
    "axis_index",
]

_AXES = {"x": 0, "y": 1, "z": 2}


def axis_index(axis):
    """Coordinate index of an axis given as ``'x'``, ``'y'``, ``'z'`` or 0, 1, 2."""
    if isinstance(axis, str) and axis.lower() in _AXES:
        return _AXES[axis.lower()]
    if isinstance(axis, (int, np.integer)) and 0 <= int(axis) <= 2:
        return int(axis)
    raise ParameterError(f"axis must be 'x', 'y', 'z' or 0, 1, 2, got {axis!r}")


def element_centroids(mesh, grade=None):
    """Centroid (mean of the vertices) of every grade-k element.

    Parameters
    ----------
    mesh : shapeopt.Mesh
    grade : int, optional
        Default: the top grade.

    Returns
    -------
    ndarray (n, dim)
    """
    grade = mesh.max_grade if grade is None else int(grade)
    return mesh.vertices[mesh.cells(grade)].mean(axis=1)


@dataclass(frozen=True)
class RadialProfile:
    """An angular average: binned statistics of a quantity against distance from a centre.

    Attributes
    ----------
    radius : ndarray (bins,)
        Bin centres (normalized by ``max_radius`` if the profile was normalized).
    mean, std : ndarray (bins,)
        (Weighted) mean and standard deviation in each bin; NaN in empty bins.
    count : ndarray (bins,)
        Number of samples in each bin.
    edges : ndarray (bins + 1,)
        Bin edges, in the same units as ``radius``.
    max_radius : float
        The largest sample distance from the centre (the normalization).
    center : ndarray (dim,)
    """

    radius: np.ndarray
    mean: np.ndarray
    std: np.ndarray
    count: np.ndarray
    edges: np.ndarray
    max_radius: float
    center: np.ndarray

    def as_table(self):
        """Columns ``radius, mean, std, count`` as one ``(bins, 4)`` array (e.g. for a CSV)."""
        return np.column_stack([self.radius, self.mean, self.std, self.count])


def radial_profile(values, positions, center=None, bins=20, normalize=True, weights=None, merge_empty=False):
    """Average a quantity over angles: its mean and spread against distance from a centre.

    This is the paper's angular average of ``tr CG`` and ``det CG`` (Fig. 3H–I): samples (e.g.
    per-element values at the element centroids) are binned by their distance from the
    centre, and each bin gives a (weighted) mean and standard deviation.

    Parameters
    ----------
    values : array_like (n,)
        One value per sample (element).
    positions : array_like (n, dim)
        Sample positions, e.g. :func:`element_centroids`.
    center : array_like (dim,), optional
        Default: the (weighted) mean of ``positions``.
    bins : int or array_like
        Number of equal-width bins from 0 to the maximum radius, or explicit bin edges (in
        normalized units if ``normalize``).
    normalize : bool
        Measure distances in units of the largest sample distance, so radius runs in [0, 1]
        (as in the paper's figures).
    weights : array_like (n,), optional
        Per-sample weights, e.g. element volumes (``mesh.measures()``), so the average is a
        volume average rather than an element average.
    merge_empty : bool
        Merge every bin without samples into the next one outwards (trailing empty bins into
        the last one with samples), so that every bin has a mean and the innermost starts at
        the centre.  On a coarse mesh no element centroid lies near the centre: with 20
        equal bins the first few would otherwise be empty and the profile would start away
        from the centre.

    Returns
    -------
    RadialProfile

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> x = rng.normal(size=(2000, 3))
    >>> prof = radial_profile(np.linalg.norm(x, axis=1), x, center=[0, 0, 0], bins=5, normalize=False)
    >>> bool(np.all(np.abs(prof.mean - prof.radius) < prof.edges[1] - prof.edges[0]))
    True
    """
    v = np.asarray(values, dtype=float).ravel()
    X = np.asarray(positions, dtype=float)
    if X.ndim == 1:
        X = X[:, None]
    if X.shape[0] != v.shape[0]:
        raise ParameterError(f"values ({v.shape[0]}) and positions ({X.shape[0]}) must have the same length")
    if v.size == 0:
        raise ParameterError("radial_profile needs at least one sample")
    w = np.ones_like(v) if weights is None else np.asarray(weights, dtype=float).ravel()
    if w.shape != v.shape:
        raise ParameterError(f"weights must have one entry per value ({v.size}), got {w.size}")
    if np.any(w < 0) or not np.all(np.isfinite(w)):
        raise ParameterError("weights must be finite and non-negative")
    c = (w @ X) / w.sum() if center is None else np.asarray(center, dtype=float).ravel()
    if c.shape != (X.shape[1],):
        raise ParameterError(f"center must have {X.shape[1]} coordinates, got {center!r}")
    r = np.linalg.norm(X - c, axis=1)
    r_max = float(r.max())
    if normalize:
        r = r / r_max if r_max > 0 else r
    top = 1.0 if normalize else r_max
    if np.ndim(bins) == 0:
        n_bins = int(bins)
        if n_bins < 1:
            raise ParameterError(f"bins must be a positive integer or an array of edges, got {bins!r}")
        edges = np.linspace(0.0, top if top > 0 else 1.0, n_bins + 1)
    else:
        edges = np.asarray(bins, dtype=float)
        if edges.ndim != 1 or edges.size < 2 or np.any(np.diff(edges) <= 0):
            raise ParameterError("bin edges must be an increasing 1D array of at least 2 values")
    n_bins = edges.size - 1
    # right-closed last bin so that the outermost sample (r = max) is counted
    idx = np.clip(np.searchsorted(edges, r, side="right") - 1, 0, n_bins - 1)
    inside = (r >= edges[0]) & (r <= edges[-1])
    if merge_empty and np.any(inside):
        filled = np.bincount(idx[inside], minlength=n_bins) > 0
        # an edge stays where the bin below it has samples since the last edge kept
        kept = [0] + [i + 1 for i in range(n_bins - 1) if filled[i]]
        last = int(np.flatnonzero(filled)[-1])
        kept = [k for k in kept if k <= last] + [n_bins]
        edges = edges[kept]
        n_bins = edges.size - 1
        idx = np.clip(np.searchsorted(edges, r, side="right") - 1, 0, n_bins - 1)
    idx, v_in, w_in = idx[inside], v[inside], w[inside]
    count = np.bincount(idx, minlength=n_bins)
    w_sum = np.bincount(idx, weights=w_in, minlength=n_bins)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.bincount(idx, weights=w_in * v_in, minlength=n_bins) / w_sum
        dev = v_in - mean[idx]
        std = np.sqrt(np.bincount(idx, weights=w_in * dev * dev, minlength=n_bins) / w_sum)
    empty = w_sum <= 0
    mean[empty] = np.nan
    std[empty] = np.nan
    return RadialProfile(
        radius=0.5 * (edges[1:] + edges[:-1]), mean=mean, std=std, count=count,
        edges=edges, max_radius=r_max, center=c,
    )


@dataclass(frozen=True)
class MeshSlice:
    """The cross-section of a tetrahedral mesh by a coordinate plane, as triangles.

    Each tetrahedron cut by the plane contributes its intersection polygon (a triangle or a
    quadrilateral, split into two triangles), coloured by the tetrahedron's value.

    Attributes
    ----------
    points : ndarray (m, 3, 3)
        The slice triangles' corners in 3D (they lie on the plane).
    coords : ndarray (m, 3, 2)
        The same corners in the plane's coordinates (the two other axes, in increasing
        order: x-y for a z slice, x-z for a y slice, y-z for an x slice).
    values : ndarray (m, ...)
        The value of the element each triangle comes from.
    element_ids : ndarray (m,)
        Which tetrahedron each triangle comes from.
    axis : int
        The plane's normal axis.
    offset : float
        The plane is ``x[axis] == offset``.
    """

    points: np.ndarray
    coords: np.ndarray
    values: np.ndarray
    element_ids: np.ndarray
    axis: int
    offset: float

    @property
    def plane_axes(self):
        """The two coordinate indices spanning the plane."""
        return tuple(i for i in range(3) if i != self.axis)

    @property
    def areas(self):
        """Area of every slice triangle."""
        a = self.coords[:, 1] - self.coords[:, 0]
        b = self.coords[:, 2] - self.coords[:, 0]
        return 0.5 * np.abs(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0])

    @property
    def area(self):
        """Total area of the cross-section."""
        return float(self.areas.sum())


def _crossings(X, s, pairs):
    """Points where the segments X[:, a] -> X[:, b] cross the zero level of s."""
    n = np.arange(X.shape[0])[:, None]
    a, b = pairs[..., 0], pairs[..., 1]
    sa, sb = s[n, a], s[n, b]
    t = sa / (sa - sb)
    return X[n, a] + t[..., None] * (X[n, b] - X[n, a])


def slice_elements(mesh, values, axis="z", offset=0.0):
    """Intersect a tetrahedral mesh with the plane ``x[axis] == offset``.

    A vectorized version of Morpho's ``meshslice``: every tetrahedron with vertices on both
    sides of the plane is cut along its edges; one vertex apart from the other three gives a
    triangle, two and two give a quadrilateral (returned as two triangles).  Vertices exactly
    on the plane count as being on its positive side, so each point of the plane is covered
    once.

    Parameters
    ----------
    mesh : shapeopt.Mesh
        A tetrahedral mesh in 3D.
    values : array_like (n_tets, ...)
        One value (or vector/tensor) per tetrahedron, e.g. ``invariants(CG).I1``.
    axis : {'z', 'x', 'y'} or int
        The plane's normal.
    offset : float
        The plane's position along ``axis``.

    Returns
    -------
    MeshSlice

    Examples
    --------
    >>> import numpy as np, shapeopt as so
    >>> m = so.meshgen.ball(1.0, h=0.4)
    >>> s = slice_elements(m, np.ones(m.count(3)), axis="z", offset=0.0)
    >>> abs(s.area / np.pi - 1) < 0.05
    True
    """
    if mesh.dim != 3 or mesh.max_grade != 3:
        raise MeshError(f"slice_elements needs a tetrahedral mesh in 3D, got {mesh!r}")
    k = axis_index(axis)
    tets = mesh.cells(3)
    vals = np.asarray(values)
    if vals.shape[:1] != (tets.shape[0],):
        raise ParameterError(f"values must have one entry per tetrahedron ({tets.shape[0]}), got shape {vals.shape}")
    offset = float(offset)
    X = mesh.vertices[tets]
    s = X[:, :, k] - offset
    positive = s >= 0
    n_pos = positive.sum(axis=1)
    cut = (n_pos > 0) & (n_pos < 4)

    tris, ids = [], []
    # one vertex alone on its side (1 or 3 positive): a triangle from its three edges
    lone = np.flatnonzero(cut & (n_pos != 2))
    if lone.size:
        P = positive[lone]
        # the lone vertex is the positive one if n_pos == 1, the negative one if n_pos == 3
        lone_vertex = np.where(n_pos[lone] == 1, np.argmax(P, axis=1), np.argmin(P, axis=1))
        others = np.array([[1, 2, 3], [0, 2, 3], [0, 1, 3], [0, 1, 2]])[lone_vertex]
        pairs = np.stack([np.repeat(lone_vertex[:, None], 3, axis=1), others], axis=-1)
        tris.append(_crossings(X[lone], s[lone], pairs))
        ids.append(lone)
    # two and two: a quadrilateral a-c, a-d, b-d, b-c (a cycle around the cut), two triangles
    quad = np.flatnonzero(cut & (n_pos == 2))
    if quad.size:
        order = np.argsort(~positive[quad], axis=1, kind="stable")  # positives first
        a, b, c, d = order.T
        pairs = np.stack([np.c_[a, c], np.c_[a, d], np.c_[b, d], np.c_[b, c]], axis=1)
        Q = _crossings(X[quad], s[quad], pairs)
        tris.append(Q[:, [0, 1, 2]])
        tris.append(Q[:, [0, 2, 3]])
        ids.extend([quad, quad])
    if tris:
        points = np.concatenate(tris)
        element_ids = np.concatenate(ids)
    else:
        points = np.zeros((0, 3, 3))
        element_ids = np.zeros(0, dtype=np.int64)
    points[..., k] = offset  # exact, not offset + rounding
    plane = [i for i in range(3) if i != k]
    return MeshSlice(
        points=points, coords=points[..., plane], values=vals[element_ids],
        element_ids=element_ids, axis=k, offset=offset,
    )
