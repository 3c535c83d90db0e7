"""Morpho .mesh files: the paper's mesh, round trips, and malformed files."""

from pathlib import Path

import numpy as np
import pytest

import shapeopt as so
from shapeopt.io.morpho_format import read_morpho

PAPER_MESH = Path("/work/shared/data/sphereweighted.mesh")
if not PAPER_MESH.exists():  # a checkout that carries the paper's data in examples/
    PAPER_MESH = Path(__file__).resolve().parents[2] / "examples" / "data" / "sphereweighted.mesh"


def test_paper_mesh_counts_and_volume():
    m = so.read(PAPER_MESH)
    assert m.dim == 3
    assert m.nv == 2103
    assert m.count(3) == 10298
    assert 1 in m.grades  # the file lists edges too
    assert so.Volume().total(m) == pytest.approx(4.1591, abs=5e-5)
    # orientations as written: the file mixes them, so reading must not reorder vertices
    signs = m.orientation()
    assert (signs > 0).any() and (signs < 0).any()


def test_round_trip_exact(tmp_path):
    m = so.meshgen.ball(1.0, h=0.4)
    m.add_grade(1)
    m.add_grade(2)
    path = tmp_path / "ball.mesh"
    so.write(path, m)
    back = so.read(path)
    assert np.array_equal(back.vertices, m.vertices)  # 17 digits: floats survive exactly
    for g in (1, 2, 3):
        assert np.array_equal(back.cells(g), m.cells(g))
    mesh, point_data, cell_data = so.read(path, return_data=True)
    assert point_data == {} and cell_data == {}


def test_round_trip_2d_and_1d(tmp_path):
    disk = so.meshgen.ball(1.0, h=0.5, dim=2)
    so.write(tmp_path / "disk.mesh", disk)
    back = so.read(tmp_path / "disk.mesh")
    assert back.dim == 2 and np.array_equal(back.cells(2), disk.cells(2))
    seg = so.meshgen.line(0.0, 2.0, n=3)
    so.write(tmp_path / "seg.mesh", seg)
    back = so.read(tmp_path / "seg.mesh")
    assert back.dim == 1 and np.array_equal(back.cells(1), seg.cells(1))
    assert so.read(tmp_path / "seg.mesh", dim=3).dim == 3


def test_ids_are_looked_up_blank_lines_and_comments(tmp_path):
    path = tmp_path / "tri.mesh"
    path.write_text(
        "# a comment\n"
        "vertices\n\n"
        "10 0 0\n"
        "20 1 0\n"
        "// another comment\n"
        "30 0 1\n"
        "\n"
        "faces\n"
        "1 10 20 30\n"
    )
    m = so.read(path)
    assert m.dim == 2
    assert m.cells(2).tolist() == [[0, 1, 2]]
    assert so.Area().total(m) == pytest.approx(0.5)


def test_data_is_refused_for_morpho_files(tmp_path):
    m = so.meshgen.line(0.0, 1.0, n=2)
    with pytest.raises(so.ParameterError, match="no point or cell data"):
        so.write(tmp_path / "x.mesh", m, point_data={"a": np.zeros(3)})


MALFORMED = {
    "bad number": ("vertices\n1 0 0 0\n2 0 zero 0\n", 3, "not a number"),
    "wrong coordinate count": ("vertices\n1 0 0 0\n2 1 0\n", 3, "coordinates"),
    "unknown section": ("vertices\n1 0 0\n2 1 0\n\npolygons\n1 1 2\n", 5, "unknown section"),
    "undefined vertex": ("vertices\n1 0 0\n2 1 0\nedges\n1 1 2\n2 2 7\n", 6, "vertex id 7"),
    "wrong element width": ("vertices\n1 0 0\n2 1 0\n3 0 1\nfaces\n1 1 2\n", 6, "3 vertex ids"),
    "data before section": ("1 0 0\nvertices\n", 1, "before the first section"),
    "duplicate vertex id": ("vertices\n1 0 0\n1 1 0\n", 3, "defined twice"),
    "non-integer vertex id": ("vertices\n1 0 0\n2 1 0\nedges\n1 1 2.5\n", 5, "not an integer"),
    "repeated vertex": ("vertices\n1 0 0\n2 1 0\nedges\n1 2 2\n", 5, "repeats a vertex"),
}


@pytest.mark.parametrize("case", sorted(MALFORMED))
def test_malformed_files_name_file_and_line(tmp_path, case):
    text, line, message = MALFORMED[case]
    path = tmp_path / "bad.mesh"
    path.write_text(text)
    with pytest.raises(so.MeshFormatError, match=message) as info:
        so.read(path)
    assert info.value.line == line
    assert info.value.path == str(path)
    assert f"bad.mesh:{line}:" in str(info.value)
    assert isinstance(info.value, so.ShapeOptError)


def test_file_without_vertices(tmp_path):
    path = tmp_path / "empty.mesh"
    path.write_text("vertices\n\n")
    with pytest.raises(so.MeshFormatError, match="no vertices"):
        read_morpho(path)


def test_grade_above_dimension(tmp_path):
    path = tmp_path / "flat.mesh"
    path.write_text("vertices\n1 0 0\n2 1 0\n3 0 1\n4 1 1\nvolumes\n1 1 2 3 4\n")
    with pytest.raises(so.MeshFormatError, match="only 2 coordinate"):
        so.read(path)
