"""Newton with obstacles as a strategy over public runs: one budget, one continuous
iteration count for callbacks, one chained history."""

import numpy as np
import pytest

import droplet2d


@pytest.mark.parametrize("iterations", [150, 6])
def test_phases_share_one_budget_and_one_iteration_count(iterations):
    seen = []
    mesh, result = droplet2d.droplet(aspect=1.0, method="newton", iterations=iterations, gravity=2.0, floor=-0.9,
                                     callback=lambda state: seen.append(state.iteration))
    assert result.iterations <= iterations
    assert seen == list(range(1, result.iterations + 1))  # continuous across the phases
    assert result.history.shape == result.force_history.shape == result.times.shape == (result.iterations + 1,)
    assert np.all(np.diff(result.times) >= 0)
    assert result.method.startswith("newton (")


def test_a_callback_stop_ends_every_phase():
    calls = []

    def stop_at_four(state):
        calls.append(state.iteration)
        return state.iteration == 4

    _, result = droplet2d.droplet(aspect=1.0, method="newton", iterations=150, gravity=2.0, floor=-0.9,
                                  callback=stop_at_four)
    assert result.criterion == "callback" and result.iterations == 4 and calls == [1, 2, 3, 4]


def test_the_active_set_alone_is_a_plain_newton_run():
    _, result = droplet2d.droplet(aspect=1.0, method="newton", iterations=150, gravity=2.0, floor=-0.9,
                                  contact="active-set")
    assert result.method == "newton"


def swelling_gel(surface_h):
    """A coarse unit ball of gel that swells by r_sw = 3 (free radius 1.44), with its
    network's shear stiffness: ``(mesh, problem)``, no constraints yet."""
    import shapeopt as so
    from shapeopt_hydrogel import Hydrogel, NetworkShear, phi0_for_swelling_ratio

    ref = so.meshgen.ball(1.0, h=0.6, surface_h=surface_h)
    gel = Hydrogel(ref, phi0=phi0_for_swelling_ratio(3.0), a=0.0, b=1.0, c=0.499, d=-1.0, phiref=0.0359465)
    mesh = ref.copy()
    prob = so.OptimizationProblem(mesh)
    prob.add_energy(gel)
    prob.add_energy(NetworkShear.for_gel(gel))
    return mesh, prob


def _gel_beside_a_wall(both_sides=False):
    """A gel swelling by r_sw = 3 (free radius 1.44) beside the plane x = -1, and with
    ``both_sides`` between the planes x = -1 and x = 1 (a coarse ball): ``(mesh, optimizer)``.
    Beside one wall it may float clear of it (the energy ignores translations); between two it
    must press on both."""
    import shapeopt as so
    from shapeopt_hydrogel import Plane

    mesh, prob = swelling_gel(surface_h=0.6)
    walls = [Plane((1, 0, 0), -1.0)] + ([Plane((-1, 0, 0), -1.0)] if both_sides else [])
    for wall in walls:
        prob.add_constraint(wall.constraint(so.Selection(mesh, boundary=True)))
    opt = so.ShapeOptimizer(prob, mesh)
    opt.quiet = True
    return mesh, opt


def test_a_budget_spent_on_the_barrier_is_not_convergence():
    # with two barrier phases (gap 0.1, then 0.01) the first of this gel beside a wall
    # converges in exactly 16 iterations; with a budget of 16 the narrower barrier and the
    # exact (active-set) problem are never solved, so the run must say it stopped on its
    # budget, not that it converged
    def run(n):
        opt = _gel_beside_a_wall()[1]
        opt.contact_gap = 0.01
        return opt.newton(n, etol=0.0, gtol=1e-10)

    results = {n: run(n) for n in (16, 200)}
    assert results[200].converged and results[200].iterations == 16  # the first barrier took them all
    assert results[16].iterations == 16 and not results[16].converged and results[16].criterion == "maxiter"
    # with one barrier phase (the default) its minimum is checked against the exact problem
    # at once: this gel floats clear of the wall, so it is the answer
    one = _gel_beside_a_wall()[1].newton(20, etol=0.0, gtol=1e-10)
    assert one.converged and one.iterations == 20


def test_a_short_trial_leaves_a_contact_ahead_short_of_its_bound():
    """The step's first trial holds every contact its direction was computed with; a shorter
    one, after that was rejected, holds a contact ahead only from the length that reaches it,
    instead of snapping it onto its bound from wherever it is."""
    from types import SimpleNamespace

    import scipy.sparse as sp

    from shapeopt.optimize.newton import NewtonStepper

    rows = SimpleNamespace(onesided=np.array([True, True, True, False]),
                           residual=np.array([0.0, 0.5, 0.2, 0.0]),
                           jacobian=sp.csr_matrix(np.eye(4)))
    point = SimpleNamespace(rows=rows, active=np.array([True, False, False, True]))
    stepper = NewtonStepper.__new__(NewtonStepper)
    stepper.held = np.array([True, True, False, True])  # row 1 predicted to be hit, row 2 not
    d = np.array([0.0, -1.0, -0.1, 0.0])  # row 1 reaches its bound at alpha = 0.5
    hold = stepper._held_rows(point, d, alpha0=0.8)
    assert hold(0.8).tolist() == [True, True, False, False]  # the first trial: the direction's contacts
    assert hold(0.4).tolist() == hold(0.1).tolist() == [True, False, False, False]
    assert hold(0.5).tolist() == [True, True, False, False]
    # a row ahead that the direction moves away from is held by no shortened trial
    assert stepper._held_rows(point, -d, alpha0=1.0)(0.5).tolist() == [True, False, False, False]
    # without rows ahead the held rows are a plain mask
    stepper.held = np.array([True, False, False, True])
    assert stepper._held_rows(point, d, alpha0=1.0).tolist() == [True, False, False, False]


def test_the_barrier_strategy_finishes_with_one_contact_round_unless_told_otherwise(monkeypatch):
    import shapeopt as so
    from shapeopt.optimize import newton

    rounds = []
    init = newton.NewtonStepper.__init__

    def recording(self, *args, **kwargs):
        init(self, *args, **kwargs)
        rounds.append(self.contact_rounds)

    monkeypatch.setattr(newton.NewtonStepper, "__init__", recording)
    results = {}
    for contact, given in (("barrier", None), ("active-set", None), ("barrier", 3)):
        rounds.clear()
        mesh, opt = _gel_beside_a_wall(both_sides=True)
        results[contact, given] = opt.newton(300, etol=0.0, gtol=1e-10, contact=contact, contact_rounds=given)
        expected = given if given is not None else (1 if contact == "barrier" else 12)
        assert rounds and set(rounds) == {expected}
        # the answer, checked on its geometry: pressed on both walls, no vertex past either
        x = mesh.vertices[:, 0]
        assert np.abs(x).max() <= 1.0 + 1e-10
        assert np.count_nonzero(x < -1.0 + 1e-8) >= 3 and np.count_nonzero(x > 1.0 - 1e-8) >= 3
    assert all(r.converged and r.relative_force <= 1e-10 and r.min_multiplier >= 0 for r in results.values())
    # one and three contact rounds after the barrier reach the same answer; the active set
    # alone, from the same start, may settle on another of the pressed gel's equilibria
    one, three = results["barrier", None].energy, results["barrier", 3].energy
    assert abs(one - three) <= 1e-12 * abs(one)
    with pytest.raises(so.ShapeOptError, match="contact_rounds"):
        so.optimize.methods.NewtonOptions(contact_rounds=0)


def test_the_preconditioner_is_factored_with_the_rows_each_direction_holds(monkeypatch):
    """A factorization made with other constraint rows held by the penalty is stale at once
    (their penalty dominates it, and CG with it moved the study's gel by a thousandth of a
    Newton step): every direction is computed with a preconditioner factored for the rows it
    holds.  (The walls' rows are held by projection by default, which needs no such rule:
    tests/optimize/test_tangent.py; here they take the penalty.)"""
    from shapeopt.optimize.newton import NewtonStepper

    original = NewtonStepper._direction
    seen = []

    def direction(self, point, active):
        dx = original(self, point, active)
        if self.preconditioner is not None:
            seen.append((active.copy(), self.factored_rows.copy()))
        return dx

    monkeypatch.setattr(NewtonStepper, "_direction", direction)
    _, opt = _gel_beside_a_wall(both_sides=True)
    result = opt.newton(200, contact="active-set", vertex_rows="penalty")
    assert result.converged
    held = [tuple(np.flatnonzero(a)) for a, _ in seen]
    assert len(set(held)) > 2  # the contacts changed along the way
    for active, factored in seen:
        np.testing.assert_array_equal(active, factored)


def test_one_barrier_phase_reaches_the_equilibrium_of_two():
    """The default one barrier phase (contact_gap 0.1) and the tenfold schedule down to 0.01
    end at the same equilibrium of a gel pressed between two walls, both converged by the
    force test at the default settings (the default etol does not stop Newton while its force
    still falls tenfold a step), pressed on both walls and past neither."""
    import shapeopt as so

    ends = {}
    for gap in (0.1, 0.01):
        mesh, opt = _gel_beside_a_wall(both_sides=True)
        opt.contact_gap = gap
        result = opt.newton(300)
        assert result.converged and result.criterion == "gtol" and result.relative_force <= 1e-8
        x = mesh.vertices[:, 0]
        assert np.abs(x).max() <= 1.0 + 1e-10
        assert np.count_nonzero(x < -1.0 + 1e-8) >= 3 and np.count_nonzero(x > 1.0 - 1e-8) >= 3
        ends[gap] = result.energy, so.Volume().total(mesh)
    # (the vertices may differ: the gel slides freely along the walls)
    assert ends[0.1][0] == pytest.approx(ends[0.01][0], rel=1e-11)
    assert ends[0.1][1] == pytest.approx(ends[0.01][1], rel=1e-8)


def test_multigrid_preconditioned_newton_reaches_an_equilibrium():
    """Algebraic multigrid in place of a factorization (``linear_solver="amg"``, what ``auto``
    uses on the largest meshes), with a coarse grid small enough that this mesh gets a
    hierarchy of its own.  Free swelling has one minimum: multigrid's Newton ends at
    SuperLU's energy.  Pressed between two walls the gel has several equilibria, and the
    path decides which (as for the contact strategies above): multigrid's is converged by the
    force test, pressed on both walls and past neither.  (On the study's meshes, 10^4 to
    1.1*10^5 tetrahedra, it gave PARDISO's c to 1e-10: docs/speed-accuracy.md.)"""
    import shapeopt as so
    from shapeopt.optimize.linalg import AMG

    multigrid = AMG(max_coarse=40)
    energies = {}
    for name, backend in (("superlu", "superlu"), ("amg", multigrid)):
        mesh, prob = swelling_gel(surface_h=0.6)
        opt = so.ShapeOptimizer(prob, mesh)
        opt.quiet = True
        result = opt.newton(100, gtol=1e-10, linear_solver=backend)
        assert result.converged and result.relative_force <= 1e-10, name
        energies[name] = result.energy, so.Volume().total(mesh)
    assert energies["amg"][0] == pytest.approx(energies["superlu"][0], rel=1e-12)
    assert energies["amg"][1] == pytest.approx(energies["superlu"][1], rel=1e-9)
    mesh, opt = _gel_beside_a_wall(both_sides=True)
    result = opt.newton(300, gtol=1e-10, linear_solver=multigrid)
    assert result.converged and result.relative_force <= 1e-10 and result.min_multiplier >= 0
    x = mesh.vertices[:, 0]
    assert np.abs(x).max() <= 1.0 + 1e-10
    assert np.count_nonzero(x < -1.0 + 1e-8) >= 3 and np.count_nonzero(x > 1.0 - 1e-8) >= 3


def test_a_start_is_pushed_clear_by_less_where_the_full_push_fails(monkeypatch):
    """A start whose elements at the contacts sit near the edge of the energy's domain (a
    continuation's previous answer) is pushed clear of its bounds by less, rather than
    refused; when every push fails the last failure is raised."""
    from shapeopt.errors import OptimizationError
    from shapeopt.optimize.contact import BarrierContact

    margins = []
    push = BarrierContact._push_clear

    def failing_above(limit):
        def pushed(target, settings, x0, margin):
            margins.append(margin)
            if margin > limit:
                raise OptimizationError("pushing the start clear of its obstacles leaves the energy infinite")
            return push(target, settings, x0, margin)
        return pushed

    monkeypatch.setattr(BarrierContact, "_push_clear", staticmethod(failing_above(1e-5)))
    mesh, opt = _gel_beside_a_wall(both_sides=True)
    result = opt.newton(300, etol=0.0, gtol=1e-10, contact="barrier")
    assert result.converged and margins == [pytest.approx(1e-4), pytest.approx(1e-6)]
    margins.clear()
    monkeypatch.setattr(BarrierContact, "_push_clear", staticmethod(failing_above(0.0)))
    mesh, opt = _gel_beside_a_wall(both_sides=True)
    with pytest.raises(OptimizationError, match="energy infinite"):
        opt.newton(300, etol=0.0, gtol=1e-10, contact="barrier")
    assert len(margins) == len(BarrierContact.CLEAR_FRACTIONS)


@pytest.mark.parametrize("rounds", [1, 3])
def test_a_released_contact_the_step_pushes_back_in_is_held_by_its_direction(monkeypatch, rounds):
    """A contact on its bound that a Newton step holds is held by its direction too, in every
    round: snapping it back onto its bound would undo the step to first order at every length
    (the crawl of surface contact, whose faces tilt about their contacts)."""
    from shapeopt.optimize import newton

    mismatches, released = [], []
    direction = newton.NewtonStepper._direction_with_contacts
    tol = 1e-8  # the engine's activetol

    def on_their_bound(self, point):
        dxf = direction(self, point)
        if dxf is not None and not isinstance(dxf, str) and self.rel_shift <= newton.NewtonStepper.RELEASE_SHIFT:
            rows, free = point.rows, self.engine.target.free
            held = self.held & rows.onesided & (rows.residual < tol)
            released.append(int(np.count_nonzero(held & ~point.active)))
            moved = rows.jacobian[held][:, free] @ dxf + rows.residual[held]
            mismatches.append(float(np.abs(moved).max(initial=0.0)) / max(float(np.abs(dxf).max()), 1e-300))
        return dxf

    monkeypatch.setattr(newton.NewtonStepper, "_direction_with_contacts", on_their_bound)
    _, opt = _gel_beside_a_wall(both_sides=True)
    result = opt.newton(300, etol=0.0, gtol=1e-10, contact="active-set", contact_rounds=rounds)
    assert result.converged and result.relative_force <= 1e-10
    assert max(released) > 0  # released contacts were pushed back in: the case this is about
    assert max(mismatches) <= 1e-5
