"""LineIntegral, AreaIntegral, VolumeIntegral: values, derivatives, fields, warnings."""

import warnings

import numpy as np
import pytest
import sympy as sp

import shapeopt as so
from shapeopt.errors import FunctionalError, ParameterError, ShapeOptWarning
from shapeopt.testing import random_perturbation

x, y, z = sp.symbols("x y z")


def grid_mesh(n, dim):
    """The unit square (dim 2) or cube (dim 3) with n cells per side (so.meshgen.box)."""
    return so.meshgen.box([0.0] * dim, [1.0] * dim, 1.0 / n)


def disk_mesh(rings):
    """Unit disk: concentric rings of points (6 r points on ring r), Delaunay triangulated."""
    from scipy.spatial import Delaunay

    pts = [np.zeros((1, 2))]
    for r in range(1, rings + 1):
        t = np.linspace(0, 2 * np.pi, 6 * r, endpoint=False) + 0.1 * r
        pts.append(r / rings * np.stack([np.cos(t), np.sin(t)], axis=1))
    P = np.concatenate(pts)
    return so.Mesh(P, Delaunay(P).simplices)


def segment_mesh(a, b, n):
    """A polyline of n edges from a to b."""
    t = np.linspace(0, 1, n + 1)[:, None]
    V = (1 - t) * np.asarray(a, float) + t * np.asarray(b, float)
    return so.Mesh(V, np.stack([np.arange(n), np.arange(1, n + 1)], axis=1))


# -- values ----------------------------------------------------------------------------

def test_polynomials_are_integrated_exactly_over_square_and_cube():
    square = grid_mesh(3, 2)
    cube = grid_mesh(2, 3)
    assert so.AreaIntegral(x**2).total(square) == pytest.approx(1 / 3, rel=1e-13)
    assert so.AreaIntegral(lambda X: X[:, 0] ** 2).total(square) == pytest.approx(1 / 3, rel=1e-13)
    assert so.AreaIntegral(x**2 * y**3, order=5).total(square) == pytest.approx(1 / 12, rel=1e-13)
    assert so.VolumeIntegral(x**2).total(cube) == pytest.approx(1 / 3, rel=1e-13)
    assert so.VolumeIntegral(x**2 * y * z**3, order=6).total(cube) == pytest.approx(1 / 24, rel=1e-13)
    # a constant integrand is the measure
    assert so.VolumeIntegral(2).total(cube) == pytest.approx(2.0, rel=1e-13)
    assert so.AreaIntegral("3").total(square) == pytest.approx(3.0, rel=1e-13)


def test_too_low_order_is_not_exact():
    # degree 6 with an order-2 rule on one coarse mesh must miss: the exactness test can fail
    square = grid_mesh(1, 2)
    assert so.AreaIntegral(x**6, order=2).total(square) != pytest.approx(1 / 7, rel=1e-6)
    assert so.AreaIntegral(x**6, order=6).total(square) == pytest.approx(1 / 7, rel=1e-13)


def test_line_integral_along_a_segment():
    # f = x*y along (0,0)->(2,1): x = 2t, y = t, ds = sqrt(5) dt -> 2 sqrt(5)/3
    line = segment_mesh((0, 0), (2, 1), 4)
    assert so.LineIntegral(x * y).total(line) == pytest.approx(2 * np.sqrt(5) / 3, rel=1e-13)
    assert so.LineIntegral(lambda X: X[:, 0] * X[:, 1]).total(line) == pytest.approx(2 * np.sqrt(5) / 3, rel=1e-13)
    # a non-polynomial in 3D: exp(x) along the x axis from 0 to 1 is e - 1
    axis = segment_mesh((0, 0, 0), (1, 0, 0), 3)
    assert so.LineIntegral(sp.exp(x), order=10).total(axis) == pytest.approx(np.e - 1, rel=1e-12)
    # and in 1D
    interval = segment_mesh((0,), (np.pi,), 5)
    assert so.LineIntegral(sp.sin(x), order=10).total(interval) == pytest.approx(2.0, rel=1e-10)


def test_area_integral_over_a_disk_converges():
    # integral of x^2 + y^2 over the unit disk is pi/2; the polygonal boundary gives O(h^2)
    errors = []
    for rings in (4, 8, 16):
        value = so.AreaIntegral(x**2 + y**2).total(disk_mesh(rings))
        errors.append(abs(value - np.pi / 2))
    assert errors[0] > errors[1] > errors[2]
    assert errors[2] < errors[0] / 10  # second order: 4x finer gives ~16x smaller
    assert errors[2] / (np.pi / 2) < 5e-3


def test_integrand_per_element_and_selection():
    square = grid_mesh(2, 2)
    fn = so.AreaIntegral(x)
    per_element = fn.integrand(square)
    X = square.vertices[square.cells(2)]
    assert np.allclose(per_element, square.measures(2) * X[:, :, 0].mean(axis=1))
    right = so.Selection(square, lambda p: p[:, 0] >= 0.5 - 1e-12)
    assert fn.total(square, right) == pytest.approx(0.5 * (1 - 0.25), rel=1e-13)
    outside = np.setdiff1d(np.arange(square.count(2)), right.ids(2))
    assert np.all(fn.integrand(square, right)[outside] == 0)


def test_fields_are_interpolated_linearly():
    square = grid_mesh(3, 2)
    phi = so.Field(square, lambda V: V[:, 0])
    p = sp.Symbol("p")
    assert so.AreaIntegral(p**2, fields={p: phi}).total(square) == pytest.approx(1 / 3, rel=1e-13)
    assert so.AreaIntegral(p**2, fields=phi).total(square) == pytest.approx(1 / 3, rel=1e-13)
    assert so.AreaIntegral(lambda X, f: f**2, fields=[phi]).total(square) == pytest.approx(1 / 3, rel=1e-13)
    # vector field (x, y): integral of |v|^2 = 2/3
    v = so.Field(square, lambda V: V.copy())
    a, b = sp.symbols("a b")
    assert so.AreaIntegral(a**2 + b**2, fields={(a, b): v}).total(square) == pytest.approx(2 / 3, rel=1e-13)
    assert so.AreaIntegral(lambda X, w: (w**2).sum(axis=1), fields=v).total(square) == pytest.approx(2 / 3, rel=1e-13)


# -- derivatives -----------------------------------------------------------------------

def _rough(mesh, seed):
    return random_perturbation(mesh, scale=0.15, seed=seed)


def _integrands_2d():
    return [
        so.AreaIntegral(x**2 * y + sp.exp(x) * sp.cos(y)),
        so.AreaIntegral(lambda X: X[:, 0] ** 3 * X[:, 1] + X[:, 1] ** 2),  # traced
        so.AreaIntegral(
            lambda X: np.sin(X[:, 0]) * X[:, 1],
            gradient=lambda X: np.stack([np.cos(X[:, 0]) * X[:, 1], np.sin(X[:, 0])], axis=1),
            hessian=lambda X: np.stack(
                [np.stack([-np.sin(X[:, 0]) * X[:, 1], np.cos(X[:, 0])], -1),
                 np.stack([np.cos(X[:, 0]), np.zeros(len(X))], -1)], axis=1),
        ),
    ]


@pytest.mark.parametrize("index", range(3))
def test_area_integral_gradient_and_hessian(index):
    mesh = _rough(grid_mesh(3, 2), seed=index)
    fn = _integrands_2d()[index]
    assert fn.has_hessian
    assert so.check_gradient(fn, mesh) < 1e-7
    assert so.check_hessian(fn, mesh) < 1e-6


def test_volume_and_line_integral_derivatives_in_3d():
    cube = _rough(grid_mesh(2, 3), seed=3)
    vol = so.VolumeIntegral(x * y**2 + sp.sin(z) * x)
    assert so.check_gradient(vol, cube) < 1e-7
    assert so.check_hessian(vol, cube, n_coords=30) < 1e-6
    # edges of a tetrahedral mesh in space: the unsigned length depends on all coordinates
    line = so.LineIntegral(x**2 + y * z + 1)
    assert so.check_gradient(line, cube) < 1e-7
    assert so.check_hessian(line, cube, n_coords=30) < 1e-6
    # triangles embedded in 3D
    area = so.AreaIntegral(sp.exp(x) * y + z**2)
    assert so.check_gradient(area, cube) < 1e-7
    assert so.check_hessian(area, cube, n_coords=30) < 1e-6


def test_untraceable_callable_warns_once_and_uses_differences():
    mesh = _rough(grid_mesh(3, 2), seed=5)
    with pytest.warns(ShapeOptWarning, match="central differences"):
        fn = so.AreaIntegral(lambda X: np.sin(X[:, 0]) * np.exp(X[:, 1]))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no further warnings on use
        assert so.check_gradient(fn, mesh) < 1e-6
    assert not fn.has_hessian
    with pytest.raises(FunctionalError, match="no Hessian"):
        fn.hessian(mesh)


def test_traceable_or_differentiated_callables_do_not_warn():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        so.AreaIntegral(lambda X: X[:, 0] ** 2 * X[:, 1])
        # untraceable, but its gradient is given
        so.AreaIntegral(lambda X: np.sin(X[:, 0]), gradient=lambda X: np.cos(X) * [1, 0])
        so.AreaIntegral(x**2)


def test_field_gradients():
    mesh = _rough(grid_mesh(3, 2), seed=7)
    rng = np.random.default_rng(7)
    phi = so.Field(mesh, rng.uniform(0.5, 1.5, mesh.nv))
    v = so.Field(mesh, rng.uniform(-1, 1, (mesh.nv, 2)))
    p, a, b = sp.symbols("p a b")
    symbolic = so.AreaIntegral(p**2 * x + a * b * sp.exp(p), fields={p: phi, (a, b): v})
    assert so.check_field_gradient(symbolic, mesh, phi) < 1e-7
    assert so.check_field_gradient(symbolic, mesh, v) < 1e-7
    assert so.check_gradient(symbolic, mesh) < 1e-7
    assert so.check_hessian(symbolic, mesh) < 1e-6
    traced = so.AreaIntegral(lambda X, f, w: f**2 * X[:, 0] + w[:, 0] * w[:, 1] * f, fields=[phi, v])
    assert so.check_field_gradient(traced, mesh, phi) < 1e-7
    assert so.check_field_gradient(traced, mesh, v) < 1e-7
    with pytest.warns(ShapeOptWarning):
        numeric = so.AreaIntegral(lambda X, f: np.sin(f) * X[:, 1], fields=phi)
    assert so.check_field_gradient(numeric, mesh, phi) < 1e-6
    given = so.AreaIntegral(
        lambda X, f: np.sin(f) * X[:, 1], fields=phi,
        gradient=lambda X, f: np.stack([np.zeros(len(X)), np.sin(f)], axis=1),
        field_gradient=lambda X, f: np.cos(f) * X[:, 1],
    )
    assert so.check_field_gradient(given, mesh, phi) < 1e-7
    assert so.check_gradient(given, mesh) < 1e-7
    # a field on the triangles themselves is constant on each element
    q = so.Field(mesh, rng.uniform(0.5, 1.5, mesh.count(2)), grade=2)
    element = so.AreaIntegral(p**3 * y, fields={p: q})
    assert so.check_field_gradient(element, mesh, q) < 1e-7
    assert so.check_gradient(element, mesh) < 1e-7
    # field gradient of a line integral with a field in 3D
    cube = _rough(grid_mesh(1, 3), seed=8)
    s = so.Field(cube, rng.uniform(0.5, 1.5, cube.nv))
    line = so.LineIntegral(p * z + p**2, fields={p: s})
    assert so.check_field_gradient(line, cube, s) < 1e-7


def test_one_dimensional_line_integral_derivatives():
    interval = _rough(segment_mesh((0.0,), (2.0,), 6), seed=9)
    fn = so.LineIntegral(sp.sin(x) * x**2)
    assert so.check_gradient(fn, interval) < 1e-7
    assert so.check_hessian(fn, interval) < 1e-6


def test_integrals_survive_pickling_after_use():
    import pickle

    square = grid_mesh(2, 2)
    fn = so.AreaIntegral(x**2 + y)
    before = fn.total(square)
    fn.gradient(square)
    clone = pickle.loads(pickle.dumps(fn))
    assert clone.total(square) == before
    assert np.array_equal(clone.gradient(square), fn.gradient(square))


def test_bad_input_is_reported():
    square = grid_mesh(1, 2)
    phi = so.Field(square, 1.0)
    psi = so.Field(square, 2.0)
    p, q = sp.symbols("p q")
    with pytest.raises(ParameterError, match="mapping"):
        so.AreaIntegral(p * q, fields=[phi, psi])
    with pytest.raises(FunctionalError, match="z"):
        so.AreaIntegral(z).total(square)
    with pytest.raises(ParameterError, match="unknown symbols"):
        so.AreaIntegral(x * sp.Symbol("w")).total(square)
    with pytest.raises(FunctionalError, match="one value per point"):
        so.AreaIntegral(lambda X: X, gradient=lambda X: X).total(square)
    with pytest.raises(ParameterError, match="order"):
        so.AreaIntegral(x, order=-1)
    with pytest.raises(ParameterError, match="Field"):
        so.AreaIntegral(lambda X, f: f, fields=[np.ones(4)])
    with pytest.raises(FunctionalError):
        so.VolumeIntegral(x).total(square)


# -- accuracy: the adaptive rule and the exact polynomial rule ---------------------------

def _interior_perturbation(mesh, scale, seed):
    """Move the interior vertices at random (the boundary stays, so the domain stays exact)."""
    rng = np.random.default_rng(seed)
    V = mesh.vertices.copy()
    inside = np.all((V > 1e-12) & (V < 1 - 1e-12), axis=1)
    V[inside] += rng.uniform(-scale, scale, size=V[inside].shape)
    return mesh.with_vertices(V)


E_SIN = (np.e - 1) * (1 - np.cos(1.0))  # integral of exp(x) sin(y) over the unit square


def test_degree_eight_polynomials_are_exact():
    square = _interior_perturbation(grid_mesh(2, 2), 0.1, seed=1)
    cube = _interior_perturbation(grid_mesh(2, 3), 0.1, seed=2)
    p8 = x**5 * y**3 + 2 * x**2 * y**6
    exact = 1 / 24 + 2 / 21
    # a sympy polynomial: its degree picks the exact rule
    assert so.AreaIntegral(p8).total(square) == pytest.approx(exact, rel=1e-12)
    assert so.AreaIntegral(p8).total(square) == so.AreaIntegral(p8, order=8).total(square)
    assert so.VolumeIntegral(p8 * (1 + z)).total(cube) == pytest.approx(1.5 * exact, rel=1e-12)
    # the same polynomial as an opaque callable goes through the adaptive ladder, which
    # climbs past degree 8 on its own
    opaque = so.AreaIntegral(
        lambda X: np.power(X[:, 0], 5) * X[:, 1] ** 3 + 2 * X[:, 0] ** 2 * np.power(X[:, 1], 6),
        gradient=lambda X: np.zeros_like(X),
    )
    assert opaque.total(square) == pytest.approx(exact, rel=1e-12)
    # and the old fixed rule would not do
    assert so.AreaIntegral(p8, order=4).total(square) != pytest.approx(exact, rel=1e-6)


def test_smooth_integrands_reach_the_default_tolerance():
    # exp(x) sin(y) over domains meshed exactly: the unit square (two triangles and a
    # perturbed grid), the unit cube, a straight segment
    two = so.Mesh([[0, 0], [1, 0], [1, 1], [0, 1]], [[0, 1, 2], [0, 2, 3]])
    grid = _interior_perturbation(grid_mesh(3, 2), 0.1, seed=3)
    smooth = sp.exp(x) * sp.sin(y)
    for mesh in (two, grid):
        assert so.AreaIntegral(smooth).total(mesh) == pytest.approx(E_SIN, rel=1e-10)
    # the fixed order-4 rule misses on the coarse mesh: the test above could fail
    assert so.AreaIntegral(smooth, order=4).total(two) != pytest.approx(E_SIN, rel=1e-7)
    cube = _interior_perturbation(grid_mesh(1, 3), 0.0, seed=0)
    assert so.VolumeIntegral(smooth * (1 + z)).total(cube) == pytest.approx(1.5 * E_SIN, rel=1e-10)
    assert so.VolumeIntegral(smooth * (1 + z), order=4).total(cube) != pytest.approx(1.5 * E_SIN, rel=1e-7)
    # a numpy callable that cannot be traced is integrated the same way
    segment = segment_mesh((0.0,), (1.0,), 1)
    wave = (np.exp(1) * (np.sin(3) - 3 * np.cos(3)) + 3) / 10  # integral of exp(x) sin(3x) on [0, 1]
    line = so.LineIntegral(lambda X: np.exp(X[:, 0]) * np.sin(3 * X[:, 0]),
                           gradient=lambda X: np.exp(X) * (np.sin(3 * X) + 3 * np.cos(3 * X)))
    assert line.total(segment) == pytest.approx(wave, rel=1e-10)
    assert so.LineIntegral(sp.exp(x) * sp.sin(3 * x), order=4).total(segment) != pytest.approx(wave, rel=1e-6)


def _peaked(dim):
    """A smooth integrand with a peak inside the domain: the ladder alone does not converge
    on the elements near it, so they are subdivided."""
    centre = (0.31, 0.43, 0.6)[:dim]
    r2 = sum((s - c) ** 2 for s, c in zip((x, y, z), centre))
    return 1 / (r2 + (1e-2 if dim < 3 else 0.3))


@pytest.mark.parametrize("dim", [1, 2, 3])
def test_adaptive_derivatives_are_those_of_the_rule_used(dim):
    # a random non-symmetric mesh; the peak forces subdivided pieces, the rest of the
    # domain stops on different rungs of the ladder
    mesh = _rough(grid_mesh({2: 3, 3: 1}[dim], dim) if dim > 1 else segment_mesh((0.0,), (1.0,), 5), seed=10 + dim)
    cls = {1: so.LineIntegral, 2: so.AreaIntegral, 3: so.VolumeIntegral}[dim]
    fn = cls(_peaked(dim) + sp.exp(x) * sp.cos(x + y if dim > 1 else x))
    groups = fn._rule(fn.elements(mesh))
    assert any(g.lam.ndim == 3 for g in groups)  # some elements were subdivided
    # every coordinate in 1D and 2D; a sample in 3D, where the high rungs cost most
    assert so.check_gradient(fn, mesh, n_coords=None if dim < 3 else 10) < 1e-7
    assert so.check_hessian(fn, mesh, n_coords=None if dim < 3 else 4) < 1e-6
    reference = cls(_peaked(dim) + sp.exp(x) * sp.cos(x + y if dim > 1 else x), tol=1e-12)
    assert fn.total(mesh) == pytest.approx(reference.total(mesh), rel=1e-10)


def test_adaptive_field_gradients():
    mesh = _rough(grid_mesh(3, 2), seed=21)
    rng = np.random.default_rng(21)
    phi = so.Field(mesh, rng.uniform(0.5, 1.5, mesh.nv))
    p = sp.Symbol("p")
    fn = so.AreaIntegral(sp.exp(p * x) * sp.sin(3 * y), fields={p: phi})
    assert so.check_field_gradient(fn, mesh, phi) < 1e-7
    assert so.check_gradient(fn, mesh) < 1e-7


def test_singular_integrand_warns_and_nan_stops():
    segment = segment_mesh((0.0,), (1.0,), 2)
    singular = so.LineIntegral(1 / sp.sqrt(sp.Abs(x - 0.3)))
    with pytest.warns(ShapeOptWarning, match="did not reach tol"):
        value = singular.total(segment)
    assert value == pytest.approx(2 * (np.sqrt(0.3) + np.sqrt(0.7)), rel=1e-2)
    # an integrand that is NaN somewhere is given back as NaN, without refining forever
    with warnings.catch_warnings():
        warnings.simplefilter("error", ShapeOptWarning)
        assert np.isnan(so.LineIntegral(sp.log(x - 0.4)).total(segment))


def test_order_and_tol_options():
    square = grid_mesh(1, 2)
    assert so.AreaIntegral(sp.exp(x)).tol == 1e-10 and so.AreaIntegral(sp.exp(x)).order is None
    assert so.AreaIntegral(sp.exp(x), order=6).tol is None
    loose = so.AreaIntegral(sp.exp(x) * sp.sin(y), tol=1e-4).total(square)
    assert loose == pytest.approx(E_SIN, rel=1e-4)
    with pytest.raises(ParameterError, match="not both"):
        so.AreaIntegral(x, order=4, tol=1e-8)
    for bad in (0.0, -1e-3, float("nan"), "1e-8"):
        with pytest.raises(ParameterError, match="tol"):
            so.AreaIntegral(x, tol=bad)
