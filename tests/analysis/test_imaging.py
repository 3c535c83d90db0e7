import numpy as np
import pytest

import shapeopt as so
from shapeopt_hydrogel.analysis import bead_disks, projection_image, voxelize

# Volume error of the voxel count: voxels are counted by their centres, so the error comes
# from the boundary layer of voxels only and mostly cancels; on a ball 64 voxels across it
# is ~1e-4 (measured), and we allow 0.5%.
VOLUME_TOLERANCE = 5e-3


def test_projection_integral_equals_the_gel_volume(ball):
    img = projection_image(ball, axis="z", resolution=64)
    volume = so.Volume().total(ball)
    assert img.image.sum() * img.voxel_volume == pytest.approx(volume, rel=VOLUME_TOLERANCE)
    assert img.volume == pytest.approx(volume, rel=VOLUME_TOLERANCE)
    np.testing.assert_allclose(img.thickness, img.image * img.voxel_size)


def test_projection_of_a_ball_is_radially_symmetric(ball):
    img = projection_image(ball, axis="z", resolution=64, bounds=([-1.1] * 3, [1.1] * 3))
    image = img.image.astype(float)
    assert image.shape == (64, 64)
    peak = image.max()
    # the image looks the same turned by 90 degrees and mirrored (up to the mesh's facets)
    for other in (np.rot90(image), image.T, image[::-1], image[:, ::-1]):
        assert np.abs(other - image).mean() < 0.03 * peak
    # and it is the thickness of a ball: 2 sqrt(R^2 - rho^2)
    left, right, bottom, top = img.extent
    centres_x = left + (np.arange(image.shape[1]) + 0.5) * img.voxel_size
    centres_y = bottom + (np.arange(image.shape[0]) + 0.5) * img.voxel_size
    rho = np.hypot(*np.meshgrid(centres_x, centres_y))
    expected = 2 * np.sqrt(np.clip(1 - rho**2, 0, None))
    inside = rho < 0.85
    assert np.abs(img.thickness[inside] - expected[inside]).mean() < 0.04
    assert np.all(img.image[rho > 1.05] == 0)


def test_projection_axes_and_extent(cube):
    m = cube(2)
    m = m.with_vertices(m.vertices * [2.0, 1.0, 0.5])  # a 2 x 1 x 0.5 box
    for axis, shape, thickness in (("z", (16, 32), 0.5), ("x", (8, 16), 2.0), ("y", (8, 32), 1.0)):
        img = projection_image(m, axis=axis, resolution=32, padding=0.0)
        assert img.image.shape == shape
        np.testing.assert_allclose(img.thickness, thickness, atol=1e-12)
        assert img.volume == pytest.approx(1.0, rel=1e-12)
    z = projection_image(m, axis="z", resolution=32, padding=0.0)
    assert z.extent == pytest.approx((0.0, 2.0, 0.0, 1.0))
    assert z.plane_axes == (0, 1)


def test_empty_region_gives_zeros(ball):
    img = projection_image(ball, axis="x", resolution=16, bounds=([3, 3, 3], [4, 4, 4]))
    assert img.image.shape == (16, 16)
    assert not img.image.any()


def test_voxel_grid_occupancy(ball):
    grid = voxelize(ball, resolution=40)
    centre = np.floor((0.0 - grid.origin) / grid.voxel_size).astype(int)
    assert grid.occupancy[tuple(centre)]
    assert not grid.occupancy[0, 0, 0]
    assert grid.volume == pytest.approx(so.Volume().total(ball), rel=0.01)
    assert np.all(grid.upper >= ball.vertices.max(axis=0))


def test_bead_disks_project_the_centres():
    xy, radii, depth = bead_disks([[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]], 0.7, axis="y")
    np.testing.assert_allclose(xy, [[1.0, 3.0], [4.0, 6.0]])
    np.testing.assert_allclose(radii, 0.7)
    np.testing.assert_allclose(depth, [2.0, 5.0])


def test_imaging_bad_input(ball, disk):
    with pytest.raises(so.MeshError, match="tetrahedral"):
        projection_image(disk)
    with pytest.raises(so.ParameterError, match="resolution"):
        projection_image(ball, resolution=0)
    with pytest.raises(so.ParameterError, match="bounds"):
        projection_image(ball, bounds=([0, 0, 0], [0, 1, 1]))
