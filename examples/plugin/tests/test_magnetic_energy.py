"""MagneticEnergy: closed-form values, exact derivatives, shapeopt's functional contract, and
its registration."""

import importlib.metadata

import numpy as np
import pytest

import shapeopt as so
from shapeopt.errors import FunctionalError, ParameterError
from shapeopt.mesh import measure
from shapeopt.testing import check_functional
from shapeopt_magnetic import MU0, MagneticEnergy


def random_field_gradient(rng, dim):
    """A random symmetric, traceless ``dim x dim`` matrix: the gradient of some applied field."""
    A = rng.normal(size=(dim, dim))
    G = A + A.T
    return G - np.trace(G) / dim * np.eye(dim)


def jittered(mesh, rng, amplitude):
    """``mesh`` with every vertex moved at random: no symmetry left for errors to cancel in."""
    return mesh.with_vertices(mesh.vertices + amplitude * rng.normal(size=mesh.vertices.shape))


def volume_centroid(mesh):
    X = mesh.vertices[mesh.cells(mesh.max_grade)]
    sizes = measure.measure(X)
    return sizes.sum(), (sizes[:, None] * X.mean(axis=1)).sum(axis=0) / sizes.sum()


# -- values -----------------------------------------------------------------------------------
def test_unit_cube_in_a_magnet_gap():
    # B = (-x/2, -y/2, 1 + z): integral of |B|^2 over the unit cube is 1/12 + 1/12 + 7/3 = 5/2
    cube = so.meshgen.box([0, 0, 0], [1, 1, 1], h=0.5)
    magnet_gap = MagneticEnergy(-2.0, field=[0, 0, 1], field_gradient=np.diag([-0.5, -0.5, 1.0]), mu0=1.0)
    assert magnet_gap.total(cube) == pytest.approx(2.5, rel=1e-13)


def test_water_in_a_uniform_field_of_one_tesla():
    # a uniform field: E = -chi B^2 V / (2 mu0) = -M.B V / 2 with the induced M = chi B / mu0
    chi_water, B, side = -9.0e-6, 1.0, 0.01
    droplet = so.meshgen.box([0, 0, 0], [side, side, side], h=side / 2)
    energy = MagneticEnergy(chi_water, field=[0, 0, B]).total(droplet)
    assert energy == pytest.approx(-chi_water * B**2 * side**3 / (2 * MU0), rel=1e-12)  # 3.58e-6 J


@pytest.mark.parametrize("dim", [2, 3])
def test_a_box_matches_the_closed_form(dim):
    # integral over a box of |B|^2 = V (|B(centre)|^2 + sum_ij G_ij^2 L_j^2 / 12)
    rng = np.random.default_rng(dim)
    lower, upper = rng.uniform(-1, 0, dim), rng.uniform(0.5, 1.5, dim)
    box = so.meshgen.box(lower, upper, h=0.3)
    G, B0, origin = random_field_gradient(rng, dim), rng.normal(size=dim), rng.normal(size=dim)
    chi, mu0 = 0.3, 1.7
    energy = MagneticEnergy(chi, B0, G, origin=origin, mu0=mu0)
    sides, centre = upper - lower, (lower + upper) / 2
    field_at_centre = B0 + G @ (centre - origin)
    integral = np.prod(sides) * (field_at_centre @ field_at_centre + np.sum(G**2 * sides**2) / 12)
    assert energy.total(box) == pytest.approx(-chi / (2 * mu0) * integral, rel=1e-12)


def test_the_integrand_is_one_value_per_element():
    square = so.meshgen.box([0, 0], [1, 1], h=0.5)
    energy = MagneticEnergy(1.0, [0.5, 0.2], [[1.0, 0.3], [0.3, -1.0]], mu0=1.0)
    integrand = energy.integrand(square)
    assert integrand.shape == (square.count(2),) and np.all(integrand < 0)  # paramagnetic: attracted
    assert integrand.sum() == pytest.approx(energy.total(square), rel=1e-14)


# -- derivatives ------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def random_gel():
    """A jittered tetrahedral ball off the origin and a field with a random gradient."""
    rng = np.random.default_rng(3)
    mesh = jittered(so.meshgen.ball(1.0, 0.5, center=[0.4, -0.3, 0.2]), rng, 0.04)
    return mesh, MagneticEnergy(-0.8, rng.normal(size=3), random_field_gradient(rng, 3),
                                origin=rng.normal(size=3), mu0=1.0)


def test_the_net_force_is_the_force_density_at_the_centroid(random_gel):
    # the force density is affine in x, so its integral is V f(centroid) on any mesh
    mesh, energy = random_gel
    volume, centroid = volume_centroid(mesh)
    net_force = -energy.gradient(mesh).sum(axis=0)
    assert np.allclose(net_force, volume * energy.force_density(centroid), rtol=1e-12, atol=1e-14)


def test_gradient_is_exact(random_gel):
    mesh, energy = random_gel
    assert so.check_gradient(energy, mesh, n_coords=120) < 1e-7


def test_hessian_is_exact(random_gel):
    mesh, energy = random_gel
    assert energy.has_hessian
    H = energy.hessian(mesh)
    assert abs(H - H.T).max() < 1e-12 * abs(H).max()
    assert so.check_hessian(energy, mesh, n_coords=60) < 1e-6


def test_derivatives_on_a_random_triangulation_in_the_plane():
    rng = np.random.default_rng(11)
    mesh = jittered(so.meshgen.box([0.0, -0.5], [1.3, 0.7], h=0.2), rng, 0.02)
    energy = MagneticEnergy(0.6, rng.normal(size=2), random_field_gradient(rng, 2), mu0=1.0)
    assert so.check_gradient(energy, mesh) < 1e-7
    assert so.check_hessian(energy, mesh) < 1e-6


def test_a_selection_restricts_the_integral():
    rng = np.random.default_rng(5)
    mesh = jittered(so.meshgen.box([0, 0, 0], [1, 1, 1], h=0.34), rng, 0.02)
    energy = MagneticEnergy(-1.0, [0.1, 0.2, 0.3], random_field_gradient(rng, 3), mu0=1.0)
    upper_half = so.Selection(mesh, lambda x: x[:, 2] > 0.5)
    assert 0 < abs(energy.total(mesh, upper_half)) < abs(energy.total(mesh))
    assert so.check_gradient(energy, mesh, upper_half, n_coords=60) < 1e-7


# -- the contract every shapeopt functional keeps ---------------------------------------------
@pytest.mark.parametrize("dim", [2, 3])
def test_keeps_the_functional_contract(dim):
    # derivatives against central differences, shapes, symmetry, the convex model, selections,
    # pickling (sweeps send functionals to worker processes) and the input left untouched
    rng = np.random.default_rng(20 + dim)
    mesh = jittered(so.meshgen.box([0.1] * dim, [1.0] * dim, h=0.3), rng, 0.02)
    energy = MagneticEnergy(-0.8, rng.normal(size=dim), random_field_gradient(rng, dim), origin=rng.normal(size=dim),
                            mu0=1.0)
    report = check_functional(energy, mesh)  # raises AssertionError naming every check that fails
    assert report.checks["hessian vs central differences"] < 1e-6


def test_a_uniform_field_is_blind_to_rigid_motions():
    # |B|^2 is the same everywhere, so only the body's volume counts
    mesh = jittered(so.meshgen.box([0, 0, 0], [1, 1, 1], h=0.5), np.random.default_rng(8), 0.03)
    check_functional(MagneticEnergy(0.4, [0.3, -0.1, 0.9], mu0=1.0), mesh, invariant=True)


# -- what is not a magnetic field -------------------------------------------------------------
def test_a_field_gradient_must_be_symmetric_and_traceless():
    with pytest.raises(ParameterError, match="symmetric"):
        MagneticEnergy(1.0, [0, 0, 1], [[0, 1, 0], [0, 0, 0], [0, 0, 0]])
    with pytest.raises(ParameterError, match="traceless"):
        MagneticEnergy(1.0, [0, 0, 1], np.eye(3))
    with pytest.raises(ParameterError, match=r"\(3, 3\)"):
        MagneticEnergy(1.0, [0, 0, 1], np.zeros((2, 2)))
    with pytest.raises(ParameterError, match="finite"):
        MagneticEnergy(float("nan"), [0, 0, 1])
    with pytest.raises(ParameterError, match="positive"):
        MagneticEnergy(1.0, [0, 0, 1], mu0=0.0)


def test_the_field_must_match_the_mesh():
    with pytest.raises(FunctionalError, match="3-component field, the mesh is 2-dimensional"):
        MagneticEnergy(1.0, [0, 0, 1]).total(so.meshgen.box([0, 0], [1, 1], h=0.5))


# -- registration -----------------------------------------------------------------------------
def test_registered_under_its_name():
    try:
        importlib.metadata.distribution("shapeopt-magnetic")
    except importlib.metadata.PackageNotFoundError:
        pytest.skip("shapeopt-magnetic is not installed (these tests run from the source tree)")
    so.functionals.refresh()
    assert "MagneticEnergy" in so.functionals.available()
    assert so.functionals.get("MagneticEnergy") is MagneticEnergy
