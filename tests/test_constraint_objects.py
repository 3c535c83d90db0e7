"""Constraints as objects: rows kept by owner, a constraint class of our own through every
method, the problem's views, and the barrier's refusal of a step through an obstacle."""

import numpy as np
import pytest
import scipy.sparse as sp

import shapeopt as so
from shapeopt.constraints import Constraint, ConstraintRows, GlobalConstraint, LocalConstraint
from shapeopt_hydrogel import Plane, Sphere


class CentroidAt(Constraint):
    """The mean position of the vertices stays at ``point`` (one row per coordinate)."""

    dense = True  # each row touches every vertex

    def __init__(self, point):
        self.point = np.asarray(point, dtype=float)

    def rows(self, state, layout):
        V = state.mesh.vertices
        nv, dim = V.shape
        J = sp.kron(sp.csr_matrix(np.full((1, nv), 1.0 / nv)), sp.identity(dim), format="csr")
        return ConstraintRows.of(self, V.mean(axis=0) - self.point, layout.place_columns([(layout.vertex_block, J)], dim))

    def curvature(self, state, layout, weights):
        return sp.csr_matrix((layout.n, layout.n))  # linear rows


def ellipse(n=24, aspect=0.6, shift=(0.3, -0.2)):
    t = np.linspace(0, 2 * np.pi, n + 1)[:-1]
    return so.Mesh(np.c_[np.cos(t), aspect * np.sin(t)] + shift, [[i, (i + 1) % n] for i in range(n)])


def test_rows_are_kept_in_blocks_by_owner():
    mesh = ellipse()
    prob = so.OptimizationProblem(mesh)
    area = prob.add_constraint(so.AreaEnclosed())
    local = prob.add_local_constraint(so.Length(), target=0.2)
    centre = prob.add_constraint(CentroidAt([0.0, 0.0]))
    rows = so.ShapeOptimizer(prob, mesh).target.constraint_rows(mesh.vertices.ravel())
    assert [o for o, *_ in rows.owners] == [area, local, centre]
    assert rows.span(area) == slice(0, 1) and rows.span(local) == slice(1, 25) and rows.span(centre) == slice(25, 27)
    assert rows.dense.tolist() == [True] + [False] * 24 + [True, True]
    assert np.allclose(rows.residual[rows.span(centre)], [0.3, -0.2])
    assert isinstance(area, GlobalConstraint) and isinstance(local, LocalConstraint)
    assert prob.global_constraints == (area,) and prob.local_constraints == (local,)
    assert "1 other constraints" in repr(prob)


@pytest.mark.parametrize("method", ["newton", "lbfgs"])
def test_a_constraint_class_of_our_own_holds_under_every_method(method):
    mesh = ellipse()
    prob = so.OptimizationProblem(mesh)
    prob.add_energy(so.Length())
    area = prob.add_constraint(so.AreaEnclosed())
    prob.add_constraint(CentroidAt([0.0, 0.0]))  # the start is off it: reprojected first
    opt = so.ShapeOptimizer(prob, mesh)
    opt.quiet = True
    res = opt.minimize(method, 400, etol=0.0, gtol=1e-8)
    assert res.converged
    assert np.allclose(mesh.vertices.mean(axis=0), 0.0, atol=1e-10)
    assert so.AreaEnclosed().total(mesh) == pytest.approx(area.target, abs=1e-9)
    radii = np.linalg.norm(mesh.vertices, axis=1)  # a regular polygon about the pinned centroid
    assert np.ptp(radii) < 1e-6 * radii.mean()


def test_a_constraint_object_takes_no_selection_or_target():
    prob = so.OptimizationProblem(ellipse())
    with pytest.raises(so.ParameterError, match="own selection and target"):
        prob.add_constraint(CentroidAt([0, 0]), target=1.0)


def test_the_barrier_refuses_a_step_through_a_sphere_but_not_one_sliding_round_it():
    bead = Sphere((0.0, 0.0, 0.0), 1.0)
    mesh = so.Mesh(np.array([[0.0, 0.0, 1.01]]))
    prob = so.OptimizationProblem(mesh)
    contact = prob.add_local_constraint(bead, onesided=True)
    barrier = contact.barrier(gap=0.1, stiffness=1.0)
    target = so.ShapeOptimizer(prob, mesh).target
    x_old = mesh.vertices.ravel().copy()

    def path(x_new):
        return lambda t: target.state(x_old + t * (x_new - x_old))

    through = np.array([0.0, 0.0, -1.01])  # straight across the bead
    assert "through an obstacle" in barrier.check_step(path(through))
    # an eighth of a turn round it from 0.01 outside: the straight step's middle is 0.067
    # inside the bead, deeper than its ends explain: that step crosses part of the bead
    slide = 1.01 * np.array([np.sin(np.pi / 4), 0.0, np.cos(np.pi / 4)])
    assert "deep at" in barrier.check_step(path(slide))
    assert bead.tunnel_depth == pytest.approx(1.0 - np.sqrt(0.5))
    # a contact sliding along it (both ends on the surface) dips by its chord's sagitta only
    mesh.vertices[:] = [[0.0, 0.0, 1.0]]
    x_old = mesh.vertices.ravel().copy()
    along = np.array([np.sin(0.1), 0.0, np.cos(0.1)])
    assert barrier.check_step(path(along)) is None
    # a plane is convex from outside: no straight step between two points above it enters it
    wall = so.OptimizationProblem(mesh).add_local_constraint(Plane((0, 0, 1), 0.0), onesided=True)
    assert wall.barrier(0.1, 1.0).check_step(path(np.array([5.0, 0.0, 0.2]))) is None


def test_equality_constraints_have_no_barrier():
    lc = so.OptimizationProblem(ellipse()).add_local_constraint(so.Length(), target=0.2)
    with pytest.raises(so.ParameterError, match="only one-sided"):
        lc.barrier(0.1, 1.0)


def test_has_curvature_follows_from_what_a_constraint_implements():
    from shapeopt_hydrogel.bead_contacts import BeadContacts, BeadSpacing

    mesh = so.meshgen.ball(1.0, h=0.6)
    centres = so.Unknowns([[0.0, 0.0, 2.5], [0.0, 2.5, 0.0]], name="beads")
    prob = so.OptimizationProblem(mesh)
    prob.add_unknowns(centres)
    with_beads = so.ShapeOptimizer(prob, mesh).layout
    vertices_only = so.ShapeOptimizer(so.OptimizationProblem(mesh), mesh).layout
    # written curvature: derived, on every layout
    assert CentroidAt([0, 0, 0]).has_curvature(vertices_only)
    assert so.constraints.MeanRotation().has_curvature(vertices_only)
    assert BeadContacts(centres, 1.0).has_curvature(with_beads)
    assert BeadContacts([[0, 0, 2.5]], 1.0).has_curvature(vertices_only)
    # the answers that depend on the layout are the constraints' own
    spacing = BeadSpacing(centres, 0.5)
    assert spacing.has_curvature(with_beads) and not spacing.has_curvature(vertices_only)
    assert LocalConstraint(Sphere((0, 0, 3), 1.0), onesided=True).has_curvature(vertices_only)
    assert not LocalConstraint(so.EquiElement()).has_curvature(vertices_only)  # its functional has no Hessian


class KeepsOutOfAStripe(Constraint):
    """One-sided rows ``x >= -1`` per vertex whose own step check refuses any step that
    carries a vertex across the stripe ``0.2 < x < 0.3`` (its path, not its ends)."""

    onesided = True

    def rows(self, state, layout):
        V = state.mesh.vertices
        nv, dim = V.shape
        J = sp.csr_matrix((np.ones(nv), (np.arange(nv), np.arange(nv) * dim)), shape=(nv, nv * dim))
        return ConstraintRows.of(self, V[:, 0] + 1.0, layout.place_columns([(layout.vertex_block, J)], nv), onesided=True)

    def step_reason(self, path):
        before, after = path(0.0).mesh.vertices[:, 0], path(1.0).mesh.vertices[:, 0]
        if np.any((before < 0.2) & (after > 0.3)):
            return "the step would carry a vertex across the stripe"
        return None


def test_a_constraint_of_our_own_refuses_a_step_by_its_own_check():
    mesh = ellipse(shift=(0.0, 0.0))
    prob = so.OptimizationProblem(mesh)
    prob.add_constraint(KeepsOutOfAStripe())
    target = so.ShapeOptimizer(prob, mesh).target
    x = mesh.vertices.ravel().copy()
    across, along = x.copy(), x.copy()
    across[0::2] += 0.5  # every vertex half a unit in +x: those left of the stripe cross it
    along[1::2] += 0.5
    assert target.invalid_reason(across, x) == "the step would carry a vertex across the stripe"
    assert target.invalid_reason(along, x) is None
