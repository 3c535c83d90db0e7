"""Simulated camera images of a gel (paper Fig. 1C).

The experiment photographs the gel through a transparent bead packing, so what is seen is a
projection: the amount of gel along each line of sight.  The paper computes simulated images
"by rasterizing the configurations in 3D and summing them along a viewing axis".  Here the
tetrahedra are rasterized onto a grid of cubic voxels (a voxel is gel if its centre lies in
some tetrahedron) and the occupied voxels are counted along the viewing axis.
"""

from dataclasses import dataclass

import numpy as np

from shapeopt.errors import MeshError, ParameterError

from .profiles import axis_index

__all__ = ["voxelize", "VoxelGrid", "projection_image", "ProjectionImage", "bead_disks"]

# voxels filled per vectorized batch: bounds the memory used
_BATCH = 2_000_000
# barycentric tolerance: a voxel centre on a shared face is inside (occupancy is an OR, so
# counting it for both neighbours does no harm)
_EPS = 1e-12


@dataclass(frozen=True)
class VoxelGrid:
    """Occupancy of a regular grid of cubic voxels.

    Attributes
    ----------
    occupancy : ndarray of bool (nx, ny, nz)
        True where the voxel's centre is inside the mesh.
    origin : ndarray (3,)
        The grid's lower corner; voxel ``(i, j, k)`` has centre
        ``origin + (i + 0.5, j + 0.5, k + 0.5) * voxel_size``.
    voxel_size : float
        Edge length of a voxel.
    """

    occupancy: np.ndarray
    origin: np.ndarray
    voxel_size: float

    @property
    def voxel_volume(self):
        return self.voxel_size**3

    @property
    def volume(self):
        """Occupied volume: number of gel voxels times the voxel volume."""
        return float(np.count_nonzero(self.occupancy)) * self.voxel_volume

    @property
    def upper(self):
        """The grid's upper corner."""
        return self.origin + np.array(self.occupancy.shape) * self.voxel_size


def _grid(mesh, resolution, bounds, padding):
    if isinstance(resolution, bool) or int(resolution) != resolution or int(resolution) < 1:
        raise ParameterError(f"resolution must be a positive integer (voxels along the longest side), got {resolution!r}")
    resolution = int(resolution)
    if bounds is None:
        lo, hi = mesh.bounding_box()
        pad = padding * float(np.max(hi - lo))
        lo, hi = lo - pad, hi + pad
    else:
        lo, hi = (np.asarray(b, dtype=float).ravel() for b in bounds)
        if lo.shape != (3,) or hi.shape != (3,) or not np.all(hi > lo):
            raise ParameterError(f"bounds must be ((xmin, ymin, zmin), (xmax, ymax, zmax)) with max > min, got {bounds!r}")
    h = float(np.max(hi - lo)) / resolution
    shape = np.maximum(np.ceil((hi - lo) / h - 1e-9).astype(np.int64), 1)
    return lo, h, shape


def voxelize(mesh, resolution=128, bounds=None, padding=0.05):
    """Rasterize a tetrahedral mesh on a grid of cubic voxels.

    For every tetrahedron and every z-column of voxel centres crossing its bounding box, the
    segment of the column inside the tetrahedron follows in closed form from the barycentric
    coordinates (affine along the column), and the voxels whose centres it contains are set.
    Everything is vectorized over (tetrahedron, column) pairs, so the cost is proportional
    to the number of those pairs plus the occupied voxels, never to tets x voxels.

    Parameters
    ----------
    mesh : shapeopt.Mesh
        Tetrahedra in 3D.
    resolution : int
        Number of voxels along the longest side of ``bounds``.
    bounds : pair of array_like (3,), optional
        ``(lower, upper)`` corners of the region imaged.  Default: the mesh's bounding box
        grown by ``padding`` times its longest side on every side.
    padding : float
        Margin for the default bounds.

    Returns
    -------
    VoxelGrid
    """
    if mesh.dim != 3 or mesh.max_grade != 3:
        raise MeshError(f"voxelize needs a tetrahedral mesh in 3D, got {mesh!r}")
    lo, h, shape = _grid(mesh, resolution, bounds, padding)
    occupancy = np.zeros(int(np.prod(shape)), dtype=bool)

    X = mesh.vertices[mesh.cells(3)]
    E = np.transpose(X[:, 1:] - X[:, :1], (0, 2, 1))  # columns are the edge vectors
    det = np.linalg.det(E)
    scale = np.max(np.abs(E), axis=(1, 2)) ** 3
    good = np.abs(det) > 1e-14 * scale  # degenerate tetrahedra cover no voxel centre
    X, inverse = X[good], np.linalg.inv(E[good])
    column, z_first, z_stop = _column_runs(X, inverse, lo, h, shape)
    # one run of voxels per (tetrahedron, column): fill them in batches of voxels
    lengths = z_stop - z_first
    cumulative = np.concatenate([[0], np.cumsum(lengths)])
    start = 0
    while start < lengths.size:
        stop = int(np.searchsorted(cumulative, cumulative[start] + _BATCH, side="right")) - 1
        stop = min(max(stop, start + 1), lengths.size)
        n = lengths[start:stop]
        run = np.repeat(np.arange(start, stop), n)
        offset = np.arange(run.size) - np.repeat(cumulative[start:stop] - cumulative[start], n)
        occupancy[column[run] * shape[2] + z_first[run] + offset] = True
        start = stop
    return VoxelGrid(occupancy=occupancy.reshape(tuple(shape)), origin=lo, voxel_size=h)


def _column_runs(X, inverse, lo, h, shape):
    """For every (tetrahedron, z-column of voxel centres) pair, the centres inside it.

    Along the column line ``(px, py, t)`` each barycentric coordinate is affine in ``t``, so
    the part of the line inside a tetrahedron is an interval computed in closed form; the
    voxel centres in it form one run ``z_first <= k < z_stop``.

    Returns
    -------
    column : ndarray (m,)
        Flat column index ``ix * ny + iy``.
    z_first, z_stop : ndarray (m,)
        The run of voxel indices along z (non-empty runs only).
    """
    first = np.maximum(np.ceil((X[:, :, :2].min(axis=1) - lo[:2]) / h - 0.5).astype(np.int64), 0)
    last = np.minimum(np.floor((X[:, :, :2].max(axis=1) - lo[:2]) / h - 0.5).astype(np.int64), shape[:2] - 1)
    extent = np.maximum(last - first + 1, 0)
    counts = extent[:, 0] * extent[:, 1]
    tet = np.repeat(np.arange(X.shape[0]), counts)
    q = np.arange(tet.size) - np.repeat(np.cumsum(counts) - counts, counts)
    ix = first[tet, 0] + q // extent[tet, 1]
    iy = first[tet, 1] + q % extent[tet, 1]
    point = np.c_[lo[0] + (ix + 0.5) * h, lo[1] + (iy + 0.5) * h, np.zeros(tet.size)]
    # barycentric coordinates lambda_1..3 = alpha + beta t, lambda_0 = 1 - sum
    M = inverse[tet]
    alpha = np.einsum("nij,nj->ni", M, point - X[tet, 0])
    beta = M[:, :, 2]
    alpha = np.c_[1.0 - alpha.sum(axis=1), alpha]
    beta = np.c_[-beta.sum(axis=1), beta]
    tiny = 1e-14 * np.max(np.abs(beta), axis=1, keepdims=True)
    with np.errstate(divide="ignore", invalid="ignore"):
        root = -(alpha + _EPS) / beta  # where lambda_i = -eps: closed intervals, no gaps
    lower = np.max(np.where(beta > tiny, root, -np.inf), axis=1)
    upper = np.min(np.where(beta < -tiny, root, np.inf), axis=1)
    parallel_outside = np.any((np.abs(beta) <= tiny) & (alpha < -_EPS), axis=1)
    z_first = np.maximum(np.ceil((lower - lo[2]) / h - 0.5), 0)
    z_stop = np.minimum(np.floor((upper - lo[2]) / h - 0.5) + 1, shape[2])
    keep = (z_stop > z_first) & ~parallel_outside
    column = ix[keep] * shape[1] + iy[keep]
    return column, z_first[keep].astype(np.int64), z_stop[keep].astype(np.int64)


@dataclass(frozen=True)
class ProjectionImage:
    """A simulated camera image: gel voxels counted along a viewing axis.

    Attributes
    ----------
    image : ndarray of int (rows, cols)
        Gel voxels along each line of sight.  Columns run along the first remaining axis and
        rows along the second (x and y for a view along z), so ``imshow(image,
        origin="lower", extent=extent)`` shows it the right way up.
    extent : tuple (left, right, bottom, top)
        The image's physical extent, for ``matplotlib.pyplot.imshow``.
    voxel_size : float
    axis : int
        The viewing axis.
    """

    image: np.ndarray
    extent: tuple
    voxel_size: float
    axis: int

    @property
    def plane_axes(self):
        """The coordinate indices along the image's columns and rows."""
        return tuple(i for i in range(3) if i != self.axis)

    @property
    def voxel_volume(self):
        return self.voxel_size**3

    @property
    def thickness(self):
        """Gel thickness along each line of sight (``image * voxel_size``)."""
        return self.image * self.voxel_size

    @property
    def volume(self):
        """The gel volume seen: ``image.sum() * voxel_volume``."""
        return float(self.image.sum()) * self.voxel_volume


def projection_image(mesh, axis="z", resolution=128, bounds=None, padding=0.05):
    """The simulated camera image of a tetrahedral gel, viewed along ``axis``.

    Parameters
    ----------
    mesh : shapeopt.Mesh
        Tetrahedra in 3D.
    axis : {'z', 'x', 'y'} or int
        Viewing direction.
    resolution : int
        As in :func:`voxelize`.
    bounds : pair of array_like (3,), optional
        As in :func:`voxelize`.
    padding : float
        As in :func:`voxelize`.

    Returns
    -------
    ProjectionImage
        ``image.sum() * voxel_volume`` approximates the mesh volume (the error is of the
        order of the boundary area times the voxel size divided by the square root of the
        number of boundary voxels, well under 1% at 64 voxels across a ball).

    Examples
    --------
    >>> import numpy as np, shapeopt as so
    >>> m = so.meshgen.ball(1.0, h=0.4)
    >>> img = projection_image(m, axis="z", resolution=48)
    >>> abs(img.volume / so.Volume().total(m) - 1) < 0.02
    True
    """
    k = axis_index(axis)
    grid = voxelize(mesh, resolution=resolution, bounds=bounds, padding=padding)
    image = grid.occupancy.sum(axis=k).T  # rows along the second remaining axis
    a, b = (i for i in range(3) if i != k)
    lo, hi = grid.origin, grid.upper
    return ProjectionImage(
        image=image.astype(np.int64), extent=(float(lo[a]), float(hi[a]), float(lo[b]), float(hi[b])),
        voxel_size=grid.voxel_size, axis=k,
    )


def bead_disks(centers, radius, axis="z"):
    """Where beads appear in a projection image: their centres in the image plane.

    Parameters
    ----------
    centers : array_like (n, 3)
    radius : float or array_like (n,)
    axis : {'z', 'x', 'y'} or int
        The viewing axis.

    Returns
    -------
    xy : ndarray (n, 2)
        Disk centres in the image's (column, row) coordinates.
    radii : ndarray (n,)
    depth : ndarray (n,)
        Coordinate along the viewing axis (larger is nearer a camera looking down the axis).
    """
    C = np.atleast_2d(np.asarray(centers, dtype=float))
    if C.shape[1] != 3:
        raise ParameterError(f"bead centres must be (n, 3), got shape {C.shape}")
    k = axis_index(axis)
    plane = [i for i in range(3) if i != k]
    radii = np.broadcast_to(np.asarray(radius, dtype=float), (C.shape[0],)).copy()
    return C[:, plane], radii, C[:, k]
