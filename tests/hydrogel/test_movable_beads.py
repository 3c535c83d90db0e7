"""Movable beads: bead centres as extra unknowns of the same Newton solve as the gel.

Exact derivatives of every new piece (tether, bead rows, their curvature and barrier, bead
spacing) over the mixed (vertex, bead) unknowns against central differences, and the
physics of a tethered confinement: stiff tethers give the fixed-bead answer, soft ones let
the gel push the beads out."""

import numpy as np
import pytest

import shapeopt as so
from shapeopt_hydrogel.obstacles import Beads
from shapeopt.constraints import RowBarrier
from shapeopt.errors import ParameterError
from shapeopt.testing import check_constraint, check_problem_derivatives, random_perturbation
from shapeopt_hydrogel import Hydrogel, phi0_for_swelling_ratio
from shapeopt_hydrogel.bead_contacts import BeadBarrier, BeadContacts, BeadSpacing
from shapeopt_hydrogel.beads import place_beads
from shapeopt_hydrogel.movable_beads import TetheredBeads
from shapeopt_hydrogel.shear import NetworkShear

CHI, PHI_REF = 0.499, 0.0359465
BEAD_RADIUS = 0.7


def central_jacobian(constraint, optimizer, columns, h=1e-6):
    """d residual / d x by central differences, for the unknowns ``columns``."""
    target = optimizer.target
    x = target.get()
    layout = target.layout
    out = []
    for i in columns:
        xp, xm = x.copy(), x.copy()
        xp[i] += h
        xm[i] -= h
        rp = constraint.rows(layout.load(xp), layout).residual
        rm = constraint.rows(layout.load(xm), layout).residual
        out.append((rp - rm) / (2 * h))
    return np.array(out).T


def central_curvature(constraint, layout, x, w, columns, h=1e-6):
    """d (J^T w) / dx by central differences, for the unknowns ``columns``: the curvature's
    columns ``(layout.n, len(columns))``."""
    out = []
    for i in columns:
        xp, xm = x.copy(), x.copy()
        xp[i] += h
        xm[i] -= h
        out.append((constraint.rows(layout.load(xp), layout).jacobian.T @ w
                    - constraint.rows(layout.load(xm), layout).jacobian.T @ w) / (2 * h))
    return np.array(out).T


def some_columns(layout, beads, n=40, seed=0):
    """``n`` random vertex unknowns and every bead unknown."""
    rng = np.random.default_rng(seed)
    vertex = np.sort(rng.choice(layout.slice(layout.vertex_block).stop, size=n, replace=False))
    return np.r_[vertex, np.arange(layout.n)[layout.slice(beads)]] if beads in layout else vertex


def gel_with_beads(stiffness=None, seed=1, mesh_surface=0.25, contact="vertices"):
    """A small ball of gel in a shell of twelve beads; beads movable if tethered; held at
    the gel's boundary vertices, or on its whole surface (``contact="surface"``)."""
    ref = random_perturbation(so.meshgen.ball(radius=1.0, h=0.6, surface_h=mesh_surface), 0.1, seed=seed)
    mesh = ref.copy()
    # twelve beads on a shell just clear of the gel (as the study places them, seeded)
    centers = place_beads(12, BEAD_RADIUS, gel_radius=1.0, seed=0)
    problem = so.OptimizationProblem(mesh)
    gel = Hydrogel.flory_rehner(ref, chi=CHI, phi_initial=phi0_for_swelling_ratio(3.0), phi_ref=PHI_REF)
    problem.add_energy(gel)
    problem.add_energy(NetworkShear.for_gel(gel))  # a network that resists shear: no flowing out between beads
    boundary = so.Selection(mesh, boundary=True)
    if stiffness is None:
        beads = centers
        contacts = BeadContacts(beads, BEAD_RADIUS, boundary) if contact == "vertices" else \
            so.constraints.SurfaceContact(Beads(beads, BEAD_RADIUS), boundary)
        problem.add_constraint(contacts)
    else:
        tethered = TetheredBeads(centers, BEAD_RADIUS, stiffness)
        tethered.add_to(problem, boundary, contact=contact)
        contacts, beads = tethered.contacts, tethered.unknowns
        beads.tethered = tethered  # the report's way back from the unknowns (tests only)
    return ref, mesh, problem, contacts, beads


# -- derivatives ----------------------------------------------------------------------------
def test_tether_value_gradient_and_hessian():
    u = so.Unknowns(np.random.default_rng(0).normal(size=(5, 3)), name="points")
    anchor = u.values + 0.1
    problem = so.OptimizationProblem()
    problem.add_unknowns(u)
    tether = so.Tether(u, stiffness=[1.0, 2.0, 3.0, 4.0, 5.0], anchor=anchor)
    problem.add_energy(tether)
    opt = so.Optimizer(problem, so.DofLayout([u]))
    assert opt.target.energy(opt.target.get()) == pytest.approx(0.5 * 0.01 * 3 * (1 + 2 + 3 + 4 + 5), rel=1e-12)
    g_err, h_err = check_problem_derivatives(opt)
    assert g_err < 1e-8 and h_err < 1e-8
    np.testing.assert_allclose(tether.forces(opt.target.layout.load(opt.target.get())),
                               0.1 * np.array([1, 2, 3, 4, 5])[:, None] * np.ones((5, 3)))


@pytest.mark.parametrize("stiffness", [0, 1], ids=["fixed-beads-as-unknowns", "movable"])
def test_bead_rows_jacobian_and_curvature_over_vertices_and_beads(stiffness):
    ref, mesh, problem, contacts, beads = gel_with_beads(stiffness=1.0)
    mesh.vertices *= 1.3  # some vertices inside the beads: rows of both signs
    opt = so.ShapeOptimizer(problem, mesh)
    target, layout = opt.target, opt.target.layout
    x = target.get()
    state = layout.load(x)
    rows = contacts.rows(state, layout)
    assert rows.jacobian.shape == (mesh.nv * 0 + rows.m, layout.n)
    assert np.any(rows.residual < 0) and np.any(rows.residual > 0)
    columns = some_columns(layout, beads)
    J = central_jacobian(contacts, opt, columns)
    np.testing.assert_allclose(rows.jacobian[:, columns].toarray(), J, atol=1e-7)
    # curvature: d (J^T w) / dx
    w = np.random.default_rng(2).normal(size=rows.m)
    C = contacts.curvature(state, layout, w).toarray()[:, columns]
    np.testing.assert_allclose(C, central_curvature(contacts, layout, x, w, columns), atol=1e-6)


def test_surface_contact_moving_with_the_beads_keeps_the_constraint_contract():
    # the rows, their curvature and the barrier over the vertices and the bead centres together
    ref, mesh, problem, contacts, beads = gel_with_beads(stiffness=1.0, contact="surface")
    assert isinstance(contacts, so.constraints.SurfaceContact) and contacts.moving is beads
    mesh.vertices *= 0.9  # clear of the beads: every row holds, some within the barrier's range
    beads.values += np.random.default_rng(4).normal(scale=0.02, size=beads.values.shape)
    check_constraint(contacts, mesh, unknowns=[beads], n_coords=60, gap=0.2)
    # every bead coordinate, against central differences (the contract samples a few)
    opt = so.ShapeOptimizer(problem, mesh)
    target, layout = opt.target, opt.target.layout
    state = layout.load(target.get())
    rows = contacts.rows(state, layout)
    live = rows.residual < 0.2
    assert 0 < rows.residual.min() and live.sum() > 20
    columns = some_columns(layout, beads)
    np.testing.assert_allclose(rows.jacobian[:, columns].toarray()[live], central_jacobian(contacts, opt, columns)[live],
                               atol=1e-7)
    w = np.where(live, np.random.default_rng(2).normal(size=rows.m), 0.0)
    C = contacts.curvature(state, layout, w).toarray()[:, columns]
    assert np.abs(C[layout.slice(beads)]).max() > 0 and np.abs(C[layout.slice(layout.vertex_block)][:, -36:]).max() > 0
    x = target.get()
    np.testing.assert_allclose(C, central_curvature(contacts, layout, x, w, columns), atol=1e-5)
    # a row depends on x - c alone: translating the gel and the beads together changes nothing
    shifted = x.copy()
    shifted += np.tile([0.3, -0.2, 0.1], x.size // 3)
    np.testing.assert_allclose(contacts.rows(layout.load(shifted), layout).residual, rows.residual, atol=1e-12)
    with pytest.raises(ParameterError, match="n_parts"):
        so.constraints.SurfaceContact(Beads(beads.values, BEAD_RADIUS), moving=so.Unknowns(np.zeros((2, 3))))
    with pytest.raises(ParameterError, match="placed"):  # an obstacle that cannot say where its parts go
        from shapeopt_hydrogel.obstacles import Sphere

        so.constraints.SurfaceContact(Sphere([0.0, 0.0, 3.0], 1.0), moving=so.Unknowns(np.zeros((1, 3))))


def test_bead_barrier_and_spacing_barrier_derivatives_with_movable_beads():
    ref, mesh, problem, contacts, beads = gel_with_beads(stiffness=0.5)
    mesh.vertices *= 0.95  # just clear of the beads, which touch the undeformed ball
    layout = so.DofLayout([so.dofs.VertexBlock(mesh)])
    residual = contacts.rows(layout.load(layout.get()), layout).residual
    assert 0 < residual.min() < 0.5  # vertices within the barrier's range of the beads, none inside
    spacing = next(c for c in problem.constraints if isinstance(c, BeadSpacing))
    barrier_problem = problem.copy(constraints=[])
    bead_barrier = contacts.barrier(0.5, 0.01)
    assert isinstance(bead_barrier, BeadBarrier)
    barrier_problem.add_energy(bead_barrier)
    spacing_barrier = spacing.barrier(0.9, 0.01)
    assert isinstance(spacing_barrier, RowBarrier)
    barrier_problem.add_energy(spacing_barrier)
    opt = so.ShapeOptimizer(barrier_problem, mesh)
    state = opt.target.layout.load(opt.target.get())
    assert bead_barrier.value(state) > 0 and spacing_barrier.value(state) > 0
    g_err, h_err = check_problem_derivatives(opt, n_coords=120)
    assert g_err < 1e-6 and h_err < 1e-5


def test_bead_spacing_rows_and_curvature():
    centers = so.Unknowns([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.3, 1.5, 0.0], [3.0, 3.0, 3.0]], name="c")
    spacing = BeadSpacing(centers, radius=0.6)
    # overlapping pairs keep their start distance, the others may come to touching
    np.testing.assert_allclose(spacing.distance[:3], [1.0, 1.2, 1.2])  # pairs (0,1) (0,2) (0,3)
    problem = so.OptimizationProblem()
    problem.add_unknowns(centers)
    opt = so.Optimizer(problem, so.DofLayout([centers]))
    layout = opt.target.layout
    centers.values += np.random.default_rng(3).normal(scale=0.05, size=centers.values.shape)
    x = opt.target.get()
    J = central_jacobian(spacing, opt, np.arange(x.size))
    np.testing.assert_allclose(spacing.rows(layout.load(x), layout).jacobian.toarray(), J, atol=1e-8)
    w = np.arange(spacing.a.size, dtype=float)
    C = spacing.curvature(layout.load(x), layout, w).toarray()
    assert np.allclose(C, C.T) and np.allclose(C.sum(axis=1), 0)  # translation leaves every row unchanged
    with pytest.raises(ParameterError, match="Unknowns"):
        BeadSpacing(np.zeros((2, 3)), 0.5)


# -- physics ------------------------------------------------------------------------------------
def solve(problem, mesh):
    opt = so.ShapeOptimizer(problem, mesh)
    opt.quiet = True
    opt.etol = 0.0
    return opt.newton(300)


@pytest.fixture(scope="module")
def confined_volumes():
    """Confined volume ratio and bead displacements: fixed beads, then a stiff and a soft
    tether, each started from the fixed-bead equilibrium (its contacts found)."""
    ref, mesh, problem, contacts, _ = gel_with_beads(None)
    result = solve(problem, mesh)
    assert result.converged, result.message
    out = {None: (mesh.measures().sum() / ref.measures().sum(), None, result)}
    for K in (1e4, 0.05):
        ref, start, problem, contacts, beads = gel_with_beads(K)
        start.vertices[:] = mesh.vertices
        result = solve(problem, start)
        assert result.converged, (K, result.message)
        moved = np.linalg.norm(beads.tethered.displacements(), axis=1)
        out[K] = (start.measures().sum() / ref.measures().sum(), moved, result)
        out[K, "beads"] = (beads.tethered, start)
    return out


def test_stiff_tethers_give_the_fixed_bead_answer(confined_volumes):
    fixed, _, _ = confined_volumes[None]
    stiff, moved, result = confined_volumes[1e4]
    assert fixed < 2.0  # the beads hold the gel well below its free ratio of 3
    # c = (3 - V/V_i) / 2 within 0.05 points of the fixed beads'
    assert abs(stiff - fixed) / 2 < 5e-4
    assert np.all(moved < 1e-4) and np.all(moved > 0)


def test_soft_tethers_let_the_gel_push_the_beads_out(confined_volumes):
    fixed, _, _ = confined_volumes[None]
    soft, moved, _ = confined_volumes[0.05]
    assert soft > fixed + 0.01  # less suppression
    assert np.all(moved > 1e-3)  # every bead moved


def test_the_tethers_balance_the_gel_and_report_pressures(confined_volumes):
    tethered, mesh = confined_volumes[0.05, "beads"]
    F = tethered.tether_forces()
    # the gel floats: the beads' forces on it, and so the tethers' pulls, sum to zero
    assert np.linalg.norm(F.sum(axis=0)) < 1e-6 * np.linalg.norm(F, axis=1).sum()
    # each bead is pushed outwards, away from the gel's centre
    outward = np.einsum("bi,bi->b", F, tethered.anchors) / np.linalg.norm(tethered.anchors, axis=1)
    assert np.all(outward > 0)
    areas = tethered.contact_areas(mesh)
    assert np.all(areas > 0)
    p = tethered.pressures(mesh)
    np.testing.assert_allclose(p * areas, np.linalg.norm(F, axis=1), rtol=1e-12)
    assert np.all(np.isfinite(tethered.signed_distance(mesh.vertices))) and isinstance(repr(tethered), str)
    # as an obstacle it is the beads where they are now
    assert np.array_equal(tethered.signed_distance(mesh.vertices), Beads(tethered.centers, BEAD_RADIUS).signed_distance(
        mesh.vertices)) and tethered.kind == "bead" and tethered.n_parts == len(tethered.centers)


@pytest.mark.benchmark
def test_the_tethered_beads_example_recovers_the_fixed_beads_and_falls_with_K(tmp_path):
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "examples" / "tethered_beads.py"
    spec = importlib.util.spec_from_file_location("tethered_beads", path)
    example = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(example)
    rows, c_fixed = example.main(["--stiffness", "1000", "1", "0.1", "--out", str(tmp_path)])
    assert all(row[-1] for row in rows)
    c = [row[1] for row in rows]
    assert abs(c[0] - c_fixed) < 0.1 and c[0] > c[1] > c[2]
    assert (tmp_path / "tethered_beads.png").exists()


@pytest.mark.benchmark  # 41 s on 2 cores: tethered beads on the whole surface are also solved by
# tests/study/test_contact_mode.py and the tethered scene of tests/study/test_sweep_checkpoint.py
def test_tethered_beads_held_on_the_whole_surface_move_and_stay_out_of_every_face(monkeypatch):
    from shapeopt.geometry import check_geometry
    from shapeopt.optimize.newton import NewtonStepper

    ref, mesh, problem, _, _ = gel_with_beads(None, contact="surface")
    fixed = solve(problem, mesh)
    assert fixed.converged, fixed.message
    out = {}
    chosen = []  # (first trial, winner) of every cut step that tried the re-solved direction
    resolved_step = NewtonStepper._resolved_step

    def recording(self, point, t, alpha0):
        winner = resolved_step(self, point, t, alpha0)
        chosen.append((t, winner[0]))
        return winner

    monkeypatch.setattr(NewtonStepper, "_resolved_step", recording)
    for K in (1e4, 0.05):
        ref, start, problem, contacts, beads = gel_with_beads(K, contact="surface")
        start.vertices[:] = mesh.vertices
        result = solve(problem, start)
        assert result.converged and result.relative_force < 1e-8, (K, result.message)
        tethered = beads.tethered
        report = check_geometry(start, [tethered], held="surface")
        depths = [c.depth for c in report.obstacles if c.depth is not None]
        assert report.ok and max(depths) <= 1e-6 * BEAD_RADIUS  # no point of any face inside a moved bead
        out[K] = (start.measures().sum() / ref.measures().sum(), np.linalg.norm(tethered.displacements(), axis=1))
    V_fixed = mesh.measures().sum() / ref.measures().sum()
    assert abs(out[1e4][0] - V_fixed) / 2 < 5e-4 and np.all(out[1e4][1] < 1e-4)  # stiff tethers: the fixed beads
    assert out[0.05][0] > V_fixed + 0.01 and np.all(out[0.05][1] > 1e-3)  # soft ones yield
    # a step cut at a large shift tried the direction that holds the released contacts too, and
    # kept the trial of lower energy (stiff tethers: 42 iterations with it, 60 without)
    assert any(winner is not first for first, winner in chosen)
    assert all(winner is first or first is None or winner.energy < first.energy for first, winner in chosen)
