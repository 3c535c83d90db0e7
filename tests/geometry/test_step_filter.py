"""No step carries a face across an obstacle: the sweep test of one straight step, and every
method kept from crossing by it."""

import numpy as np
import pytest

import shapeopt as so
from shapeopt.constraints.crossing import held_simplices
from shapeopt.geometry.sweep import CROSSING_MARGIN, end_allowance, sagitta, step_crossing
from shapeopt_hydrogel import ScalarPotential
from shapeopt_hydrogel.obstacles import Beads, Plane, Sphere

TRIANGLE = np.array([[-1.0, -1.0, 0.5], [1.5, -0.5, 0.5], [-0.3, 1.4, 0.5]])
FACE = np.array([[0, 1, 2]])


def _brute_force_depth(obstacle, start, end, samples=201, lattice=40):
    """The deepest any sampled point of the moving triangle goes into the obstacle."""
    t = np.linspace(0.0, 1.0, samples)
    i, j = np.meshgrid(np.arange(lattice + 1), np.arange(lattice + 1))
    keep = i + j <= lattice
    lam = np.c_[i[keep], j[keep], lattice - i[keep] - j[keep]] / lattice
    X = start[None] + t[:, None, None] * (end - start)[None]  # (samples, 3, 3)
    points = np.einsum("pk,tkd->tpd", lam, X).reshape(-1, 3)
    return float(-obstacle.signed_distance(points).min())


def test_a_triangle_swept_through_a_small_sphere_is_caught_where_its_vertices_miss_it():
    sphere = Sphere([0.0, 0.0, 0.0], 0.1)
    end = TRIANGLE - [0.0, 0.0, 1.0]
    assert 0.08 < _brute_force_depth(sphere, TRIANGLE, end) <= 0.1  # the face passes through the centre
    crossing = step_crossing(sphere, FACE, TRIANGLE, end, size=3.0)
    assert crossing is not None and crossing.feature == 0
    # the first fraction at which the face is the margin deep: the plane z = 0.5 - t reaches
    # the sphere's top at t = 0.4
    assert crossing.fraction == pytest.approx(0.4 + CROSSING_MARGIN * 0.1, abs=1e-4)
    assert crossing.depth >= CROSSING_MARGIN * 0.1
    # its vertices alone never come near the sphere: vertex-only contact misses the crossing
    assert step_crossing(sphere, FACE.T, TRIANGLE, end, size=3.0) is None
    # the same crossing through a packing, whose other bead is far away
    beads = Beads([[0.0, 0.0, 0.0], [5.0, 5.0, 5.0]], 0.1)
    through = step_crossing(beads, FACE, TRIANGLE, end, size=3.0)
    assert through is not None and through.part == 0


def test_a_step_that_stops_short_or_slides_is_not_a_crossing():
    sphere = Sphere([0.0, 0.0, 0.0], 0.1)
    assert step_crossing(sphere, FACE, TRIANGLE, TRIANGLE - [0.0, 0.0, 0.3], size=3.0) is None  # stops short
    # a small triangle lying on the sphere's top, slid along it: its straight path dips by a
    # chord's sagitta, not through
    small = np.array([[0.0, 0.0, 0.1], [0.01, 0.0, 0.1], [0.0, 0.01, 0.1]])
    turned = small.copy()
    angle = 0.05
    rotation = np.array([[np.cos(angle), 0, np.sin(angle)], [0, 1, 0], [-np.sin(angle), 0, np.cos(angle)]])
    turned = small @ rotation.T
    assert _brute_force_depth(sphere, small, turned) > 0  # the path does dip into the sphere
    assert step_crossing(sphere, FACE, small, turned, size=1.0) is None


def test_a_plane_is_crossed_only_by_a_step_that_ends_behind_it():
    plane = Plane((0.0, 0.0, 1.0), 0.0)
    assert step_crossing(plane, FACE, TRIANGLE, TRIANGLE - [0.0, 0.0, 0.4], size=3.0) is None
    behind = step_crossing(plane, FACE, TRIANGLE, TRIANGLE - [0.0, 0.0, 0.6], size=3.0)
    assert behind is not None and behind.fraction == pytest.approx((0.5 + CROSSING_MARGIN * 3.0) / 0.6, abs=1e-6)


def test_the_sagitta_and_the_end_allowance_are_the_chord_errors():
    assert sagitta(1.0, np.array([0.0, 1.0, 2.0, 5.0])) == pytest.approx([0.0, 1 - np.sqrt(0.75), 1.0, 1.0])
    assert sagitta(np.inf, np.array([3.0]))[0] == 0.0
    sphere = Sphere([0.0, 0.0, 0.0], 1.0)
    face = np.array([[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]])
    rho = np.sqrt(2.0 / 3.0)  # the circumradius of the face
    assert end_allowance(sphere, face, "vertices")[0] == pytest.approx(1.05 * (1 - np.sqrt(1 - rho ** 2)))
    assert end_allowance(sphere, face, "surface")[0] == 0.0


def test_the_held_simplices_are_the_boundary_faces_of_the_selection():
    ball = so.meshgen.ball(1.0, h=0.6)
    faces = held_simplices(ball, None)
    assert faces.shape == (len(ball.boundary(2)), 3)
    assert held_simplices(ball, so.Selection(ball, boundary=True)).shape == faces.shape
    cloud = so.Mesh(np.eye(3))
    assert held_simplices(cloud, None).shape == (3, 1)


def _triangle_falling_onto(obstacle_constraint):
    """A large triangle pulled down onto a small sphere that lies under its middle, far from
    its vertices; its vertices are held outside the sphere and nothing else."""
    mesh = so.Mesh(TRIANGLE.copy(), FACE)
    problem = so.OptimizationProblem(mesh)
    problem.add_energy(ScalarPotential(lambda x, y, z: z, lambda x, y, z: [0 * x, 0 * y, 1 + 0 * z],
                                       lambda x, y, z: np.zeros((np.size(x), 3, 3))))
    problem.add_constraint(obstacle_constraint)
    return mesh, problem


@pytest.mark.parametrize("method", ["relax", "linesearch", "conjugate_gradient", "lbfgs"])
def test_no_method_carries_a_face_through_a_sphere_its_vertices_never_touch(method):
    sphere = Sphere([0.0, 0.0, 0.0], 0.1)
    mesh, problem = _triangle_falling_onto(sphere.constraint())
    opt = so.ShapeOptimizer(problem, mesh)
    deepest = []
    result = opt.minimize(method, 40, quiet=True, stepsize=0.3,
                          callback=lambda state: deepest.append(-sphere.proximity(mesh.vertices[None]).distance[0]))
    # the face came down onto the sphere and stayed on its top: never through it
    assert deepest and max(deepest) <= CROSSING_MARGIN * 0.1 * 1.01
    assert mesh.vertices[:, 2].min() > 0.09
    # a face resting on a sphere by its middle, its vertices free: not an equilibrium the
    # vertex constraint holds; the geometric check says the face reaches into the sphere
    assert not result.converged


def test_a_point_through_a_level_set_of_unknown_curvature_is_caught():
    # a level set's curvature is unknown: no chord bound rules its points out, they are searched
    sphere = ScalarPotential(lambda x, y, z: x ** 2 + y ** 2 + z ** 2 - 0.25)
    assert sphere.curvature_radius is None
    start = np.array([[0.0, 0.0, 1.0]])
    crossing = step_crossing(sphere, np.array([[0]]), start, -start, size=2.0)
    assert crossing is not None and crossing.fraction == pytest.approx(0.25 + CROSSING_MARGIN * 2.0 / 2.0, abs=1e-4)
    assert step_crossing(sphere, np.array([[0]]), start, 0.6 * start, size=2.0) is None  # stops outside


def test_a_face_through_a_level_set_declared_convex_is_searched_and_caught():
    # a generic level set certifies nothing over a face: its faces are not searched, and the
    # filter says so; declared convex, its faces' distances are bounded and the face is caught
    import warnings

    def ball(**kw):
        return ScalarPotential(lambda x, y, z: (x ** 2 + y ** 2 + z ** 2) / 0.01 - 1, **kw)

    end = TRIANGLE - [0.0, 0.0, 1.0]  # the face sweeps through the ball's centre; its vertices miss it
    with pytest.warns(so.ShapeOptWarning, match="not known to be convex"):
        assert step_crossing(ball(), FACE, TRIANGLE, end, size=3.0) is None
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        crossing = step_crossing(ball(convex=True), FACE, TRIANGLE, end, size=3.0)
    assert crossing is not None and crossing.fraction == pytest.approx(0.4 + CROSSING_MARGIN * 3.0, abs=1e-3)
    assert crossing.fraction < 0.5  # before the face reaches the centre
    with pytest.raises(so.ParameterError, match="convex must be True or False"):
        ball(convex="yes")


def test_the_start_distances_are_measured_once_per_start(monkeypatch):
    """Against an obstacle of converged distances a face's least distance is a minimization:
    trials of one line search share their start, which is measured once; a new start is
    measured afresh, and the answers are the same as without keeping them."""
    from shapeopt.geometry import sweep
    from shapeopt_hydrogel.obstacles import Superellipsoid

    obstacle = Superellipsoid([0.0, 0.0, 0.0], [1.0, 0.8, 0.6], n=4)
    assert not obstacle.exact and obstacle.n_parts == 1
    ball = so.meshgen.ball(radius=0.5, h=0.3)
    surface = ball.with_vertices(ball.vertices + [0.0, 0.0, 1.15])  # just above the top
    cells = held_simplices(surface, None)
    start = surface.vertices
    measured = []
    proximity = type(obstacle).proximity

    def counting(self, simplices, part=None, start=None):
        measured.append(simplices.shape[0])
        return proximity(self, simplices, part, start)

    monkeypatch.setattr(type(obstacle), "proximity", counting)
    ends = [start - [0.0, 0.0, d] for d in (0.3, 0.15, 0.075)]  # a line search's halvings
    first = [step_crossing(obstacle, cells, start, end, size=1.0) for end in ends]
    kept = list(measured)
    measured.clear()
    sweep._start_distances.key = None  # forget the start: every trial measures it again
    fresh = []
    for end in ends:
        sweep._start_distances.key = None
        fresh.append(step_crossing(obstacle, cells, start, end, size=1.0))
    assert [c and (c.feature, round(c.fraction, 12)) for c in first] == \
        [c and (c.feature, round(c.fraction, 12)) for c in fresh]
    assert sum(kept) < sum(measured)  # the start's faces were minimized once, not per trial
    assert first[0] is not None  # the deepest trial reaches into the obstacle


def test_a_steps_end_measured_from_where_its_start_was_attained_crosses_where_a_cold_measure_does(monkeypatch):
    """Against a convex obstacle of converged distances the end of a step is minimized from
    the start's attaining points (every local minimum of a face's convex signed distance is
    the least one): sliding, sinking and rising steps find the crossings, and the fractions,
    that minimizations from scratch find."""
    from shapeopt.geometry import sweep
    from shapeopt_hydrogel.obstacles import Superellipsoid

    obstacle = Superellipsoid([0.0, 0.0, 0.0], [1.0, 0.8, 0.6], n=4)
    ball = so.meshgen.ball(radius=0.5, h=0.3)
    start = ball.vertices + [0.1, -0.05, 1.12]  # the lowest faces just above the top
    cells = held_simplices(ball, None)
    rng = np.random.default_rng(7)
    moves = [[0.0, 0.0, -d] for d in (0.3, 0.1, 0.02)] + [[0.4, 0.2, -0.02], [-0.3, 0.1, 0.05]]
    ends = [start + move + 0.003 * rng.standard_normal(start.shape) for move in moves]

    def crossings():
        out = []
        for end in ends:
            sweep._start_distances.key = None
            c = step_crossing(obstacle, cells, start, end, size=1.0)
            out.append(c and (c.feature, round(c.fraction, 9)))
        return out

    warm = crossings()
    proximity = type(obstacle).proximity
    monkeypatch.setattr(type(obstacle), "proximity", lambda self, X, part=None, start=None: proximity(self, X, part))
    cold = crossings()
    assert warm == cold
    assert sum(c is not None for c in warm) >= 2 and any(c is None for c in warm)  # both kinds of step
