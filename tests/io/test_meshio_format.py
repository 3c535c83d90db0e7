"""Files through meshio: VTU (with data) and Gmsh .msh round trips, dimensions, errors."""

import numpy as np
import pytest

import shapeopt as so


def test_vtu_round_trip_with_data(tmp_path):
    m = so.meshgen.ball(1.0, h=0.4)
    radius = np.linalg.norm(m.vertices, axis=1)
    displacement = 0.1 * m.vertices
    volume = m.measures()
    path = tmp_path / "ball.vtu"
    so.write(path, m, point_data={"radius": radius, "u": displacement}, cell_data={"volume": volume})
    back, point_data, cell_data = so.read(path, return_data=True)
    assert back.dim == 3
    assert np.array_equal(back.vertices, m.vertices)
    assert np.array_equal(back.cells(3), m.cells(3))
    assert np.allclose(point_data["radius"], radius)
    assert point_data["u"].shape == (m.nv, 3)
    assert np.allclose(cell_data["volume"], volume)
    assert isinstance(so.read(path), so.Mesh)


def test_vtu_all_grades_written_and_lower_grade_data(tmp_path):
    m = so.meshgen.ball(1.0, h=0.5)
    m.add_grade(2)
    m.add_grade(1)
    path = tmp_path / "graded.vtu"
    so.write(path, m, cell_data={"volume": m.measures(3), "area": {2: m.measures(2)}})
    back, _, cell_data = so.read(path, return_data=True)
    for g in (1, 2, 3):
        assert np.array_equal(back.cells(g), m.cells(g))
    # top-grade-only data comes back as an array, other data per grade
    assert isinstance(cell_data["volume"], np.ndarray)
    assert np.allclose(cell_data["volume"], m.measures(3))
    assert set(cell_data["area"]) == {2}
    assert np.allclose(cell_data["area"][2], m.measures(2))
    # only the chosen grades
    so.write(tmp_path / "top.vtu", m, grades=[3])
    assert so.read(tmp_path / "top.vtu").grades == [0, 3]


def test_2d_mesh_reads_back_2d(tmp_path):
    disk = so.meshgen.ball(1.0, h=0.4, dim=2)
    so.write(tmp_path / "disk.vtu", disk)
    back = so.read(tmp_path / "disk.vtu")
    assert back.dim == 2
    assert np.array_equal(back.vertices, disk.vertices)
    assert so.read(tmp_path / "disk.vtu", dim=3).dim == 3
    # a 3D polyline keeps its coordinates, a 1D one drops the padding
    curve = so.meshgen.line([0, 0, 0], [1, 2, 3], n=3)
    so.write(tmp_path / "curve.vtu", curve)
    assert so.read(tmp_path / "curve.vtu").dim == 3
    so.write(tmp_path / "seg.vtu", so.meshgen.line(0.0, 1.0, n=3))
    assert so.read(tmp_path / "seg.vtu").dim == 1
    with pytest.raises(so.MeshFormatError, match="beyond dim=1"):
        so.read(tmp_path / "curve.vtu", dim=1)


def test_gmsh_round_trip(tmp_path):
    box = so.meshgen.box([0, 0, 0], [1, 2, 1], h=0.5)
    so.write(tmp_path / "box.msh", box)
    back = so.read(tmp_path / "box.msh")
    assert np.allclose(back.vertices, box.vertices)
    assert np.array_equal(back.cells(3), box.cells(3))
    assert so.Volume().total(back) == pytest.approx(2.0)


def test_data_shape_errors(tmp_path):
    m = so.meshgen.box([0, 0], [1, 1], h=0.5)
    with pytest.raises(so.ParameterError, match="one row per vertex"):
        so.write(tmp_path / "x.vtu", m, point_data={"p": np.zeros(3)})
    with pytest.raises(so.ParameterError, match="one row per element"):
        so.write(tmp_path / "x.vtu", m, cell_data={"c": np.zeros(3)})


def test_unreadable_file_and_unsupported_cells(tmp_path):
    path = tmp_path / "junk.vtu"
    path.write_text("this is not xml")
    with pytest.raises(so.MeshFormatError, match="junk.vtu"):
        so.read(path)
    import meshio

    quads = meshio.Mesh(np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0.0]]), [("quad", np.array([[0, 1, 2, 3]]))])
    meshio.write(tmp_path / "quad.vtu", quads)
    with pytest.raises(so.MeshFormatError, match="quad"):
        so.read(tmp_path / "quad.vtu")
    with pytest.raises(FileNotFoundError):
        so.read(tmp_path / "missing.vtu")


def test_medit_format_is_reachable_by_name(tmp_path):
    m = so.meshgen.box([0, 0, 0], [1, 1, 1], h=1.0)
    so.write(tmp_path / "cube.mesh", m, file_format="medit")
    back = so.read(tmp_path / "cube.mesh", file_format="medit")
    assert np.array_equal(back.cells(3), m.cells(3))
    assert so.io.formats() == {"morpho": [".mesh"]}
