"""GradSq and NormSq: values against closed forms, position and field derivatives."""

import numpy as np
import pytest

import shapeopt as so
from shapeopt.errors import FieldError, ParameterError
from shapeopt.testing import random_perturbation


def grid_mesh(n, dim):
    """The unit square (dim 2) or cube (dim 3) with n cells per side (so.meshgen.box)."""
    return so.meshgen.box([0.0] * dim, [1.0] * dim, 1.0 / n)


@pytest.mark.parametrize("dim", [2, 3])
def test_gradsq_of_a_linear_field_is_its_slope_squared_times_volume(dim):
    mesh = random_perturbation(grid_mesh(3 if dim == 2 else 2, dim), scale=0.2, seed=dim)
    a = np.array([0.3, -1.2, 2.0])[:dim]
    phi = so.Field(mesh, mesh.vertices @ a)
    volume = mesh.measures(dim).sum()
    assert so.GradSq(phi).total(mesh) == pytest.approx(a @ a * volume, rel=1e-12)
    # a vector field A x: the squares of all components add up (Frobenius norm)
    A = np.arange(1.0, 1.0 + 2 * dim).reshape(2, dim)
    v = so.Field(mesh, mesh.vertices @ A.T)
    assert so.GradSq(v).total(mesh) == pytest.approx(np.sum(A**2) * volume, rel=1e-12)
    # per element: |a|^2 times each element's measure
    assert np.allclose(so.GradSq(phi).integrand(mesh), a @ a * mesh.measures(dim))


def test_gradsq_on_embedded_elements_uses_the_tangential_gradient():
    # the unit square tilted into 3D: only the in-plane part of a counts
    flat = grid_mesh(3, 2)
    t1 = np.array([1.0, 0.0, 1.0]) / np.sqrt(2)
    t2 = np.array([0.0, 1.0, 0.0])
    surface = so.Mesh(flat.vertices[:, :1] * t1 + flat.vertices[:, 1:] * t2, flat.cells(2))
    a = np.array([1.0, 2.0, 3.0])
    phi = so.Field(surface, surface.vertices @ a)
    tangential = (a @ t1) ** 2 + (a @ t2) ** 2
    assert so.GradSq(phi).total(surface) == pytest.approx(tangential * 1.0, rel=1e-12)
    # edges of the same mesh: each edge sees (a . t)^2 * length
    edges = surface.cells(1)
    E = surface.vertices[edges[:, 1]] - surface.vertices[edges[:, 0]]
    expected = np.sum((E @ a) ** 2 / np.linalg.norm(E, axis=1))
    assert so.GradSq(phi, grade=1).total(surface) == pytest.approx(expected, rel=1e-12)


@pytest.mark.parametrize("dim", [2, 3])
def test_gradsq_derivatives(dim):
    mesh = random_perturbation(grid_mesh(3 if dim == 2 else 2, dim), scale=0.2, seed=10 + dim)
    rng = np.random.default_rng(dim)
    phi = so.Field(mesh, rng.uniform(-1, 1, mesh.nv))
    v = so.Field(mesh, rng.uniform(-1, 1, (mesh.nv, 3)))
    for fn, field in ((so.GradSq(phi), phi), (so.GradSq(v), v), (so.GradSq(v, grade=dim - 1), v)):
        assert so.check_gradient(fn, mesh) < 1e-7
        assert so.check_field_gradient(fn, mesh, field) < 1e-7
        assert fn.has_hessian
        assert so.check_hessian(fn, mesh, n_coords=40) < 1e-6


def test_gradsq_field_gradient_vanishes_for_linear_fields_inside():
    # a linear field minimizes the Dirichlet energy for its boundary values: the field
    # gradient is zero at interior vertices
    mesh = random_perturbation(grid_mesh(4, 2), scale=0.2, seed=1)
    phi = so.Field(mesh, mesh.vertices @ [1.0, 2.0])
    g = so.GradSq(phi).field_gradient(mesh, phi)
    interior = np.setdiff1d(np.arange(mesh.nv), mesh.boundary(0))
    assert interior.size > 0
    assert np.max(np.abs(g[interior])) < 1e-12
    assert np.max(np.abs(g[mesh.boundary(0)])) > 1e-3


def test_normsq_values_and_derivatives():
    mesh = random_perturbation(grid_mesh(2, 3), scale=0.2, seed=4)
    c = so.Field(mesh, 1.5)
    assert so.NormSq(c).total(mesh) == pytest.approx(2.25 * mesh.nv, rel=1e-14)
    w = so.Field(mesh, np.array([1.0, -2.0, 2.0]))
    assert so.NormSq(w).total(mesh) == pytest.approx(9.0 * mesh.nv, rel=1e-14)
    assert np.allclose(so.NormSq(w).integrand(mesh), 9.0)
    rng = np.random.default_rng(4)
    v = so.Field(mesh, rng.uniform(-1, 1, (mesh.nv, 3)))
    fn = so.NormSq(v)
    assert np.array_equal(fn.gradient(mesh), np.zeros_like(mesh.vertices))
    assert abs(fn.hessian(mesh)).max() == 0
    assert np.allclose(fn.field_gradient(mesh, v), 2 * v.values)
    assert so.check_field_gradient(fn, mesh, v) < 1e-8
    # a field on the tetrahedra
    t = so.Field(mesh, rng.uniform(-1, 1, mesh.count(3)), grade=3)
    assert so.NormSq(t).total(mesh) == pytest.approx(np.sum(t.values**2), rel=1e-14)
    assert so.check_field_gradient(so.NormSq(t), mesh, t) < 1e-8


def test_bad_fields_are_reported():
    mesh = grid_mesh(1, 2)
    with pytest.raises(FieldError, match="vertex field"):
        so.GradSq(so.Field(mesh, 1.0, grade=2))
    with pytest.raises(ParameterError, match="Field"):
        so.GradSq(np.zeros(mesh.nv))
    with pytest.raises(ParameterError, match="Field"):
        so.NormSq([1.0, 2.0])
    with pytest.raises(ParameterError, match="grade"):
        so.GradSq(so.Field(mesh, 1.0), grade=0)
