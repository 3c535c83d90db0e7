"""Mesh files: ``so.read`` and ``so.write``.

Formats are chosen by file extension through a small registry: ``.mesh`` is Morpho's text
format (:mod:`shapeopt.io.morpho_format`); every other extension goes to meshio
(:mod:`shapeopt.io.meshio_format`: VTU, XDMF, Gmsh ``.msh``, VTK, STL, ...).  Pass
``file_format`` to override the choice: ``"morpho"`` or any meshio format name (for instance
``"medit"`` for Medit's own, different, ``.mesh`` format).  New formats register with
:func:`register_format`.
"""

from __future__ import annotations

import os
from typing import TYPE_CHECKING, Any, Callable, Iterable, Mapping

from ..errors import MeshFormatError, ParameterError
from .meshio_format import read_meshio, write_meshio
from .morpho_format import read_morpho, write_morpho

if TYPE_CHECKING:
    from ..mesh import Mesh

__all__ = ["read", "write", "register_format", "formats"]

# format name -> (reader, writer); extension -> format name.  Unlisted extensions use meshio.
_FORMATS: dict[str, tuple[Callable[..., Any], Callable[..., Any]]] = {}
_EXTENSIONS: dict[str, str] = {}


def register_format(
    name: str, extensions: Iterable[str], reader: Callable[..., Mesh], writer: Callable[..., Any]
) -> None:
    """Register a mesh file format.

    Parameters
    ----------
    name : str
        Format name, usable as ``file_format=name``.
    extensions : iterable of str
        File extensions (with the dot, e.g. ``".mesh"``) that select this format.
    reader : callable
        ``reader(path) -> Mesh``.
    writer : callable
        ``writer(path, mesh, grades=None)``; formats without data storage.
    """
    _FORMATS[name] = (reader, writer)
    for ext in extensions:
        _EXTENSIONS[ext.lower()] = name


def formats() -> dict[str, list[str]]:
    """Registered format names and their extensions (meshio handles all the others)."""
    return {name: sorted(e for e, n in _EXTENSIONS.items() if n == name) for name in _FORMATS}


register_format("morpho", [".mesh"], read_morpho, write_morpho)


def _own_format(path, file_format):
    if file_format is not None:
        return file_format if file_format in _FORMATS else None
    return _EXTENSIONS.get(os.path.splitext(str(path))[1].lower())


def _with_dim(mesh, dim, path):
    """Give a mesh read from a format without padding the requested dimension."""
    if dim is None or int(dim) == mesh.dim:
        return mesh
    import numpy as np

    from ..mesh import Mesh

    dim = int(dim)
    if dim not in (1, 2, 3) or dim < mesh.max_grade:
        raise ParameterError(f"dim must be between max(1, top grade {mesh.max_grade}) and 3, got {dim}")
    V = mesh.vertices
    if dim < mesh.dim:
        if np.any(V[:, dim:]):
            raise MeshFormatError(f"the vertices have nonzero coordinates beyond dim={dim}", str(path))
        V = V[:, :dim]
    else:
        V = np.hstack([V, np.zeros((mesh.nv, dim - mesh.dim))])
    return Mesh(V, {g: mesh.cells(g) for g in mesh.grades if g > 0})


def read(
    path: str | os.PathLike[str], dim: int | None = None, return_data: bool = False, file_format: str | None = None
) -> Mesh | tuple[Mesh, dict[str, Any], dict[str, Any]]:
    """Read a mesh file.

    Parameters
    ----------
    path : str or path-like
        ``.mesh`` files are read as Morpho meshes, all others through meshio.
    dim : int, optional
        Spatial dimension of the result.  Default: the file's own (Morpho), or for meshio
        formats, which pad points to 3D, the smallest dimension that keeps every nonzero
        coordinate and is at least the top grade (so a planar triangle mesh comes back 2D,
        a tetrahedral one 3D).  A larger ``dim`` pads with zeros; a smaller one requires the
        dropped coordinates to be zero.
    return_data : bool
        Also return the data stored with the mesh.
    file_format : str, optional
        ``"morpho"`` or a meshio format name, instead of guessing from the extension.

    Returns
    -------
    Mesh
        Or, with ``return_data=True``, ``(mesh, point_data, cell_data)``: ``point_data``
        maps names to arrays with one row per vertex; ``cell_data`` maps names to an array
        with one row per top-grade element when only the top grade has data for that name,
        else to ``{grade: array}``.  Morpho files store no data: both dicts are empty.

    Raises
    ------
    MeshFormatError
        Malformed files (with the line number for Morpho files), unsupported cell types.
    FileNotFoundError
        No such file.
    """
    if not os.path.exists(str(path)):
        raise FileNotFoundError(f"no mesh file at {str(path)!r}")
    own = _own_format(path, file_format)
    if own is not None:
        mesh = _with_dim(_FORMATS[own][0](path), dim, path)
        return (mesh, {}, {}) if return_data else mesh
    return read_meshio(path, dim=dim, return_data=return_data, file_format=file_format)


def write(
    path: str | os.PathLike[str],
    mesh: Mesh,
    point_data: Mapping[str, Any] | None = None,
    cell_data: Mapping[str, Any] | None = None,
    grades: Iterable[int] | None = None,
    file_format: str | None = None,
) -> None:
    """Write a mesh file.

    Parameters
    ----------
    path : str or path-like
        ``.mesh`` writes Morpho's format, anything else goes through meshio (``.vtu``,
        ``.xdmf``, ``.msh``, ...).
    mesh : Mesh
    point_data : dict, optional
        name -> array with one row per vertex (or a grade-0 Field).
    cell_data : dict, optional
        name -> array with one row per top-grade element, or name -> ``{grade: array}``.
        Grades without data for a name are filled with NaN (meshio formats need every name
        on every cell block); :func:`read` drops those fillers again.
    grades : iterable of int, optional
        Element grades to write; default all grades the mesh holds (given or derived).
    file_format : str, optional
        ``"morpho"`` or a meshio format name, instead of guessing from the extension.

    Raises
    ------
    ParameterError
        Data that does not fit the mesh, or data given for a format that cannot store it.
    """
    own = _own_format(path, file_format)
    if own is not None:
        if point_data or cell_data:
            raise ParameterError(
                f"the {own} format stores no point or cell data; write a .vtu file to keep data")
        return _FORMATS[own][1](path, mesh, grades=grades)
    return write_meshio(path, mesh, point_data=point_data, cell_data=cell_data, grades=grades,
                        file_format=file_format)
