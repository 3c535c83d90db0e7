"""A fallback the user did not ask for is a ShapeOptWarning that names what has no second
derivatives and how to avoid it, once per run; a fallback the user chose, and every run that
needs none, is silent."""

import re
import warnings

import numpy as np
import pytest
import scipy.sparse as sp

import shapeopt as so
from shapeopt.constraints import Constraint, ConstraintRows
from shapeopt.optimize import linalg
from shapeopt.optimize.linalg import Factorization, LinearSolver
from test_optimizers import NoHessianLength  # (tests/optimize: Length without a Hessian kernel)


class FloorWithoutHessian(so.Functional):
    """The level set ``y - height`` per vertex, with no Hessian kernel."""

    grade = 0

    def __init__(self, height):
        self.height = float(height)

    def element_gradients(self, el):
        grad = np.zeros_like(el.X)
        grad[:, 0, -1] = 1.0
        return el.X[:, 0, -1] - self.height, grad


class FloorWithHessian(FloorWithoutHessian):
    def element_hessians(self, el):
        return np.zeros(el.X.shape + el.X.shape[1:])


class AboveRows(Constraint):
    """Every vertex above ``y = height``: rows only, no curvature (a plugin's constraint)."""

    onesided = True

    def __init__(self, height):
        self.height = height

    def rows(self, state, layout):
        V = state.mesh.vertices
        heights = sp.identity(V.size, format="csr")[V.shape[1] - 1::V.shape[1]]  # d y_v / d x
        return ConstraintRows.of(self, V[:, -1] - self.height,
                                 layout.place_columns([(layout.vertex_block, heights)], V.shape[0]), onesided=True)


class CentroidWithoutCurvature(Constraint):
    """The centroid held at the origin: equality rows, no curvature."""

    dense = True

    def rows(self, state, layout):
        V = state.mesh.vertices
        nv, dim = V.shape
        J = sp.kron(sp.csr_matrix(np.full((1, nv), 1.0 / nv)), sp.identity(dim), format="csr")
        return ConstraintRows.of(self, V.mean(axis=0), layout.place_columns([(layout.vertex_block, J)], dim))


class PromisedCurvature(CentroidWithoutCurvature):
    """Says it has a curvature, then gives none."""

    def has_curvature(self, layout):
        return True


def ellipse(n=24, aspect=0.6, shift=(0.0, 0.0)):
    t = np.linspace(0, 2 * np.pi, n + 1)[:-1]
    return so.Mesh(np.c_[np.cos(t), aspect * np.sin(t)] + shift, [[i, (i + 1) % n] for i in range(n)])


def optimizer(problem):
    opt = so.ShapeOptimizer(problem)
    opt.quiet = True
    return opt


def falling_loop(floor):
    """A loop of fixed area under gravity above the one-sided ``floor`` (a constraint object or
    a level-set functional): ``(mesh, optimizer)``."""
    mesh = ellipse(shift=(0.0, -0.2))
    prob = so.OptimizationProblem(mesh)
    prob.add_energy(so.Length())
    prob.add_energy(so.Gravity(density=1.0, g=2.0, reference=mesh.copy()))
    prob.add_constraint(so.AreaEnclosed())
    if isinstance(floor, Constraint):
        prob.add_constraint(floor)
    else:
        prob.add_local_constraint(floor, onesided=True)
    return mesh, optimizer(prob)


def silently(run):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        return run()


# -- a term without a Hessian -----------------------------------------------------------------
def loop_without_hessian():
    mesh = ellipse()
    prob = so.OptimizationProblem(mesh)
    prob.add_energy(NoHessianLength())
    prob.add_constraint(so.AreaEnclosed())
    return optimizer(prob)


def test_newton_says_it_runs_its_fallback_for_a_term_without_a_hessian():
    with pytest.warns(so.ShapeOptWarning, match=r"no exact Hessian for NoHessianLength, so Newton cannot run: running "
                                                r"lbfgs instead .*element_hessians.*fallback='lbfgs'") as record:
        res = loop_without_hessian().newton(200, etol=0.0, gtol=1e-8)
    assert len(record) == 1 and record[0].filename == __file__  # attributed to the line that ran it
    assert res.method == "newton->lbfgs" and res.converged


def test_a_fallback_or_a_method_the_user_chose_is_silent():
    res = silently(lambda: loop_without_hessian().newton(200, etol=0.0, gtol=1e-8, fallback="lbfgs"))
    assert res.method == "newton->lbfgs" and res.converged
    assert silently(lambda: loop_without_hessian().lbfgs(200, etol=0.0, gtol=1e-8)).converged
    opt = loop_without_hessian()
    opt.method_options("newton").fallback = "conjugate_gradient"  # this optimizer's default, set by the user
    assert silently(lambda: opt.newton(5)).method == "newton->conjugate_gradient"
    assert so.optimize.METHODS["newton"].options().fallback == "lbfgs"  # the default reads as before


# -- an equality constraint without curvature -----------------------------------------------------
@pytest.mark.parametrize("constraint, name", [
    (lambda: CentroidWithoutCurvature(), r"\(CentroidWithoutCurvature\)"),
    (lambda: so.constraints.GlobalConstraint(NoHessianLength()), r"\(constraint NoHessianLength\(\) on all == "),
])
def test_an_equality_constraint_without_curvature_is_named(constraint, name):
    mesh = ellipse()
    prob = so.OptimizationProblem(mesh)
    prob.add_energy(so.Length())
    prob.add_constraint(so.AreaEnclosed())
    prob.add_constraint(constraint())
    expected = r"no curvature for the equality constraint " + name + r".*running lbfgs instead.*give the constraint"
    with pytest.warns(so.ShapeOptWarning, match=expected) as record:
        res = optimizer(prob).newton(5)
    assert len(record) == 1 and res.method == "newton->lbfgs"


def test_a_constraint_that_promised_curvature_and_gave_none_is_named_when_newton_leaves_it():
    mesh = ellipse(shift=(0.3, -0.2))
    prob = so.OptimizationProblem(mesh)
    prob.add_energy(so.Length())
    prob.add_constraint(so.AreaEnclosed())
    prob.add_constraint(PromisedCurvature())
    with pytest.warns(so.ShapeOptWarning, match=r"a constraint \(PromisedCurvature\) gave no curvature where its rows "
                                                r"are held, although its has_curvature said it has one; continuing "
                                                r"with lbfgs.*check_constraint") as record:
        res = optimizer(prob).newton(200, etol=0.0, gtol=1e-8)
    assert len(record) == 1 and res.converged
    assert np.allclose(mesh.vertices.mean(axis=0), 0.0, atol=1e-10)


# -- one-sided constraints without curvature ---------------------------------------------------
@pytest.mark.parametrize("contact, what", [
    ("barrier", r"the barrier phase runs lbfgs \(the barrier has no Hessian either\) and the active-set phase switches "
                r"to lbfgs once one of its rows is held"),
    ("active-set", r"Newton switches to lbfgs once one of its rows is held"),
])
@pytest.mark.parametrize("floor, name", [
    (lambda: FloorWithoutHessian(-0.75), r"local constraint FloorWithoutHessian\(height=-0.75\) on all: "
                                         r"integrand >= 0"),
    (lambda: AboveRows(-0.75), r"AboveRows"),
])
def test_a_one_sided_constraint_without_curvature_is_named_once_per_run(floor, name, contact, what):
    mesh, opt = falling_loop(floor())
    with pytest.warns(so.ShapeOptWarning, match=r"one-sided constraint without curvature \(" + name) as record:
        res = opt.newton(60, contact=contact)
    assert len(record) == 1, [str(r.message) for r in record]  # the phases do not repeat it
    message = str(record[0].message)
    assert re.search(what, message), message
    assert "give its functional an exact Hessian" in message and "fallback='lbfgs'" in message
    assert mesh.vertices[:, 1].min() >= -0.75 - 1e-9  # the floor held all the same
    assert res.iterations > 0


def test_the_same_one_sided_constraint_with_curvature_is_silent():
    mesh, opt = falling_loop(FloorWithHessian(-0.75))
    res = silently(lambda: opt.newton(60))
    assert mesh.vertices[:, 1].min() >= -0.75 - 1e-9 and res.n_hessian > 0
    mesh, opt = falling_loop(FloorWithoutHessian(-0.75))
    silently(lambda: opt.newton(60, fallback="lbfgs"))  # chosen: silent


# -- the linear solver ----------------------------------------------------------------------------
class NeverFactors(LinearSolver):
    name = "never"

    def setup(self, A, low_rank=None):
        return Factorization.failed(A.shape[0])


def test_a_linear_solver_that_cannot_factor_is_said_once_per_run():
    mesh = ellipse()
    prob = so.OptimizationProblem(mesh)
    prob.add_energy(so.Length())
    prob.add_constraint(so.AreaEnclosed())
    with pytest.warns(so.ShapeOptWarning, match=r"the linear solver 'never' could not factor the Newton matrix; took "
                                                r"a gradient step instead") as record:
        res = optimizer(prob).newton(5, linear_solver=NeverFactors())
    assert len(record) == 1 and res.iterations == 5


def test_auto_says_when_a_backend_it_depends_on_is_missing(monkeypatch):
    monkeypatch.delitem(linalg.LINEAR_SOLVERS, "pardiso", raising=False)
    monkeypatch.delitem(linalg.LINEAR_SOLVERS, "amg", raising=False)
    monkeypatch.setitem(linalg._BACKEND_PACKAGES, "pardiso", ("the mkl wheel", True))
    monkeypatch.setattr(linalg, "_announced_missing", set())
    auto = linalg.Auto()
    with pytest.warns(so.ShapeOptWarning, match=r"linear_solver='auto' would factor systems of 5000 unknowns with "
                                                r"'pardiso', which is not available here.*install the mkl wheel"):
        assert auto.choose(5000) is linalg.LINEAR_SOLVERS["superlu"]
    with pytest.warns(so.ShapeOptWarning, match=r"with 'amg'.*install pyamg"):
        assert auto.choose(50_000) is linalg.LINEAR_SOLVERS["superlu"]
    silently(lambda: auto.choose(60_000))  # said once
    assert silently(lambda: auto.choose(100)) is linalg.LINEAR_SOLVERS["superlu"]
    # where shapeopt does not depend on MKL (ARM), SuperLU is what "auto" documents: silent
    monkeypatch.setitem(linalg._BACKEND_PACKAGES, "pardiso", ("the mkl wheel", False))
    monkeypatch.setattr(linalg, "_announced_missing", {"amg"})
    silently(lambda: auto.choose(5000))


# -- the paths that need no fallback ------------------------------------------------------------
def test_newton_on_a_gel_pressed_between_two_walls_is_silent():
    """The study's path at small size: Hydrogel and its network's shear, level-set obstacles,
    the barrier strategy, then the active set."""
    from shapeopt_hydrogel import Hydrogel, NetworkShear, Plane, phi0_for_swelling_ratio

    ref = so.meshgen.ball(1.0, h=0.6, surface_h=0.6)
    gel = Hydrogel(ref, phi0=phi0_for_swelling_ratio(3.0), a=0.0, b=1.0, c=0.499, d=-1.0, phiref=0.0359465)
    mesh = ref.copy()
    prob = so.OptimizationProblem(mesh)
    prob.add_energy(gel)
    prob.add_energy(NetworkShear.for_gel(gel))
    for wall in (Plane((1, 0, 0), -1.0), Plane((-1, 0, 0), -1.0)):
        prob.add_constraint(wall.constraint(so.Selection(mesh, boundary=True)))
    res = silently(lambda: optimizer(prob).newton(300))
    assert res.converged and res.method.startswith("newton (")


def test_newton_with_a_constraint_of_our_own_that_has_curvature_is_silent():
    class Centroid(CentroidWithoutCurvature):
        def curvature(self, state, layout, weights):
            return sp.csr_matrix((layout.n, layout.n))  # linear rows

    mesh = ellipse(shift=(0.3, -0.2))
    prob = so.OptimizationProblem(mesh)
    prob.add_energy(so.Length())
    prob.add_constraint(so.AreaEnclosed())
    prob.add_constraint(Centroid())
    res = silently(lambda: optimizer(prob).newton(50, etol=0.0, gtol=1e-10))
    assert res.converged and res.method == "newton"
