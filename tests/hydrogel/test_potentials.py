"""ScalarPotential and PairwisePotential: hand-computed values (Morpho's semantics: the
integrand of a ScalarPotential is f at each vertex; a pair's energy is phi(|x_i - x_j|)),
exact derivatives by sympy or tracing, and the numerical fallback with its warning."""

import math
import warnings

import numpy as np
import pytest
import sympy
from conftest import cube_mesh, square_mesh

import shapeopt as so
from shapeopt.testing import random_perturbation
from shapeopt_hydrogel import PairwisePotential, ScalarPotential

x, y, z, r = sympy.symbols("x y z r")


@pytest.fixture(params=[2, 3], ids=["2D", "3D"])
def mesh(request):
    make = {2: lambda: square_mesh(3), 3: lambda: cube_mesh(2)}[request.param]
    return random_perturbation(make(), scale=0.2, seed=request.param)


def three_points():
    # distances 1 (0-1), 2 (0-2) and sqrt(5) (1-2)
    return so.Mesh(np.array([[0.0, 0, 0], [1, 0, 0], [0, 2, 0]]))


# -- ScalarPotential -------------------------------------------------------------------------
def test_scalar_integrand_is_f_at_each_vertex():
    m = three_points()
    pot = ScalarPotential(lambda x, y, z: x ** 2 + 3 * y - z)
    np.testing.assert_allclose(pot.integrand(m), [0.0, 1.0, 6.0])
    assert pot.total(m) == pytest.approx(7.0)
    np.testing.assert_allclose(pot.gradient(m), [[0, 3, -1], [2, 3, -1], [0, 3, -1]])


@pytest.mark.parametrize(
    "make",
    [
        lambda dim: ScalarPotential(x ** 2 * sympy.sin(y) + (sympy.exp(z) if dim == 3 else 0)),
        lambda dim: ScalarPotential(lambda *c: c[0] ** 3 * c[1] - c[-1] ** 2 + 1),  # traced
        lambda dim: ScalarPotential("x*y + y**2"),
        lambda dim: ScalarPotential(lambda *c: np.sin(c[0]) * c[1],
                                    gradient=lambda *c: [np.cos(c[0]) * c[1], np.sin(c[0])] + [0.0] * (len(c) - 2)),
    ],
    ids=["sympy", "traced", "string", "user-gradient"],
)
def test_scalar_derivatives_are_exact(mesh, make):
    pot = make(mesh.dim)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert so.check_gradient(pot, mesh) < 1e-8
    assert so.check_hessian(pot, mesh) < 1e-6
    H = pot.hessian(mesh)
    assert H.shape == (mesh.nv * mesh.dim,) * 2
    # block diagonal: vertices do not couple
    coo = H.tocoo()
    assert np.all(coo.row // mesh.dim == coo.col // mesh.dim)


def test_traced_callable_has_the_exact_hessian():
    pot = ScalarPotential(lambda x, y, z: x ** 2 * y + z ** 3)
    P = np.array([[0.5, -1.0, 2.0]])
    np.testing.assert_allclose(pot.hessian_at(P)[0], [[2 * -1.0, 2 * 0.5, 0], [2 * 0.5, 0, 0], [0, 0, 6 * 2.0]])
    assert pot._functions(3)["kind"] == "symbolic"


def test_untraceable_callable_falls_back_to_differences_with_a_warning(mesh):
    pot = ScalarPotential(lambda *c: np.sin(c[0]) * np.cos(c[1]))
    with pytest.warns(so.ShapeOptWarning, match="central differences"):
        g = pot.gradient(mesh)
    P = mesh.vertices
    expected = np.zeros_like(P)
    expected[:, 0] = np.cos(P[:, 0]) * np.cos(P[:, 1])
    expected[:, 1] = -np.sin(P[:, 0]) * np.sin(P[:, 1])
    np.testing.assert_allclose(g, expected, atol=1e-9)
    assert so.check_hessian(pot, mesh) < 1e-4


def test_scalar_potential_errors():
    with pytest.raises(so.ParameterError, match="callable"):
        ScalarPotential([1, 2])
    with pytest.raises(so.FunctionalError, match="uses z"):
        ScalarPotential(x + z).total(square_mesh(2))
    with pytest.raises(so.FunctionalError, match="2 components"):
        ScalarPotential(lambda x, y, z: x, gradient=lambda x, y, z: (1.0, 0.0)).gradient(cube_mesh(1))


def test_selection_restricts_the_vertices():
    m = cube_mesh(2)
    sel = so.Selection(m, lambda P: P[:, 2] > 0.75)
    pot = ScalarPotential(z)
    assert pot.total(m, sel) == pytest.approx(np.sum(m.vertices[m.vertices[:, 2] > 0.75, 2]))
    g = pot.gradient(m, sel)
    assert np.all(g[m.vertices[:, 2] <= 0.75] == 0)


# -- PairwisePotential --------------------------------------------------------------------------
@pytest.mark.parametrize("potential", [1 / r, lambda r: 1 / r, "1/r"], ids=["sympy", "traced", "string"])
def test_coulomb_energy_and_forces_by_hand(potential):
    m = three_points()
    pp = PairwisePotential(potential)
    assert pp.total(m) == pytest.approx(1 + 0.5 + 1 / math.sqrt(5), rel=1e-14)
    # each vertex gets half of its pairs' energies
    np.testing.assert_allclose(pp.integrand(m), [0.5 * (1 + 0.5), 0.5 * (1 + 1 / math.sqrt(5)),
                                                 0.5 * (0.5 + 1 / math.sqrt(5))], rtol=1e-14)
    # dE/dx_0 = -sum_j (x_0 - x_j) / r^3 = -((-1,0,0)/1 + (0,-2,0)/8)
    g = pp.gradient(m)
    np.testing.assert_allclose(g[0], [1.0, 0.25, 0.0], rtol=1e-14)
    np.testing.assert_allclose(g.sum(axis=0), 0.0, atol=1e-14)


@pytest.mark.parametrize(
    "make",
    [
        lambda: PairwisePotential(1 / r),
        lambda: PairwisePotential(sympy.exp(-2 * r) / r),
        lambda: PairwisePotential(lambda r: (1 - r) ** 2 / r, cutoff=0.6),
        lambda: PairwisePotential(lambda r: np.exp(-r), derivative=lambda r: -np.exp(-r),
                                  second_derivative=lambda r: np.exp(-r)),
    ],
    ids=["coulomb", "yukawa", "cutoff", "user-derivatives"],
)
def test_pairwise_derivatives_are_exact(mesh, make):
    pp = make()
    assert so.check_gradient(pp, mesh) < 1e-8
    assert so.check_hessian(pp, mesh) < 1e-6
    assert pp.integrand(mesh).sum() == pytest.approx(pp.total(mesh), rel=1e-13)
    # translation invariance
    moved = mesh.with_vertices(mesh.vertices + 0.3)
    assert pp.total(moved) == pytest.approx(pp.total(mesh), rel=1e-12)


def test_cutoff_uses_only_close_pairs():
    m = random_perturbation(cube_mesh(3), 0.2, seed=0)
    cut = PairwisePotential(1 / r, cutoff=0.5)
    full = PairwisePotential(1 / r)
    pairs = cut.pairs(m)
    d = np.linalg.norm(m.vertices[pairs[:, 0]] - m.vertices[pairs[:, 1]], axis=1)
    assert np.all(d < 0.5)
    all_d = np.linalg.norm(m.vertices[:, None] - m.vertices[None], axis=-1)[np.triu_indices(m.nv, 1)]
    assert pairs.shape[0] == np.count_nonzero(all_d < 0.5)
    assert cut.total(m) == pytest.approx(np.sum(1 / all_d[all_d < 0.5]), rel=1e-12)
    assert full.total(m) == pytest.approx(np.sum(1 / all_d), rel=1e-12)


def test_pairwise_numerical_fallback_warns():
    with pytest.warns(so.ShapeOptWarning, match="central differences"):
        pp = PairwisePotential(lambda r: np.exp(-r) / r)
    m = random_perturbation(square_mesh(2), 0.2, seed=1)
    assert so.check_gradient(pp, m) < 1e-7


def test_pairwise_errors():
    with pytest.raises(so.ParameterError, match="one variable"):
        PairwisePotential(x * y)
    with pytest.raises(so.ParameterError, match="cutoff"):
        PairwisePotential(1 / r, cutoff=-1)
    with pytest.raises(so.ParameterError, match="callable"):
        PairwisePotential(3.5j)


def test_registered_as_plugins():
    assert so.functionals.get("ScalarPotential") is ScalarPotential
    assert so.functionals.get("PairwisePotential") is PairwisePotential


def test_a_one_argument_callable_receives_the_points(mesh):
    pot = ScalarPotential(lambda p: np.sum(p * p, axis=1) - 1.0, lambda p: 2.0 * p)
    np.testing.assert_allclose(pot.integrand(mesh), np.sum(mesh.vertices ** 2, axis=1) - 1)
    assert so.check_gradient(pot, mesh) < 1e-8
    assert so.check_hessian(pot, mesh) < 1e-6
    traced = ScalarPotential(lambda p: (p ** 2).sum(axis=1))
    assert traced._functions(mesh.dim)["kind"] == "symbolic"


def test_pairwise_gradient_and_hessian_keep_their_rounding():
    # the Thomson bead placement is degenerate under rotation: a change in the last bit of
    # these sums moves the beads, so the pair scatter must round as it always has
    m = random_perturbation(cube_mesh(2), 0.2, seed=4)
    pp = PairwisePotential(1 / r)
    pairs = pp.pairs(m)
    i, j = pairs[:, 0], pairs[:, 1]
    D = m.vertices[i] - m.vertices[j]
    dist = np.sqrt(np.einsum("pi,pi->p", D, D))
    force = (-1.0 / dist**2 / dist)[:, None] * D
    g = pp.gradient(m)
    for k in range(3):
        old = np.bincount(i, weights=force[:, k], minlength=m.nv) - np.bincount(j, weights=force[:, k], minlength=m.nv)
        assert np.array_equal(g[:, k], old)
    H = pp.hessian(m).toarray()
    dense = np.zeros_like(H)
    u = D / dist[:, None]
    uu = u[:, :, None] * u[:, None, :]
    K = (2.0 / dist**3)[:, None, None] * uu + (-1.0 / dist**3)[:, None, None] * (np.eye(3) - uu)
    for p, (a, b) in enumerate(pairs):
        for s, t, sign in ((a, a, 1), (b, b, 1), (a, b, -1), (b, a, -1)):
            dense[3 * s:3 * s + 3, 3 * t:3 * t + 3] += sign * K[p]
    np.testing.assert_allclose(H, dense, rtol=1e-12, atol=1e-12)


def test_given_gradient_and_hessian_are_used_without_tracing(monkeypatch, mesh):
    monkeypatch.setattr("shapeopt.symbolic.trace", lambda *a, **k: pytest.fail("traced"))
    dim = mesh.dim
    pot = ScalarPotential(lambda p: np.sum(p**3, axis=1), gradient=lambda p: 3.0 * p**2,
                          hessian=lambda p: np.einsum("ni,ij->nij", 6.0 * p, np.eye(dim)))
    assert pot._functions(dim)["kind"] == "given"
    np.testing.assert_allclose(pot.integrand(mesh), np.sum(mesh.vertices**3, axis=1))
    assert so.check_gradient(pot, mesh) < 1e-8
    assert so.check_hessian(pot, mesh) < 1e-6
    # per-coordinate callables and component lists work the same way
    comp = ScalarPotential(lambda *c: sum(ci**3 for ci in c), gradient=lambda *c: [3.0 * ci**2 for ci in c],
                           hessian=lambda *c: np.einsum("in,ij->nij", 6.0 * np.array(c), np.eye(dim)))
    assert np.array_equal(comp.gradient(mesh), pot.gradient(mesh))
    assert np.array_equal(comp.hessian(mesh).toarray(), pot.hessian(mesh).toarray())


def test_only_a_gradient_still_traces_for_the_hessian(mesh):
    pot = ScalarPotential(lambda p: np.sum(p * p, axis=1), gradient=lambda p: 2.0 * p)
    assert pot._functions(mesh.dim)["kind"] == "symbolic"
    np.testing.assert_allclose(pot.hessian_at(mesh.vertices[:2]), [2.0 * np.eye(mesh.dim)] * 2)


@pytest.mark.parametrize("constant", [0.4, 2, np.float64(0.4), np.array(1.5), "0.4", sympy.Float(0.4), sympy.Integer(3)])
def test_a_constant_potential_is_refused_with_what_to_pass(constant):
    # Morpho refuses a non-callable; a number here is most likely a port of a typo
    with pytest.raises(so.ParameterError, match=r"pass a callable f\(x, y, z\) or a sympy expression") as info:
        ScalarPotential(constant)
    assert isinstance(info.value, so.ShapeOptError)
    assert "lambda x, y, z: c" in str(info.value)


def test_a_constant_callable_is_a_constant_potential():
    m = square_mesh(2)
    pot = ScalarPotential(lambda x, y: 0.4)
    assert pot.total(m) == pytest.approx(0.4 * m.nv)
    assert np.all(pot.gradient(m) == 0)
    # strings with symbols are still expressions
    assert ScalarPotential("x + y").total(m) == pytest.approx(np.sum(m.vertices))
