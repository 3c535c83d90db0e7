"""so.meshgen: analytic measures, element quality, orientation, determinism."""

import math
import subprocess
import sys

import numpy as np
import pytest

import shapeopt as so
from shapeopt.mesh.quality import radius_ratios

BALLS = {}


def _ball(h):
    if h not in BALLS:
        BALLS[h] = so.meshgen.ball(1.0, h)
    return BALLS[h]


def _assert_clean(mesh):
    """No unused vertex, every top-dimensional element positively oriented."""
    top = mesh.max_grade
    assert np.array_equal(np.unique(mesh.cells(top)), np.arange(mesh.nv))
    if top == mesh.dim:
        assert (mesh.signed_measures() > 0).all()


@pytest.mark.parametrize("h", [0.3, 0.2, 0.1])
def test_ball_quality_volume_and_boundary(h):
    m = _ball(h)
    assert m.dim == 3 and m.max_grade == 3
    assert radius_ratios(m).min() >= 0.1
    assert so.Volume().total(m) == pytest.approx(4.0 / 3.0 * math.pi, rel=0.02)
    radii = np.linalg.norm(m.vertices[m.boundary(0)], axis=1)
    assert np.abs(radii - 1.0).max() < 1e-12
    interior = np.setdiff1d(np.arange(m.nv), m.boundary(0))
    assert np.linalg.norm(m.vertices[interior], axis=1).max() < 1.0
    _assert_clean(m)


def test_ball_converges_and_refines():
    errors = [abs(so.Volume().total(_ball(h)) / (4 / 3 * math.pi) - 1) for h in (0.2, 0.1)]
    assert errors[1] < errors[0] / 2
    assert _ball(0.1).count(3) > 4 * _ball(0.2).count(3)


def test_ball_radius_center_and_uniform_surface():
    m = so.meshgen.ball(2.0, h=0.6, center=[1.0, -1.0, 0.5])
    radii = np.linalg.norm(m.vertices[m.boundary(0)] - [1.0, -1.0, 0.5], axis=1)
    assert np.abs(radii - 2.0).max() < 1e-12
    uniform = so.meshgen.ball(1.0, h=0.3, surface_h=0.3)
    graded = _ball(0.3)
    # the default resolves the surface finer than h, which is what buys the volume
    assert uniform.boundary(2).size < graded.boundary(2).size
    assert so.Volume().total(uniform) < so.Volume().total(graded)


def test_ball_is_deterministic():
    a = so.meshgen.ball(1.0, h=0.4)
    b = so.meshgen.ball(1.0, h=0.4)
    assert np.array_equal(a.vertices, b.vertices)
    assert np.array_equal(a.cells(3), b.cells(3))


@pytest.mark.parametrize("h", [0.2, 0.1, 0.05])
def test_disk_area_and_perimeter(h):
    m = so.meshgen.ball(1.0, h, dim=2)
    assert m.dim == 2 and m.max_grade == 2
    # inscribed polygon with n = ceil(2 pi / h) sides: exact formulas
    n = math.ceil(2 * math.pi / h)
    assert so.Area().total(m) == pytest.approx(0.5 * n * math.sin(2 * math.pi / n), rel=1e-12)
    assert so.Area().total(m) == pytest.approx(math.pi, rel=h * h)
    rim = m.cells(1)[m.boundary(1)]
    perimeter = np.linalg.norm(m.vertices[rim[:, 0]] - m.vertices[rim[:, 1]], axis=1).sum()
    assert perimeter == pytest.approx(2 * math.pi, rel=h * h)
    assert radius_ratios(m).min() > 0.5
    _assert_clean(m)


def test_interval_exact():
    m = so.meshgen.ball(1.5, h=0.2, dim=1, center=[2.0])
    assert m.dim == 1
    assert so.Length().total(m) == pytest.approx(3.0, abs=1e-14)
    assert m.vertices.min() == 0.5 and m.vertices.max() == 3.5
    assert m.count(1) == 15
    _assert_clean(m)


@pytest.mark.parametrize("h", [0.3, 0.15, 0.08])
def test_sphere_area_converges(h):
    m = so.meshgen.sphere(1.0, h)
    assert m.dim == 3 and m.max_grade == 2
    assert np.abs(np.linalg.norm(m.vertices, axis=1) - 1).max() < 1e-12
    assert so.Area().total(m) == pytest.approx(4 * math.pi, rel=0.3 * h * h)
    assert so.meshgen.quality(m).min_radius_ratio > 0.5
    # closed surface with outward normals: the enclosed volume is positive and each edge
    # is shared by exactly two triangles
    X = m.vertices[m.cells(2)]
    enclosed = np.einsum("ij,ij->i", X[:, 0], np.cross(X[:, 1], X[:, 2])).sum() / 6
    assert enclosed > 0.9 * 4 / 3 * math.pi
    assert np.all(np.asarray(m.incidence(1, 2).sum(axis=1)).ravel() == 2)


@pytest.mark.parametrize(
    "lower, upper, h, count",
    [([0.0], [2.0], 0.3, 7), ([0.0, -1.0], [2.0, 1.0], 0.5, 32), ([0, 0, 0], [1.0, 2.0, 0.5], 0.5, 48)],
)
def test_box_exact(lower, upper, h, count):
    m = so.meshgen.box(lower, upper, h)
    dim = len(lower)
    assert m.dim == dim and m.max_grade == dim
    assert m.count(dim) == count
    exact = float(np.prod(np.subtract(upper, lower)))
    measure = {1: so.Length(), 2: so.Area(), 3: so.Volume()}[dim]
    assert measure.total(m) == pytest.approx(exact, rel=1e-13)
    np.testing.assert_allclose(m.bounding_box()[0], lower)
    _assert_clean(m)


def test_line_and_circle():
    m = so.meshgen.line([0.0, 0.0, 0.0], [1.0, 2.0, 2.0], h=0.4)
    assert m.count(1) == 8
    assert so.Length().total(m) == pytest.approx(3.0, rel=1e-14)
    loop = so.meshgen.circle(2.0, n=12)
    assert loop.count(1) == 12 and loop.nv == 12
    assert so.Length().total(loop) == pytest.approx(12 * 2 * 2.0 * math.sin(math.pi / 12), rel=1e-14)
    fine = so.meshgen.circle(1.0, h=0.1)
    edge = np.linalg.norm(np.diff(fine.vertices[fine.cells(1)], axis=1), axis=-1)
    assert edge.max() <= 0.1 + 1e-12
    # a closed loop has no boundary vertices
    assert np.all(np.asarray(fine.incidence(0, 1).sum(axis=1)).ravel() == 2)


def test_levelset_annulus_2d():
    def annulus(x):
        r = np.hypot(x[:, 0], x[:, 1])
        return np.minimum(1.0 - r, r - 0.5)

    m = so.meshgen.from_levelset(annulus, [[-1, -1], [1, 1]], h=0.1)
    assert so.Area().total(m) == pytest.approx(0.75 * math.pi, rel=0.01)
    radii = np.hypot(*m.vertices[m.boundary(0)].T)
    assert np.minimum(np.abs(radii - 1.0), np.abs(radii - 0.5)).max() < 1e-10
    assert radius_ratios(m).min() > 0.3
    _assert_clean(m)


def test_levelset_ellipsoid_3d():
    axes = np.array([1.0, 0.6, 0.5])

    def ellipsoid(x):
        return 1.0 - np.sum((x / axes) ** 2, axis=1)

    m = so.meshgen.from_levelset(ellipsoid, [-1.1 * axes, 1.1 * axes], h=0.15)
    assert so.Volume().total(m) == pytest.approx(4 / 3 * math.pi * axes.prod(), rel=0.05)
    assert np.abs(ellipsoid(m.vertices[m.boundary(0)])).max() < 1e-10
    assert radius_ratios(m).min() >= 0.1
    _assert_clean(m)
    again = so.meshgen.from_levelset(ellipsoid, [-1.1 * axes, 1.1 * axes], h=0.15)
    assert np.array_equal(again.cells(3), m.cells(3))


def test_levelset_1d_pieces():
    m = so.meshgen.from_levelset(lambda x: np.cos(3 * x[:, 0]), [[-2.0], [2.0]], h=0.1)
    # cos(3x) > 0 on (-pi/6, pi/6) and on [-2, -pi/2) and (pi/2, 2]
    assert so.Length().total(m) == pytest.approx(math.pi / 3 + 2 * (2 - math.pi / 2), abs=1e-12)
    assert m.count(1) == 5 + 11 + 5  # pieces of length 0.43, 1.05, 0.43 at h = 0.1


def test_bad_arguments():
    with pytest.raises(so.ParameterError, match="h must be"):
        so.meshgen.ball(1.0, h=0.0)
    with pytest.raises(so.ParameterError, match="dim must be"):
        so.meshgen.ball(1.0, h=0.3, dim=4)
    with pytest.raises(so.ParameterError, match="exceed"):
        so.meshgen.box([0, 0], [1, -1], 0.1)
    with pytest.raises(so.ParameterError, match="exactly one"):
        so.meshgen.line([0, 0], [1, 1])
    with pytest.raises(so.ParameterError, match="n values"):
        so.meshgen.from_levelset(lambda x: 1.0, [[0, 0], [1, 1]], 0.3)
    with pytest.raises(so.MeshError, match="sign of f"):
        so.meshgen.from_levelset(lambda x: -np.ones(len(x)), [[0, 0], [1, 1]], 0.3)


# -- graded balls (size=) -------------------------------------------------------------------
TOP = np.array([[0.0, 0.0, 1.0]])
_GRADED = {}


def _graded():
    """A ball fine (0.08) within 0.25 of its north pole, 0.4 in the interior."""
    if not _GRADED:
        size = so.meshgen.point_sizing(TOP, near=0.08, far=0.4, radius=0.25)
        _GRADED["mesh"] = so.meshgen.ball(1.0, h=0.4, size=size)
    return _GRADED["mesh"]


def _edge_lengths_and_midpoints(mesh):
    edges = mesh.cells(1)
    X = mesh.vertices[edges]
    return np.linalg.norm(X[:, 1] - X[:, 0], axis=1), X.mean(axis=1)


def test_graded_ball_is_fine_where_asked_and_coarse_inside():
    m = _graded()
    lengths, mid = _edge_lengths_and_midpoints(m)
    near = np.linalg.norm(mid - TOP, axis=1) < 0.25
    core = (np.linalg.norm(mid, axis=1) < 0.5) & (mid[:, 2] < 0.0)  # beyond the grading's reach
    far_surface = mid[:, 2] < -0.5
    assert near.sum() > 100 and core.sum() > 20
    # the asked-for lengths, to within what the relaxation's spring rest lengths allow
    assert 0.06 < np.median(lengths[near]) < 0.12
    assert np.median(lengths[core]) > 0.3
    assert np.median(lengths[core]) > 3 * np.median(lengths[near])
    # elsewhere on the surface the ungraded ball's surface edge (min(h, 0.18 R))
    assert 0.14 < np.median(lengths[far_surface & (np.linalg.norm(mid, axis=1) > 0.95)]) < 0.26


def test_graded_ball_is_closed_oriented_and_well_shaped():
    m = _graded()
    _assert_clean(m)
    # closed: every edge of the boundary surface borders exactly two boundary triangles
    faces = m.cells(2)[m.boundary(2)]
    pairs = np.sort(faces[:, [[0, 1], [1, 2], [0, 2]]].reshape(-1, 2), axis=1)
    _, counts = np.unique(pairs, axis=0, return_counts=True)
    assert np.all(counts == 2)
    radii = np.linalg.norm(m.vertices[m.boundary(0)], axis=1)
    assert np.abs(radii - 1.0).max() < 1e-12
    assert so.Volume().total(m) == pytest.approx(4.0 / 3.0 * math.pi, rel=0.02)
    # as well shaped as the ungraded ball of the same h (min dihedral 8.0 deg, radius ratio 0.226)
    q, uniform = so.meshgen.quality(m), so.meshgen.quality(so.meshgen.ball(1.0, h=0.4, surface_h=0.24))
    assert q.min_radius_ratio >= 0.19 and q.min_angle > 0.75 * uniform.min_angle
    assert q.mean_radius_ratio > 0.95 * uniform.mean_radius_ratio
    assert q.n_elements > 2 * uniform.n_elements


def test_graded_ball_is_deterministic_and_ungraded_without_size():
    size = so.meshgen.point_sizing(TOP, near=0.15, far=0.4, radius=0.2)
    a = so.meshgen.ball(1.0, h=0.4, size=size)
    b = so.meshgen.ball(1.0, h=0.4, size=size)
    assert np.array_equal(a.vertices, b.vertices) and np.array_equal(a.cells(3), b.cells(3))
    plain, none = so.meshgen.ball(1.0, h=0.4), so.meshgen.ball(1.0, h=0.4, size=None)
    assert np.array_equal(plain.vertices, none.vertices) and np.array_equal(plain.cells(3), none.cells(3))


def test_graded_ball_follows_center_and_radius():
    center = np.array([1.0, -2.0, 0.5])
    size = so.meshgen.point_sizing([center + [0.0, 0.0, 2.0]], near=0.2, far=0.8, radius=0.4)
    m = so.meshgen.ball(2.0, h=0.8, center=center, size=size)
    lengths, mid = _edge_lengths_and_midpoints(m)
    near = np.linalg.norm(mid - (center + [0.0, 0.0, 2.0]), axis=1) < 0.4
    assert near.sum() > 20 and np.median(lengths[near]) < 0.3
    assert so.Volume().total(m) == pytest.approx(4.0 / 3.0 * math.pi * 8.0, rel=0.02)


def test_point_sizing_values():
    size = so.meshgen.point_sizing([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0]], near=0.1, far=0.5, radius=0.2, grading=0.5)
    x = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 0.7], [1.0, 0.0, 0.1], [-1.0, 0.0, 0.0]])
    assert np.allclose(size(x), [0.1, 0.15, 0.1, 0.5])


def test_graded_ball_bad_arguments():
    with pytest.raises(so.ParameterError, match="n edge lengths"):
        so.meshgen.ball(1.0, h=0.4, size=lambda x: 0.1)
    with pytest.raises(so.ParameterError, match="positive finite edge lengths"):
        so.meshgen.ball(1.0, h=0.4, size=lambda x: np.where(x[:, 2] > 0.9, -1.0, 0.3))
    with pytest.raises(so.ParameterError, match="3D balls only"):
        so.meshgen.ball(1.0, h=0.4, dim=2, size=lambda x: np.full(len(x), 0.1))
    with pytest.raises(so.ParameterError, match="more than"):
        so.meshgen.ball(1.0, h=0.4, size=lambda x: np.full(len(x), 0.02))
    with pytest.raises(so.ParameterError, match="near .* must not exceed far"):
        so.meshgen.point_sizing(TOP, near=0.5, far=0.1)
    with pytest.raises(so.ParameterError, match="grading"):
        so.meshgen.point_sizing(TOP, near=0.1, far=0.5, grading=2.0)
    with pytest.raises(so.ParameterError, match="points"):
        so.meshgen.point_sizing(np.zeros((0, 3)), near=0.1, far=0.5)


@pytest.mark.parametrize("kwargs, nv, tets, volume", [
    (dict(h=0.2), 1032, 4833, 4.136021039491135),  # the study's default mesh
    (dict(h=0.4, surface_h=0.24), 373, 1390, 4.095275424260401),  # --quality draft
    (dict(h=0.4, size="graded"), 781, 3299, 4.135654526304432),  # a graded ball
])
def test_generated_balls_are_reproduced_exactly(kwargs, nv, tets, volume):
    # every published number of the study was measured on these meshes: a change in the
    # generator (its surface relaxation, say) must show here, not as a drifting c
    if kwargs.get("size") == "graded":
        kwargs = dict(kwargs, size=so.meshgen.point_sizing([[0.0, 0.0, 1.0]], 0.15, 0.4, 0.5))
    mesh = so.meshgen.ball(1.0, **kwargs)
    assert (mesh.nv, mesh.count(3)) == (nv, tets)
    assert float(mesh.measures(3).sum()) == pytest.approx(volume, rel=1e-12)
    assert abs(volume - 4.0 * np.pi / 3.0) < 0.1  # and it is a unit ball


def test_meshgen_is_loaded_on_first_use_with_its_public_names():
    code = ("import sys, shapeopt as so; before = 'shapeopt.meshgen' in sys.modules or 'scipy.spatial' in sys.modules; "
            "so.meshgen.ball; print(before, 'shapeopt.meshgen' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "True"]
    public = {"ball", "nested_balls", "onto_sphere", "point_sizing", "sphere", "box", "line", "circle",
              "from_levelset", "refine", "Refinement", "quality", "radius_ratios", "min_angles", "MeshQuality"}
    assert set(so.meshgen.__all__) == public
    assert all(callable(getattr(so.meshgen, name)) for name in public)
    assert so.meshgen.radius_ratios is radius_ratios  # the quality and refinement functions of shapeopt.mesh
