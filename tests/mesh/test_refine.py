"""Uniform refinement: children tile their parent exactly, keep its orientation, and a ball
refined with its boundary projected converges to the ball (a nested family)."""

import numpy as np
import pytest

import shapeopt as so

TET = np.array([[0.0, 0, 0], [1, 0, 0], [0.2, 1.1, 0], [0.1, 0.3, 0.9]])


def test_a_tetrahedron_splits_into_eight_children_that_tile_it():
    mesh = so.Mesh(TET, np.array([[0, 1, 2, 3]]))
    r = so.meshgen.refine(mesh, details=True)
    fine = r.mesh
    assert fine.count(3) == 8 and fine.nv == 10
    assert np.array_equal(fine.vertices[:4], TET)  # coarse vertices keep their indices
    volumes = fine.signed_measures(3)
    assert np.all(volumes > 0)
    assert volumes.sum() == pytest.approx(mesh.signed_measures(3)[0], rel=1e-14)
    # the four corner children are the parent scaled by 1/2: an eighth of its volume each
    assert np.allclose(volumes[:4], mesh.signed_measures(3)[0] / 8)
    assert np.array_equal(r.parents[3], np.zeros(8, dtype=int))
    # the midpoints are the edges' midpoints
    assert np.allclose(fine.vertices[4:], 0.5 * (TET[r.edges[:, 0]] + TET[r.edges[:, 1]]))


def test_refinement_keeps_a_mesh_conforming_and_oriented():
    mesh = so.meshgen.ball(1.0, h=0.5)
    fine = so.meshgen.refine(mesh)
    assert fine.count(3) == 8 * mesh.count(3)
    assert fine.nv == mesh.nv + mesh.count(1)
    assert np.all(fine.signed_measures(3) > 0)
    assert so.Volume().total(fine) == pytest.approx(so.Volume().total(mesh), rel=1e-12)  # no projection
    # conforming: every interior face is shared by exactly two tetrahedra, so the boundary
    # is the coarse boundary split in four
    assert fine.boundary(2).size == 4 * mesh.boundary(2).size
    assert fine.count(1) == 2 * mesh.count(1) + 3 * mesh.count(2) + mesh.count(3)


def test_parents_contain_their_children():
    mesh = so.meshgen.ball(1.0, h=0.5, seed=3)
    r = so.meshgen.refine(mesh, details=True)
    centroids = r.mesh.vertices[r.mesh.cells(3)].mean(axis=1)
    X = mesh.vertices[mesh.cells(3)][r.parents[3]]
    # barycentric coordinates of each child's centroid in its parent are all positive
    T = np.transpose(X[:, 1:] - X[:, :1], (0, 2, 1))
    lam = np.linalg.solve(T, (centroids - X[:, 0])[..., None])[..., 0]
    assert np.all(lam > 0) and np.all(lam.sum(axis=1) < 1)


def test_triangles_and_edges_refine_with_their_area_and_length():
    disk = so.meshgen.ball(1.0, h=0.3, dim=2)
    fine = so.meshgen.refine(disk, times=2)
    assert fine.count(2) == 16 * disk.count(2)
    assert so.Area().total(fine) == pytest.approx(so.Area().total(disk), rel=1e-12)
    loop = so.meshgen.circle(1.0, n=12)
    assert so.meshgen.refine(loop).count(1) == 24
    assert so.Length().total(so.meshgen.refine(loop)) == pytest.approx(so.Length().total(loop), rel=1e-12)


def test_a_projected_sphere_converges_to_the_sphere():
    sphere = so.meshgen.sphere(1.0, h=0.6)
    errors = []
    for times in (0, 1, 2):
        m = so.meshgen.refine(sphere, project=so.meshgen.onto_sphere(1.0), times=times)
        assert np.allclose(np.linalg.norm(m.vertices, axis=1), 1.0, atol=1e-14)
        errors.append(abs(so.Area().total(m) / (4 * np.pi) - 1))
    # second order: each halving divides the area error by about four
    assert errors[1] / errors[0] == pytest.approx(0.25, abs=0.05)
    assert errors[2] / errors[1] == pytest.approx(0.25, abs=0.05)


def test_nested_balls_converge_to_the_ball_at_second_order():
    meshes = so.meshgen.nested_balls(1.0, h=0.5, levels=3)
    errors = [abs(so.Volume().total(m) / (4 / 3 * np.pi) - 1) for m in meshes]
    assert errors[1] / errors[0] == pytest.approx(0.25, abs=0.04)
    assert errors[2] / errors[1] == pytest.approx(0.25, abs=0.04)
    for coarse, fine in zip(meshes, meshes[1:]):
        assert np.array_equal(fine.vertices[: coarse.nv], coarse.vertices)
        boundary = fine.boundary(0)
        assert np.allclose(np.linalg.norm(fine.vertices[boundary], axis=1), 1.0, atol=1e-14)
        assert np.all(fine.signed_measures(3) > 0)
        # quality is about inherited (the octahedra's shortest-diagonal split and the
        # projection of the boundary distort the children a little, level after level)
        assert so.meshgen.quality(fine).min_angle >= 0.85 * so.meshgen.quality(meshes[0]).min_angle


def test_refine_explains_bad_input():
    with pytest.raises(so.MeshError, match="needs a Mesh"):
        so.meshgen.refine(np.zeros((3, 3)))
    with pytest.raises(so.MeshError, match="times must be >= 0"):
        so.meshgen.refine(so.meshgen.ball(1.0, h=0.6), times=-1)
    with pytest.raises(so.MeshError, match="with elements"):
        so.meshgen.refine(so.Mesh(np.zeros((2, 3))))
    with pytest.raises(so.MeshError, match="finite points"):
        so.meshgen.refine(so.meshgen.ball(1.0, h=0.6), project=lambda x: x[:1])
    with pytest.raises(so.ParameterError, match="levels"):
        so.meshgen.nested_balls(1.0, levels=0)
