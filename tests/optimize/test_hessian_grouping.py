"""Terms on the same elements share one Hessian assembly: their blocks are summed, projected
onto the PSD cone once (the convex model) and scattered once; the projection itself works on
the directions orthogonal to translations where an element's energy ignores them."""

import numpy as np
import pytest

import shapeopt as so
from shapeopt.functionals.assemble import scatter_hessian
from shapeopt.functionals.base import psd_blocks
from shapeopt.testing import random_perturbation
from shapeopt_hydrogel import Hydrogel, NetworkShear

PAPER = dict(a=0.0, b=1.0, c=0.499, d=-1.0, phiref=0.0359465, phi0=0.3)


def _problem(prefactors=(1.0, 0.7, 0.2), selection=None):
    ref = so.meshgen.box([0.0, 0.0, 0.0], [1.0, 1.0, 1.0], 0.5)
    mesh = random_perturbation(ref.with_vertices(1.4 * ref.vertices), 0.15, seed=3)
    gel, shear, gravity = Hydrogel(ref, **PAPER), NetworkShear(ref, 1.0), so.Gravity(density=1.0, reference=ref)
    problem = so.OptimizationProblem()
    problem.add_energy(gel, prefactor=prefactors[0])
    problem.add_energy(shear, prefactor=prefactors[1], selection=selection)
    problem.add_energy(gravity, prefactor=prefactors[2])
    opt = so.ShapeOptimizer(problem, mesh)
    return opt, mesh, (gel, shear, gravity)


def _separately(opt, psd):
    """The Hessian as the sum of every term's own assembly (no grouping)."""
    target = opt.target
    state = target.state(target.get())
    return target.layout.place_hessian([p for t in target.terms for p in t.hessians(state, target.layout, psd=psd)])


def _blocks(functional, mesh):
    return functional.element_hessians(functional.elements(mesh))


def test_the_exact_hessian_is_the_sum_of_the_terms_hessians():
    opt, mesh, _ = _problem()
    grouped = opt.target.hessian(opt.target.get())
    separate = _separately(opt, psd=False)
    assert abs(grouped - separate).max() <= 1e-12 * abs(separate).max()


def test_the_convex_model_projects_the_summed_blocks_once():
    opt, mesh, (gel, shear, gravity) = _problem()
    H = opt.target.hessian(opt.target.get(), psd=True)
    summed = _blocks(gel, mesh) + 0.7 * _blocks(shear, mesh) + 0.2 * _blocks(gravity, mesh)
    expected = scatter_hessian(mesh.cells(3), psd_blocks(summed), mesh.nv)
    assert abs(H - expected).max() <= 1e-12 * abs(expected).max()
    assert np.linalg.eigvalsh(H.toarray()).min() >= -1e-10 * abs(H).max()
    # the projection of the sum stays closer to the exact Hessian than the sum of projections
    exact = _separately(opt, psd=False).toarray()
    assert np.linalg.norm(H.toarray() - exact) < np.linalg.norm(_separately(opt, psd=True).toarray() - exact)


def test_a_term_with_a_selection_or_a_negative_prefactor_keeps_its_own_assembly():
    ref = so.meshgen.box([0.0, 0.0, 0.0], [1.0, 1.0, 1.0], 0.5)
    half = so.Selection(ref, lambda x: x[:, 0] < 0.75)
    opt, mesh, (gel, shear, gravity) = _problem(selection=half)
    H = opt.target.hessian(opt.target.get(), psd=True)
    expected = _separately(opt, psd=True) - opt.target.terms[0].hessian(mesh, psd=True) \
        - opt.target.terms[2].hessian(mesh, psd=True)
    expected = expected + scatter_hessian(mesh.cells(3), psd_blocks(_blocks(gel, mesh) + 0.2 * _blocks(gravity, mesh)),
                                          mesh.nv)
    assert abs(H - expected).max() <= 1e-12 * abs(expected).max()
    # a negative prefactor: that term's convex model is its exact Hessian, added as it is
    opt, mesh, (gel, shear, gravity) = _problem(prefactors=(1.0, -0.7, 0.2))
    H = opt.target.hessian(opt.target.get(), psd=True)
    expected = scatter_hessian(mesh.cells(3), psd_blocks(_blocks(gel, mesh) + 0.2 * _blocks(gravity, mesh)), mesh.nv) \
        - 0.7 * shear.hessian(mesh)
    assert abs(H - expected).max() <= 1e-12 * abs(expected).max()


def _reference_projection(B):
    w, Q = np.linalg.eigh(B)
    return np.einsum("nij,nj,nkj->nik", Q, np.maximum(w, 0.0), Q)


def test_psd_blocks_on_translation_free_blocks_is_the_full_projection():
    rng = np.random.default_rng(0)
    D = np.zeros((9, 12))  # edges from vertex 0: translation-free by construction
    for e in range(3):
        for j in range(3):
            D[3 * e + j, j], D[3 * e + j, 3 * (e + 1) + j] = -1.0, 1.0
    S = rng.normal(size=(200, 9, 9))
    S = S + S.transpose(0, 2, 1) + 3.0 * np.eye(9)  # a few negative eigenvalues each
    free = D.T @ S @ D
    G = rng.normal(size=(30, 12, 12))
    general = G + G.transpose(0, 2, 1)  # acts on translations too
    for B in (free, general, np.concatenate([free, general])[rng.permutation(230)]):
        projected = psd_blocks(B.reshape(-1, 4, 3, 4, 3)).reshape(-1, 12, 12)
        assert np.abs(projected - _reference_projection(B)).max() <= 1e-12 * np.abs(B).max()
    positive = np.einsum("nij,nkj->nik", G, G)
    assert np.allclose(psd_blocks(positive.reshape(-1, 4, 3, 4, 3)).reshape(-1, 12, 12), positive, rtol=0, atol=1e-12)


def test_the_study_gel_gets_one_projection_per_convex_assembly(monkeypatch):
    import shapeopt.optimize.target as target_module

    calls = []
    real = target_module.psd_blocks
    monkeypatch.setattr(target_module, "psd_blocks", lambda blocks: calls.append(blocks.shape) or real(blocks))
    opt, mesh, _ = _problem()
    opt.target.hessian(opt.target.get(), psd=True)
    assert calls == [(mesh.count(3), 4, 3, 4, 3)]


def test_terms_on_different_elements_of_one_grade_are_not_mixed():
    # surface tension lives on the boundary triangles, Area on every triangle
    opt, mesh, _ = _problem()
    opt.problem.add_energy(so.SurfaceTension(), prefactor=0.3)
    opt.problem.add_energy(so.Area(), prefactor=0.5)
    assert so.SurfaceTension().elements(mesh).n < so.Area().elements(mesh).n == mesh.count(2)
    for psd in (False, True):
        grouped = opt.target.hessian(opt.target.get(), psd=psd)
        separate = _separately(opt, psd=psd)
        if not psd:
            assert abs(grouped - separate).max() <= 1e-12 * abs(separate).max()
        else:  # the tetrahedra's terms are projected together, the triangles' alone
            tets = [t for t in opt.target.terms if t.functional.element_grade(mesh) == 3]
            tris = [t for t in opt.target.terms if t.functional.element_grade(mesh) == 2]
            expected = scatter_hessian(mesh.cells(3), psd_blocks(sum(t.prefactor * _blocks(t.functional, mesh) for t in tets)),
                                       mesh.nv)
            for t in tris:
                expected = expected + t.hessian(mesh, psd=True)
            assert abs(grouped - expected).max() <= 1e-12 * abs(expected).max()
