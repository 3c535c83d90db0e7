"""NetworkShear: the neo-Hookean completion of the Flory-Rehner network energy."""

import numpy as np
import pytest

import shapeopt as so
from shapeopt.testing import random_perturbation
from shapeopt_hydrogel import Hydrogel, NetworkShear, phi0_for_swelling_ratio

from conftest import cube_mesh, square_mesh

PAPER = dict(a=0.0, b=1.0, c=0.499, d=-1.0, phiref=0.0359465)


@pytest.mark.parametrize("make", [cube_mesh, square_mesh], ids=["tets", "triangles"])
def test_zero_for_pure_swelling_and_rigid_motions_positive_for_shear(make):
    ref = make()
    f = NetworkShear(ref, 2.0)
    dim = ref.dim
    q, _ = np.linalg.qr(np.random.default_rng(0).normal(size=(dim, dim)))
    for moved in (ref, ref.with_vertices(1.7 * ref.vertices @ q.T + 0.3)):
        assert abs(f.total(moved)) < 1e-12
    # a simple shear x -> x + g y: tr(C) = k + g^2 per element, det C = 1 (volume kept),
    # so W = modulus * V0 * g^2 / k exactly
    g = 0.3
    S = np.eye(dim)
    S[0, 1] = g
    sheared = ref.with_vertices(ref.vertices @ S.T)
    assert f.total(sheared) == pytest.approx(2.0 * so.Volume().total(ref) * g * g / 3 if dim == 3
                                             else 2.0 * so.Area().total(ref) * g * g / 2, rel=1e-12)


@pytest.mark.parametrize("make", [cube_mesh, square_mesh], ids=["tets", "triangles"])
def test_derivatives(make):
    ref = make()
    f = NetworkShear(ref, 1.5)
    m = random_perturbation(ref, 0.2, seed=4)
    assert so.check_gradient(f, m) < 1e-7
    assert so.check_hessian(f, m) < 1e-6


def test_tetrahedron_fast_paths_match_central_differences_with_a_field_modulus_and_mixed_orientations():
    ref = cube_mesh()
    cells = ref.cells(3).copy()
    cells[::2, [1, 2]] = cells[::2, [2, 1]]  # every other tetrahedron listed inverted
    ref = so.Mesh(ref.vertices, {3: cells})
    modulus = so.Field(ref, np.random.default_rng(1).uniform(0.5, 2.0, ref.count(3)), grade=3)
    f = NetworkShear(ref, modulus)
    m = random_perturbation(ref, 0.2, seed=5)
    assert so.check_gradient(f, m) < 1e-7
    assert so.check_hessian(f, m) < 1e-6
    value, grad = f.value_and_gradient(m)
    assert value == pytest.approx(f.total(m), rel=1e-12)


def test_for_gel_reads_the_network_modulus_and_keeps_free_swelling():
    ref = cube_mesh()
    phi0 = phi0_for_swelling_ratio(3.0)
    gel = Hydrogel(ref, phi0=phi0, **PAPER)
    shear = NetworkShear.for_gel(gel)
    assert shear.modulus == pytest.approx((0.0359465 / phi0) ** (2 / 3))
    mesh = ref.copy()
    prob = so.OptimizationProblem(mesh)
    prob.add_energy(gel)
    prob.add_energy(shear)
    opt = so.ShapeOptimizer(prob, mesh)
    opt.quiet = True
    opt.etol = 0.0
    opt.gtol = 1e-11
    assert opt.newton(50).converged
    # pure swelling costs no shear energy: the free equilibrium is unchanged
    assert so.Volume().total(mesh) / so.Volume().total(ref) == pytest.approx(3.0, rel=1e-9)


def test_bad_input():
    ref = cube_mesh()
    with pytest.raises(so.ParameterError, match="modulus"):
        NetworkShear(ref, -1.0)
    with pytest.raises(so.FunctionalError, match="elements"):
        NetworkShear(ref, 1.0).total(square_mesh())


def test_a_swelling_gel_between_two_walls_converges_with_exact_contacts():
    """Newton's barrier phases find the contacts, the active set makes them exact."""
    from shapeopt_hydrogel import Plane

    ref = cube_mesh()
    gel = Hydrogel(ref, phi0=phi0_for_swelling_ratio(2.0), **PAPER)
    mesh = ref.copy()
    prob = so.OptimizationProblem(mesh)
    prob.add_energy(gel)
    prob.add_energy(NetworkShear.for_gel(gel))
    boundary = so.Selection(mesh, boundary=True)
    walls = [Plane((1, 0, 0), -0.05), Plane((-1, 0, 0), -1.05)]  # -0.05 <= x <= 1.05
    for wall in walls:
        prob.add_local_constraint(wall, selection=boundary, onesided=True)
    opt = so.ShapeOptimizer(prob, mesh)
    opt.quiet = True
    opt.etol = 1e-13
    res = opt.newton(200)
    assert res.converged and "barrier" in res.method
    x = mesh.vertices[:, 0]
    assert x.min() >= -0.05 - 1e-12 and x.max() <= 1.05 + 1e-12
    # the gel swells into both walls and presses on them: contacts exactly at the bound
    assert x.min() == pytest.approx(-0.05, abs=1e-10) and x.max() == pytest.approx(1.05, abs=1e-10)
    assert np.linalg.norm(opt.total_force()) < 1e-8
    assert so.Volume().total(mesh) < 2.0 * so.Volume().total(ref)
