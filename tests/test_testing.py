"""The contract checks shipped for plugins (shapeopt.testing): they pass what keeps the
contract, and name every check that something breaking it fails, with its numbers."""

import re

import numpy as np
import pytest
import scipy.sparse as sp

import shapeopt as so
from shapeopt.constraints import Constraint, ConstraintRows
from shapeopt.testing import (
    ContractReport,
    check_constraint,
    check_field_hessian,
    check_functional,
    random_perturbation,
)


def square_mesh():
    return random_perturbation(so.meshgen.box([0.0, 0.0], [1.0, 1.0], h=0.34), 0.1, seed=3)


class SpringEnergy(so.Functional):
    """k/2 |x1 - x0|^2 on every edge, with its Hessian."""

    grade = 1

    def __init__(self, k=1.0):
        self.k = k

    def element_gradients(self, el):
        e = el.X[:, 1] - el.X[:, 0]
        return 0.5 * self.k * np.einsum("ni,ni->n", e, e), np.stack([-self.k * e, self.k * e], axis=1)

    def element_hessians(self, el):
        n, _, dim = el.X.shape
        block = self.k * np.kron([[1.0, -1.0], [-1.0, 1.0]], np.eye(dim)).reshape(2, dim, 2, dim)
        return np.broadcast_to(block, (n, 2, dim, 2, dim)).copy()


def mesh_with_edges():
    mesh = square_mesh()
    mesh.add_grade(1)
    return mesh


def failures(functional_or_constraint, mesh, **options):
    """The message of the AssertionError the check raises."""
    check = check_functional if isinstance(functional_or_constraint, so.Functional) else check_constraint
    with pytest.raises(AssertionError) as info:
        check(functional_or_constraint, mesh, **options)
    return str(info.value)


# -- functionals that keep the contract --------------------------------------------------------
def test_a_functional_that_keeps_the_contract_passes_and_reports_the_numbers():
    report = check_functional(SpringEnergy(2.0), mesh_with_edges(), invariant=True)
    assert isinstance(report, ContractReport) and report.ok and report.problems == []
    assert report.checks["gradient vs central differences"] < 1e-8
    assert report.checks["hessian vs central differences"] < 1e-7
    assert report.checks["input untouched"] is True and "pickle round trip" in report.checks
    assert report.skipped == {"field derivatives": "the functional has no fields"}
    assert "gradient vs central differences" in str(report)


class StiffSprings(SpringEnergy):
    def __init__(self):  # no super().__init__(): fields is a class default
        self.k = 2.0


def test_a_functional_needs_no_init_of_the_base():
    assert StiffSprings().fields == () and check_functional(StiffSprings(), mesh_with_edges()).ok


@pytest.mark.parametrize("make", [lambda m: so.NormSq(so.Field(m, np.random.default_rng(1).normal(size=m.nv))),
                                  lambda m: so.GradSq(so.Field(m, np.random.default_rng(2).normal(size=m.nv)))])
def test_field_functionals_check_their_field_derivatives(make):
    mesh = square_mesh()
    functional = make(mesh)
    report = check_functional(functional, mesh, invariant=True)
    assert report.checks["field 0 hessian vs central differences"] < 1e-7
    assert check_field_hessian(functional, mesh, functional.fields[0]) < 1e-7


def test_check_field_hessian_finds_a_wrong_field_hessian():
    class TwiceTheHessian(so.NormSq):
        def field_hessian(self, mesh, field, selection=None, psd=False):
            return 2.0 * super().field_hessian(mesh, field, selection, psd)

    mesh = square_mesh()
    wrong = TwiceTheHessian(so.Field(mesh, np.random.default_rng(1).normal(size=mesh.nv)))
    assert check_field_hessian(wrong, mesh, wrong.fields[0]) == pytest.approx(0.5)
    assert "field 0 hessian vs central differences: relative error 0.5" in failures(wrong, mesh)


# -- functionals that break it --------------------------------------------------------------------
class WrongGradient(SpringEnergy):
    def element_gradients(self, el):
        value, grads = super().element_gradients(el)
        return value, 1.5 * grads


class AsymmetricHessian(SpringEnergy):
    def element_hessians(self, el):
        H = super().element_hessians(el)
        H[:, 0, 0, 1, 1] += 0.3
        return H


class PerVertexIntegrand(SpringEnergy):
    def integrand(self, mesh, selection=None):
        return np.zeros(mesh.nv)


class IgnoresSelection(SpringEnergy):
    def integrand(self, mesh, selection=None):
        return super().integrand(mesh)


class IndefiniteConvexModel(SpringEnergy):
    def hessian(self, mesh, selection=None, psd=False):
        return -super().hessian(mesh, selection)


class WritesToItsInput(SpringEnergy):
    def element_values(self, el):
        el.mesh.vertices[0, 0] += 1e-15 * max(abs(el.mesh.vertices[0, 0]), 1.0)
        return super().element_values(el)


class HoldsALambda(SpringEnergy):
    def __init__(self):
        self.k = 1.0
        self.scale = lambda x: x


class BrokenHessianKernel(SpringEnergy):
    def element_hessians(self, el):
        raise ValueError("no blocks today")


@pytest.mark.parametrize("functional, expected", [
    (WrongGradient(), r"gradient vs central differences: relative error 0\.333"),
    (AsymmetricHessian(), r"hessian symmetric: relative error"),
    (PerVertexIntegrand(), r"integrand shape: integrand has shape \(\d+,\), must be one value per grade-1 element"),
    (IgnoresSelection(), r"selection: integrand zero outside it: integrand is nonzero on \d+ grade-1 element\(s\) "
                         r"outside the selection"),
    (IndefiniteConvexModel(), r"hessian\(psd=True\) positive semidefinite: relative error 1 exceeds"),
    (WritesToItsInput(), r"input untouched: the mesh's vertices or the fields' values changed"),
    (HoldsALambda(), r"pickle round trip: HoldsALambda cannot be pickled \(.*\); sweeps send functionals to worker "
                     r"processes, so define its class and the callables it holds at module level"),
    (BrokenHessianKernel(), r"hessian: raised ValueError: no blocks today"),
])
def test_a_functional_that_breaks_the_contract_is_told_which_check_and_by_how_much(functional, expected):
    message = failures(functional, mesh_with_edges())
    assert message.startswith(f"{functional!r} breaks the contract in ")
    assert re.search(expected, message), message


def test_every_failed_check_is_named_at_once():
    class TwoDefects(WrongGradient, IgnoresSelection):
        pass

    message = failures(TwoDefects(), mesh_with_edges())
    assert "gradient vs central differences" in message and "selection: integrand zero outside it" in message


def test_what_does_not_apply_is_skipped_on_request():
    assert check_functional(HoldsALambda(), mesh_with_edges(), picklable=False).skipped["pickle round trip"]


def test_rigid_motion_is_checked_where_the_energy_is_invariant():
    gravity = so.Gravity(1.0, 9.81, reference=square_mesh())
    message = failures(gravity, square_mesh(), invariant=True)
    assert "rigid motion: total unchanged" in message
    assert check_functional(gravity, square_mesh()).skipped["rigid motion"]


# -- constraints -----------------------------------------------------------------------------
class CentroidAt(Constraint):
    """The mean vertex position stays at ``point`` (linear rows)."""

    dense = True

    def __init__(self, point):
        self.point = np.asarray(point, dtype=float)

    def jacobian(self, layout, V):
        nv, dim = V.shape
        J = sp.kron(sp.csr_matrix(np.full((1, nv), 1.0 / nv)), sp.identity(dim), format="csr")
        return layout.place_columns([(layout.vertex_block, J)], dim)

    def rows(self, state, layout):
        V = state.mesh.vertices
        return ConstraintRows.of(self, V.mean(axis=0) - self.point, self.jacobian(layout, V))

    def curvature(self, state, layout, weights):
        return sp.csr_matrix((layout.n, layout.n))


class Above(Constraint):
    """Every vertex above ``y = height`` (one-sided rows, no curvature)."""

    onesided = True

    def __init__(self, height):
        self.height = height

    def rows(self, state, layout):
        V = state.mesh.vertices
        nv, dim = V.shape
        J = sp.csr_matrix((np.ones(nv), (np.arange(nv), np.arange(nv) * dim + dim - 1)), shape=(nv, nv * dim))
        return ConstraintRows.of(self, V[:, -1] - self.height, layout.place_columns([(layout.vertex_block, J)], nv),
                                 onesided=True)


class SquaredDistance(Above):
    """Every vertex outside the unit circle about ``centre``: ``|x - c|^2 - 1 >= 0``, with its
    curvature (``2 w I`` per vertex)."""

    def __init__(self, centre):
        self.centre = np.asarray(centre, dtype=float)

    def rows(self, state, layout):
        D = state.mesh.vertices - self.centre
        nv, dim = D.shape
        J = sp.csr_matrix((2.0 * D.ravel(), (np.repeat(np.arange(nv), dim), np.arange(nv * dim))), shape=(nv, nv * dim))
        return ConstraintRows.of(self, np.einsum("vi,vi->v", D, D) - 1.0,
                                 layout.place_columns([(layout.vertex_block, J)], nv), onesided=True)

    def curvature(self, state, layout, weights):
        dim = state.mesh.dim
        return layout.place_hessian([((layout.vertex_block,) * 2, sp.diags(np.repeat(2.0 * weights, dim)))])


@pytest.mark.parametrize("constraint", [CentroidAt([0.1, 0.2]), Above(-1.0), SquaredDistance([3.0, 0.5]),
                                        so.constraints.MeanRotation(),
                                        so.constraints.GlobalConstraint(so.Area())])
def test_constraints_that_keep_the_protocol_pass(constraint):
    report = check_constraint(constraint, square_mesh())
    assert report.ok and report.checks["jacobian vs central differences"] < 1e-7
    if constraint.onesided:
        assert report.checks["barrier gradient vs central differences"] < 1e-6


def test_has_curvature_is_derived_from_what_a_constraint_implements():
    layout = so.ShapeOptimizer(so.OptimizationProblem(square_mesh())).layout
    assert CentroidAt([0, 0]).has_curvature(layout) and SquaredDistance([3, 0]).has_curvature(layout)
    assert not Above(-1.0).has_curvature(layout)
    report = check_constraint(Above(-1.0), square_mesh())
    assert report.skipped["barrier hessian"].startswith("the barrier has no Hessian")


class WrongJacobian(CentroidAt):
    def jacobian(self, layout, V):
        return 2.0 * super().jacobian(layout, V)


class PromisesCurvature(Above):
    def has_curvature(self, layout):
        return True


class HidesItsCurvature(SquaredDistance):
    def has_curvature(self, layout):
        return False


class WrongCurvature(SquaredDistance):
    def curvature(self, state, layout, weights):
        return 3.0 * super().curvature(state, layout, weights)


class MixedFlags(CentroidAt):
    def rows(self, state, layout):
        rows = super().rows(state, layout)
        rows.onesided[0] = True
        return rows


class NoOwner(CentroidAt):
    def rows(self, state, layout):
        rows = super().rows(state, layout)
        return ConstraintRows(rows.residual, rows.jacobian, rows.onesided)


class HeldByALambda(CentroidAt):
    def __init__(self):
        super().__init__([0.0, 0.0])
        self.weight = lambda x: x


@pytest.mark.parametrize("constraint, expected", [
    (WrongJacobian([0.0, 0.0]), r"jacobian vs central differences: relative error 0\.5"),
    (PromisesCurvature(-1.0), r"has_curvature agrees with curvature: has_curvature is True but curvature returned "
                              r"None"),
    (HidesItsCurvature([3.0, 0.5]), r"has_curvature is False but curvature returned a matrix: let has_curvature be "
                                    r"derived"),
    (WrongCurvature([3.0, 0.5]), r"curvature vs central differences of J\^T w: relative error 0\.667"),
    (MixedFlags([0.0, 0.0]), r"one-sided flags: every row's flag must equal the constraint's onesided \(False\); "
                             r"1 of 2"),
    (NoOwner([0.0, 0.0]), r"rows owned by the constraint: rows must name the constraint"),
    (Above(0.5), r"barrier: \d+ row\(s\) at or past their bound here"),
    (HeldByALambda(), r"pickle round trip: HeldByALambda cannot be pickled"),
])
def test_a_constraint_that_breaks_the_protocol_is_told_which_check_and_by_how_much(constraint, expected):
    message = failures(constraint, square_mesh())
    assert re.search(expected, message), message


def test_the_check_leaves_the_mesh_and_the_unknowns_as_they_were():
    from shapeopt_hydrogel.bead_contacts import BeadContacts

    mesh = square_mesh()
    before = mesh.vertices.copy()
    centres = so.Unknowns([[3.0, 0.5], [-2.0, 0.4]], name="beads")
    start = centres.values.copy()
    report = check_constraint(BeadContacts(centres, 1.0), mesh, unknowns=[centres])
    assert report.ok and report.checks["curvature vs central differences of J^T w"] < 1e-6
    assert np.array_equal(mesh.vertices, before) and np.array_equal(centres.values, start)
