"""Every format meshio handles (VTU, XDMF, Gmsh .msh, ...), read and written through meshio.

Grades map to meshio cell types: 1 ``line``, 2 ``triangle``, 3 ``tetra``.  Points are written
with three coordinates (several formats demand it) and read back at the mesh's true
dimension: trailing coordinate columns that are zero everywhere are dropped as long as the
dimension stays at least the top grade (a triangle mesh in the z = 0 plane reads back as 2D,
a tetrahedral mesh always as 3D); pass ``dim`` to choose.
"""

import numpy as np

from ..errors import MeshFormatError, ParameterError
from ..mesh import Mesh

__all__ = ["read_meshio", "write_meshio", "CELL_TYPES"]

CELL_TYPES = {1: "line", 2: "triangle", 3: "tetra"}
_GRADES = {name: g for g, name in CELL_TYPES.items()}
# meshio cell types that carry no simplices of ours and are skipped silently
_IGNORED = {"vertex"}


def _values(data, name, what):
    values = getattr(data, "values", data)  # a shapeopt Field or a plain array
    try:
        return np.asarray(values)
    except Exception as exc:
        raise ParameterError(f"{what} {name!r} is not an array: {exc}") from None


def _write_grades(mesh, grades):
    if grades is None:
        return [g for g in mesh.grades if g > 0]
    out = sorted({int(g) for g in grades})
    for g in out:
        if g < 1 or g > mesh.max_grade:
            raise ParameterError(f"cannot write grade {g}: the mesh has grades 1..{mesh.max_grade}")
    return out


def _cell_blocks(name, data, mesh, grades):
    """Per-block arrays for one cell-data entry: given grades, NaN elsewhere."""
    top = mesh.max_grade
    if isinstance(data, dict):
        per_grade = {int(g): _values(v, name, "cell data") for g, v in data.items()}
    else:
        per_grade = {top: _values(data, name, "cell data")}
    for g, arr in per_grade.items():
        if g not in grades:
            raise ParameterError(f"cell data {name!r} is given for grade {g}, which is not written "
                                 f"(grades written: {grades})")
        if arr.ndim == 0 or arr.shape[0] != mesh.count(g):
            raise ParameterError(
                f"cell data {name!r} for grade {g} needs one row per element "
                f"({mesh.count(g)}), got shape {arr.shape}")
    trailing = next(iter(per_grade.values())).shape[1:]
    if len(per_grade) < len(grades):
        # the NaN filler needs a float array on every block
        per_grade = {g: a.astype(float) for g, a in per_grade.items()}
    blocks = []
    for g in grades:
        if g in per_grade:
            blocks.append(per_grade[g])
        else:
            blocks.append(np.full((mesh.count(g),) + trailing, np.nan))
    return blocks


def write_meshio(path, mesh, point_data=None, cell_data=None, grades=None, file_format=None):
    """Write ``mesh`` with meshio (format from the extension, or ``file_format``).

    Parameters
    ----------
    path : str or path-like
    mesh : Mesh
    point_data : dict, optional
        name -> array with one row per vertex (or a grade-0 :class:`~shapeopt.Field`).
    cell_data : dict, optional
        name -> array with one row per top-grade element, or name -> ``{grade: array}``.
        Grades written without data for a name get NaN rows (meshio needs every name on
        every cell block); :func:`read_meshio` drops such all-NaN blocks again.
    grades : iterable of int, optional
        Element grades to write; default every grade the mesh holds (given or derived).
    file_format : str, optional
        A meshio format name such as ``"vtu"``, ``"xdmf"``, ``"gmsh"``.
    """
    import meshio

    grades = _write_grades(mesh, grades)
    points = np.zeros((mesh.nv, 3))
    points[:, : mesh.dim] = mesh.vertices
    cells = [(CELL_TYPES[g], mesh.cells(g)) for g in grades]
    pdata = {}
    for name, data in (point_data or {}).items():
        arr = _values(data, name, "point data")
        if arr.ndim == 0 or arr.shape[0] != mesh.nv:
            raise ParameterError(f"point data {name!r} needs one row per vertex ({mesh.nv}), got shape {arr.shape}")
        pdata[name] = arr
    cdata = {name: _cell_blocks(name, data, mesh, grades) for name, data in (cell_data or {}).items()}
    out = meshio.Mesh(points, cells, point_data=pdata, cell_data=cdata)
    try:
        meshio.write(str(path), out, file_format=file_format)
    except (KeyError, ValueError) as exc:
        # meshio's answer to an unknown extension or format
        raise MeshFormatError(f"meshio cannot write this file: {exc}", str(path)) from None


def _true_dimension(points, top, dim, path):
    """Drop zero padding columns (or keep ``dim`` columns, checking the rest are zero)."""
    ncol = points.shape[1]
    if dim is None:
        dim = ncol
        while dim > max(top, 1) and not np.any(points[:, dim - 1]):
            dim -= 1
        return points[:, :dim]
    dim = int(dim)
    if dim not in (1, 2, 3) or dim < top:
        raise ParameterError(f"dim must be between max(1, top grade {top}) and 3, got {dim}")
    if dim >= ncol:
        out = np.zeros((points.shape[0], dim))
        out[:, :ncol] = points
        return out
    if np.any(points[:, dim:]):
        raise MeshFormatError(
            f"the points have nonzero coordinates beyond dim={dim}; read with a larger dim", path)
    return points[:, :dim]


def _collect_cell_data(raw, block_grades, top):
    """meshio cell_data (name -> list per block) -> name -> array or {grade: array}."""
    out = {}
    for name, blocks in raw.items():
        per_grade = {}
        for g, arr in zip(block_grades, blocks):
            if g is None:
                continue
            per_grade.setdefault(g, []).append(np.asarray(arr))
        per_grade = {g: np.concatenate(parts, axis=0) for g, parts in per_grade.items()}
        # NaN rows are the filler write_meshio puts on grades a name has no data for
        per_grade = {g: a for g, a in per_grade.items()
                     if not (np.issubdtype(a.dtype, np.floating) and np.all(np.isnan(a)))}
        if not per_grade:
            continue
        out[name] = per_grade[top] if set(per_grade) == {top} else per_grade
    return out


def read_meshio(path, dim=None, return_data=False, file_format=None):
    """Read a mesh with meshio; see :func:`shapeopt.io.read` for the parameters."""
    import meshio

    path = str(path)
    try:
        raw = meshio.read(path, file_format=file_format)
    except FileNotFoundError:
        raise
    except (Exception, SystemExit) as exc:
        # meshio raises ReadError, KeyError, ValueError, ... on bad input, and after trying
        # every format for an extension it calls sys.exit(1): neither may end the caller
        raise MeshFormatError(f"meshio cannot read this file: {type(exc).__name__}: {exc}", path) from None
    block_grades = []
    parts = {}
    for block in raw.cells:
        if block.type in _IGNORED:
            block_grades.append(None)
            continue
        if block.type not in _GRADES:
            raise MeshFormatError(
                f"cell type {block.type!r} is not a simplex shapeopt can use "
                f"(supported: {', '.join(_GRADES)}); convert the mesh to simplices first", path)
        g = _GRADES[block.type]
        block_grades.append(g)
        parts.setdefault(g, []).append(np.asarray(block.data, dtype=np.int64))
    if not parts:
        raise MeshFormatError("the file holds no line, triangle or tetra cells", path)
    cells = {g: np.concatenate(p, axis=0) for g, p in parts.items()}
    top = max(cells)
    points = _true_dimension(np.asarray(raw.points, dtype=float), top, dim, path)
    mesh = Mesh(points, cells)
    if not return_data:
        return mesh
    point_data = {name: np.asarray(v) for name, v in raw.point_data.items()}
    cell_data = _collect_cell_data(raw.cell_data, block_grades, top)
    return mesh, point_data, cell_data
