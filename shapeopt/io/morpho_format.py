"""Morpho's own ``.mesh`` text format, read and written.

A file is a sequence of sections, each opened by a line starting with its name::

    vertices

    1 0.0 0.0 0.0
    2 1.0 0.0 0.0
    ...
    edges
    1 1 2
    ...
    faces          (triangles: id v1 v2 v3)
    volumes        (tetrahedra: id v1 v2 v3 v4)

Every data line is an id followed by coordinates (``vertices``) or by the ids of the element's
vertices.  As in Morpho, ids are 1-based, an element's vertices are looked up by the ids
written in the ``vertices`` section (not by position), element ids are not checked against
their position, blank lines are skipped, and the dimension is the number of coordinates on
the first vertex line.  Beyond Morpho, lines whose first non-blank characters are ``#`` or
``//`` are comments, and every malformed line raises :class:`~shapeopt.MeshFormatError`
naming the file and the line (Morpho halts on most of them but ignores data before the first
section, which is an error here).
"""

import numpy as np

from ..errors import MeshFormatError
from ..mesh import Mesh

__all__ = ["read_morpho", "write_morpho", "SECTIONS"]

# section name -> grade, in Morpho's order
SECTIONS = {"vertices": 0, "edges": 1, "faces": 2, "volumes": 3}
_NAMES = {g: name for name, g in SECTIONS.items()}


def _section(line):
    for name, grade in SECTIONS.items():
        if line.startswith(name):
            return grade
    return None


def _parse_int(token, path, lineno, what):
    try:
        value = int(token)
    except ValueError:
        raise MeshFormatError(f"{what} {token!r} is not an integer", path, lineno) from None
    return value


def read_morpho(path):
    """Read a Morpho ``.mesh`` file.

    Parameters
    ----------
    path : str or path-like

    Returns
    -------
    Mesh
        With every grade the file lists (element vertex order as written, so orientations
        are kept).

    Raises
    ------
    MeshFormatError
        For an unknown section, a line that is not numbers, a vertex with the wrong number of
        coordinates, an element with the wrong number of vertices, a duplicated vertex id, an
        element naming an undefined vertex, or a file without vertices.
    """
    path = str(path)
    try:
        with open(path, "r", encoding="utf-8") as stream:
            lines = stream.read().splitlines()
    except UnicodeDecodeError:
        raise MeshFormatError("not a text file (Morpho .mesh files are plain text)", path) from None

    grade = None
    dim = None
    vertex_ids = {}  # file id -> 0-based position
    coords = []
    elements = {1: [], 2: [], 3: []}
    for lineno, raw in enumerate(lines, start=1):
        line = raw.strip()
        if not line or line.startswith("#") or line.startswith("//"):
            continue
        if line[0].isalpha():
            g = _section(line)
            if g is None:
                raise MeshFormatError(
                    f"unknown section {line.split()[0]!r}; expected one of {', '.join(SECTIONS)}",
                    path, lineno)
            grade = g
            continue
        if grade is None:
            raise MeshFormatError("data before the first section; start the file with 'vertices'",
                                  path, lineno)
        tokens = line.split()
        if grade == 0:
            if dim is None:
                dim = len(tokens) - 1
                if dim not in (1, 2, 3):
                    raise MeshFormatError(
                        f"a vertex line needs an id and 1 to 3 coordinates, got {len(tokens)} values",
                        path, lineno)
            elif len(tokens) - 1 != dim:
                raise MeshFormatError(
                    f"vertex has {len(tokens) - 1} coordinates but earlier vertices have {dim}",
                    path, lineno)
            vid = _parse_int(tokens[0], path, lineno, "vertex id")
            try:
                xyz = [float(t) for t in tokens[1:]]
            except ValueError:
                bad = next(t for t in tokens[1:] if not _is_float(t))
                raise MeshFormatError(f"coordinate {bad!r} is not a number", path, lineno) from None
            if not np.all(np.isfinite(xyz)):
                raise MeshFormatError(f"vertex {vid} has a non-finite coordinate", path, lineno)
            if vid in vertex_ids:
                raise MeshFormatError(f"vertex id {vid} is defined twice", path, lineno)
            vertex_ids[vid] = len(coords)
            coords.append(xyz)
            continue
        if len(tokens) != grade + 2:
            raise MeshFormatError(
                f"a line in section '{_NAMES[grade]}' needs an id and {grade + 1} vertex ids, "
                f"got {len(tokens)} values", path, lineno)
        _parse_int(tokens[0], path, lineno, "element id")
        row = []
        for token in tokens[1:]:
            vid = _parse_int(token, path, lineno, "vertex id")
            try:
                row.append(vertex_ids[vid])
            except KeyError:
                raise MeshFormatError(f"vertex id {vid} is not defined in the 'vertices' section",
                                      path, lineno) from None
        if len(set(row)) != len(row):
            raise MeshFormatError(f"element repeats a vertex: {tokens[1:]}", path, lineno)
        elements[grade].append(row)
    if not coords:
        raise MeshFormatError("no vertices: a .mesh file needs a 'vertices' section with data", path)
    V = np.array(coords, dtype=float)
    cells = {g: np.array(rows, dtype=np.int64) for g, rows in elements.items() if rows}
    for g in cells:
        if g > dim:
            raise MeshFormatError(
                f"section '{_NAMES[g]}' holds grade-{g} elements but the vertices have only {dim} "
                "coordinate(s)", path)
    return Mesh(V, cells)


def _is_float(token):
    try:
        float(token)
    except ValueError:
        return False
    return True


def write_morpho(path, mesh, grades=None):
    """Write ``mesh`` as a Morpho ``.mesh`` file.

    Coordinates are written with 17 significant digits (Morpho writes 6), so a file read back
    gives the same floats.

    Parameters
    ----------
    path : str or path-like
    mesh : Mesh
    grades : iterable of int, optional
        Element grades to write; default every grade the mesh holds (given or derived).
    """
    grades = [g for g in mesh.grades if g > 0] if grades is None else sorted(int(g) for g in grades if g > 0)
    lines = ["vertices", ""]
    ids = np.arange(1, mesh.nv + 1)
    fmt = " ".join(["%d"] + ["%.17g"] * mesh.dim)
    lines.extend(fmt % ((i,) + tuple(x)) for i, x in zip(ids.tolist(), mesh.vertices.tolist()))
    lines.append("")
    for g in grades:
        cells = mesh.cells(g) + 1
        lines.extend([_NAMES[g], ""])
        numbered = np.column_stack([np.arange(1, cells.shape[0] + 1), cells])
        lines.extend(" ".join(map(str, row)) for row in numbered.tolist())
        lines.append("")
    with open(str(path), "w", encoding="utf-8") as stream:
        stream.write("\n".join(lines))
