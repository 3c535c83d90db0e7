"""The hydrogel on quadratic tetrahedra: the linear elements' law read at quadrature points,
with the network's shear, exact derivatives and the free swelling it must reach."""

import numpy as np
import pytest

import shapeopt as so
from shapeopt.errors import ParameterError
from shapeopt.functionals.quadratic import QuadraticVolume
from shapeopt.mesh.quadratic import QuadraticTetrahedra
from shapeopt.mesh.refine import refine
from shapeopt.testing import check_gradient, check_hessian, random_perturbation
from shapeopt_hydrogel import Hydrogel, NetworkShear, phi0_for_swelling_ratio
from shapeopt_hydrogel.quadratic import QuadraticHydrogel

PAPER = dict(chi=0.499, phi_ref=0.0359465)


def curved(h=0.6, project=True):
    ball = so.meshgen.ball(1.0, h, surface_h=h)
    r = refine(ball, project=so.meshgen.onto_sphere(1.0) if project else None, details=True)
    return ball, r, QuadraticTetrahedra.of_refinement(r)


def gel_on(mesh, r_sw=3.0):
    return Hydrogel.flory_rehner(mesh, phi_initial=phi0_for_swelling_ratio(r_sw), **PAPER)


@pytest.mark.parametrize("shear", [False, True], ids=["volume only", "with shear"])
def test_exact_gradient_and_hessian_on_a_random_swollen_mesh(shear):
    _, r, q = curved()
    gel = gel_on(r.mesh)
    mu = NetworkShear.for_gel(gel).modulus if shear else 0.0
    f = QuadraticHydrogel(gel, q, shear_modulus=mu)
    A = np.array([[1.5, 0.1, -0.05], [0.0, 1.3, 0.2], [0.1, 0.0, 1.4]])
    mesh = random_perturbation(r.mesh.with_vertices(r.mesh.vertices @ A.T), 0.03, seed=2)
    assert np.isfinite(f.total(mesh))
    assert check_gradient(f, mesh, n_coords=60) < 1e-6
    assert check_hessian(f, mesh, n_coords=20) < 1e-6
    H = f.hessian(mesh)
    assert abs(H - H.T).max() < 1e-10 * abs(H).max()


def test_an_affine_state_of_straight_elements_has_the_linear_gels_energy_and_the_analytic_shear():
    coarse, r, q = curved(project=False)  # straight elements: every point of an element at one J
    A = np.array([[1.4, 0.2, 0.0], [-0.1, 1.5, 0.1], [0.05, 0.0, 1.3]])
    gel_fine = gel_on(r.mesh)
    gel_coarse = gel_on(coarse)
    mu = NetworkShear.for_gel(gel_coarse).modulus
    linear = gel_coarse.total(coarse.with_vertices(coarse.vertices @ A.T))
    f = QuadraticHydrogel(gel_fine, q, shear_modulus=mu)
    V0 = so.Volume().total(coarse)
    shear = mu * V0 * (np.sum(A * A) / 3.0 - np.linalg.det(A) ** (2.0 / 3.0))
    assert f.total(r.mesh.with_vertices(r.mesh.vertices @ A.T)) == pytest.approx(linear + shear, rel=1e-12)


def test_a_swelling_is_free_of_shear_and_an_inverted_point_is_out_of_the_domain():
    _, r, q = curved()
    gel = gel_on(r.mesh)
    sheared = QuadraticHydrogel(gel, q, shear_modulus=2.0)
    plain = QuadraticHydrogel(gel, q)
    swollen = r.mesh.with_vertices(1.3 * r.mesh.vertices)
    assert sheared.total(swollen) == pytest.approx(plain.total(swollen), rel=1e-12)
    mirrored = r.mesh.with_vertices(r.mesh.vertices * [-1.3, 1.3, 1.3])
    assert sheared.total(mirrored) == np.inf


@pytest.mark.parametrize("r_sw", [2.0, 3.0])
def test_free_swelling_on_curved_quadratic_elements_reaches_v_i_r_sw_uniformly(r_sw):
    _, r, q = curved(0.7)
    gel = gel_on(r.mesh, r_sw)
    f = QuadraticHydrogel(gel, q, shear_modulus=NetworkShear.for_gel(gel).modulus)
    mesh = random_perturbation(r.mesh, 0.02, seed=6)  # a start that is not a dilation
    problem = so.OptimizationProblem(mesh)
    problem.add_energy(f)
    opt = so.ShapeOptimizer(problem, mesh)
    opt.quiet = True
    result = opt.newton(60)
    assert result.converged
    vol = QuadraticVolume(q)
    assert vol.total(mesh) / vol.total(r.mesh) == pytest.approx(r_sw, rel=1e-8)
    J = q.measures(mesh.vertices) / q.reference_measures
    assert np.ptp(J) < 1e-6 * r_sw


def test_a_graded_gel_is_refused_with_the_reason():
    _, r, q = curved(0.8)
    values = np.full(r.mesh.count(3), phi0_for_swelling_ratio(3.0))
    gel = Hydrogel.flory_rehner(r.mesh, phi_initial=so.Field(r.mesh, values, grade=3), **PAPER)
    with pytest.raises(ParameterError, match="uniform coefficients"):
        QuadraticHydrogel(gel, q)
    with pytest.raises(ParameterError, match="shear_modulus"):
        QuadraticHydrogel(gel_on(r.mesh), q, shear_modulus=-1.0)
