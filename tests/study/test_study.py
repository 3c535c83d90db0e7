"""Proofs of the confined-bead pipeline on tiny meshes (shapeopt_hydrogel.study)."""

import numpy as np
import pytest

from shapeopt.errors import ParameterError
from shapeopt_hydrogel import analysis as an
from shapeopt_hydrogel.study import ConfinementParameters, run_confinement, run_free, swelling_suppression

TINY = dict(mesh_size=0.5, surface_mesh_size=0.5, image_resolution=24, error_estimate="none", sensitivities=False)


@pytest.fixture(scope="module")
def suppression():
    """c for N_b = 5, 20, 40 at R_b = 0.7, r_sw = 3 (same mesh; iteration cap keeps it fast)."""
    # the surface must be fine enough that boundary facets cannot slip between beads
    params = dict(TINY, surface_mesh_size=0.3)
    return {n: run_confinement(ConfinementParameters(beads=n, max_iterations=150, **params), progress=False,
                               outputs=("summary",))
            for n in (5, 20, 40)}


def test_swelling_suppression_formula():
    assert swelling_suppression(1.0, 3.0, 2.0) == pytest.approx(50.0)
    assert swelling_suppression(1.0, 3.0, 3.0) == 0.0
    with pytest.raises(ParameterError):
        swelling_suppression(1.0, 1.0, 1.0)


def test_parameters_are_validated():
    with pytest.raises(ParameterError, match="bead_radius"):
        ConfinementParameters(bead_radius=-1)
    with pytest.raises(ParameterError, match="method"):
        ConfinementParameters(method="magic")


def test_free_equilibrium_has_identity_strain_and_swells_by_r_sw():
    res = run_free(ConfinementParameters(**TINY), progress=False)
    assert res.stage.converged
    assert res.V_free / res.V_i == pytest.approx(3.0, rel=1e-6)
    inv = an.strain_invariants(res.free, res.free.copy())
    assert np.max(np.abs(inv.I1 - 3.0)) < 1e-8 and np.max(np.abs(inv.I3 - 1.0)) < 1e-8


@pytest.mark.benchmark  # 24 s on 2 cores: three studies; c's growth with N_b is also the fig. 4 cases' below
def test_suppression_increases_with_bead_count(suppression):
    c = [suppression[n].c for n in (5, 20, 40)]
    assert 0.0 < c[0] < c[1] < c[2] < 100.0
    assert suppression[20].closest_bead_distance < 2 * 0.7  # 20 beads of 0.7 on the shell overlap


def test_strain_is_localized_at_the_surface():
    res = run_confinement(ConfinementParameters(beads=10, max_iterations=200, mesh_size=0.4, surface_mesh_size=0.3,
                                                error_estimate="none", sensitivities=False),
                          progress=False, outputs=("summary",))
    assert res.stages["confined"].converged
    I1, I3 = res.analysis.I1, res.analysis.I3
    centres = an.element_centroids(res.confined)
    r = np.linalg.norm(centres - an.gel_centroid(res.confined), axis=1)
    r = r / r.max()
    inner, outer = r < 1 / 3, r > 2 / 3
    assert inner.sum() >= 10 and outer.sum() >= 10
    assert I1[outer].mean() > I1[inner].mean()
    # The shear is localized: I1 / (3 I3^(1/3)) is 1 exactly for a pure volume change (AM-GM on
    # the stretches) and grows with shear.  With the network's shear stiffness (the default)
    # the confined core is compressed almost isotropically relative to the free gel (measured
    # 1.0004, I3 ~ 0.42) while the outer third shears (measured 1.05).  The paper's "core I3
    # near 1" belongs to its volume-only energy, under which this mesh lets the gel slip past
    # the beads altogether (docs/study.md).
    shear = I1 / (3.0 * np.cbrt(I3))
    assert shear[inner].mean() == pytest.approx(1.0, abs=0.01)
    assert shear[outer].mean() > shear[inner].mean() + 0.02
    assert 0.2 < I3[inner].mean() < 1.0


def test_few_separated_beads_press_a_hertzian_contact():
    """Four beads of R_b = 0.5 (well apart) on a gel swelling to r_sw = 2: over the whole
    contact the bead-averaged pressure (from the whole energy) follows p = a sqrt(1 - (d/d0)^2).
    Held at the vertices, where each vertex's force is its own push: held on the whole
    surface a face's push is shared among its vertices, which on this coarse surface scatters
    the binned pressure (R^2 0.858; 0.94-0.98 on the default mesh, the Fig. 4 cases below)."""
    from shapeopt_hydrogel.analysis import fit_hertz

    res = run_confinement(ConfinementParameters(beads=4, bead_radius=0.5, swelling_ratio=2.0, mesh_size=0.4,
                                                surface_mesh_size=0.2, image_resolution=24, contact="vertices",
                                                error_estimate="none", sensitivities=False),
                          progress=False, outputs=("summary", "contact"))
    assert res.stages["confined"].converged
    profile = res.analysis.contact_profile
    fit = fit_hertz(profile.d, profile.mean)
    assert fit.n_points >= 10
    assert fit.r_squared > 0.9  # measured 0.951 on this mesh (near the centre alone the bins hold 1-3 vertices)
    assert fit.a > 0 and 0.4 < fit.d0 < 1.0  # measured d0 = 0.66 R_b


@pytest.mark.parametrize("contact, resumed_iterations", [("vertices", 6), ("surface", 12)])
def test_a_solve_restarted_at_its_answer_keeps_it(contact, resumed_iterations):
    """Warm starts are idempotent: from the converged state the solve recognises its contacts
    and stops at once; from a state a little off it, it resumes with the active set (no
    barrier phases) and comes back to the same answer.  On the whole surface the nudge
    moves the faces a nudge off their bounds, which the resumption must reach out to
    (measured: 11 iterations; it had restarted the barrier, 100)."""
    from shapeopt_hydrogel.study import confinement_case
    from shapeopt_hydrogel.study.solver import confine

    params = ConfinementParameters(beads=6, bead_radius=0.6, mesh_size=0.4, image_resolution=16, error_estimate="none", sensitivities=False)
    case, _ = confinement_case(params, outputs=(), progress=False)
    solve = dict(progress=False, extra_energies=case.energies, contact=contact, **case.solver.as_dict())
    first, stage = confine(case.reference, case.gel, case.obstacles, **solve)
    assert stage.converged and stage.active_contacts > 0 and stage.relative_force < 1e-10
    again, restart = confine(case.reference, case.gel, case.obstacles, start=first.vertices, **solve)
    assert restart.converged and restart.iterations == 0
    assert np.array_equal(again.vertices, first.vertices)
    nudged = first.vertices + 1e-6 * np.random.default_rng(0).normal(size=first.vertices.shape)
    near, resumed = confine(case.reference, case.gel, case.obstacles, start=nudged, **solve)
    # (a few iterations: Newton's first steps are damped, by 1e-3 of the Hessian's scale)
    assert resumed.converged and resumed.iterations <= resumed_iterations and resumed.method == "newton"
    # the first answer met the force test at 5.8e-11, the resumed one at 1e-13: they differ
    # by what the first one's residual allows (1.8e-10 here), not by another equilibrium
    assert np.abs(near.vertices - first.vertices).max() < 1e-9


@pytest.mark.parametrize("contact", ["vertices", "surface"])
def test_contact_forces_come_from_the_whole_energy(contact):
    """At the confined equilibrium minus the gradient of the *whole* energy (gel and network
    shear) pushes through the beads' centres (held at the vertices: along their normals at
    each vertex) and vanishes on the free surface; the gel's part alone does neither (the
    network shear carries part of the load)."""
    from shapeopt_hydrogel import analysis as an

    res = run_confinement(ConfinementParameters(beads=6, bead_radius=0.6, mesh_size=0.4, image_resolution=16, error_estimate="none", sensitivities=False,
                                                contact=contact), progress=False, outputs=("summary", "forces"))
    a = res.analysis
    assert res.stages["confined"].converged and a.contacts.sum() > 10
    peak = np.linalg.norm(a.forces, axis=1).max()
    # the held rotation's reaction (the facets' torque) is taken out first: without that the
    # free surface would carry it, a few thousandths of the peak
    assert res.parameters.hold_rotation and 0 < a.held_force < 1e-2 * peak
    assert a.free_surface_force < 1e-9 * peak
    # no torque about the centres (measured 9e-15 at the vertices, 1.2e-13 on the surface);
    # per vertex, the shares of a face's push are along the normal at its contact point, not
    # at the vertex (measured 0.11 on the surface)
    assert a.torque_fraction < 1e-9
    if contact == "vertices":
        assert a.tangential_fraction < 1e-6
    else:
        assert a.tangential_fraction > 1e-3
    assert np.all(np.linalg.norm(a.forces[~a.contacts], axis=1) == 0)
    # the gel's gradient alone, on the same state: tangential at the contacts, and nonzero on
    # the free surface, where the network shear balances it
    from shapeopt_hydrogel.study.model import gel_functional
    from shapeopt_hydrogel import Beads

    gel_only = an.contact_forces(gel_functional(res.reference, res.parameters), res.confined)
    beads = Beads(res.bead_centers, 0.6)
    assert an.tangential_fraction(gel_only[a.contacts], an.obstacle_normals(res.confined, [beads])[a.contacts]) > 0.05
    free_surface = np.linalg.norm(gel_only, axis=1)[~a.contacts]
    assert free_surface.max() > 1e-3 * peak


@pytest.mark.parametrize("beads, bead_radius, swelling_ratio, c_measured", [
    # 17 s each on 2 cores: the default case stays in the suite, the others are slow studies
    (20, 0.7, 3.0, 78.66), pytest.param(20, 0.5, 2.4, 69.69, marks=pytest.mark.benchmark),
    # the slowest (47 s on 2 cores): small beads on the default surface are also held by
    # tests/study/test_trust.py::test_small_beads_hold_on_the_default_surface
    pytest.param(40, 0.3, 3.0, 81.76, marks=pytest.mark.benchmark),
    pytest.param(30, 0.7, 2.4, 83.02, marks=pytest.mark.benchmark)],
    ids=["default", "20x0.5", "40x0.3", "30x0.7"])
def test_the_papers_fig4_cases_converge_and_pass_every_check(beads, bead_radius, swelling_ratio, c_measured):
    """The default case and the paper's three Fig. 4 cases at the default resolution, held on
    the whole surface (the default): converged by the force test, every geometric check
    passed (no face inside a bead, no bead centre inside, no inverted element), forces
    through the beads' centres, and a Hertzian pressure at the contacts (R^2 measured 0.975,
    0.958, 0.940, 0.974; the gel's rotation held, the default).  Held at the vertices c was
    75.77, 64.73, 78.93 and 79.99 % (docs/speed-accuracy.md)."""
    res = run_confinement(ConfinementParameters(beads=beads, bead_radius=bead_radius, swelling_ratio=swelling_ratio,
                                                image_resolution=16), progress=False, outputs=("summary",))
    st = res.stages["confined"]
    assert st.converged and st.relative_force < 1e-10
    assert res.geometry["confined"].ok and not res.geometry["confined"].centers_inside
    assert 0 < res.c < 100 and res.c == pytest.approx(c_measured, abs=0.05)
    a = res.analysis
    assert a.torque_fraction < 1e-9 and a.free_surface_force < 1e-9 * np.abs(a.forces).max()
    assert all(c.held == "surface" for c in res.geometry["confined"].obstacles)
    assert res.geometry["confined"].deepest_face <= 1e-6 * bead_radius
    assert a.hertz is not None and a.hertz.r_squared > 0.93
    # its error bar, from the same case on the ball of twice the edge lengths: c falls as the
    # mesh is refined (the whole surface held), so the coarser mesh's c lies above
    error = res.mesh_error
    assert error.method == "coarser-mesh pair" and error.coarse_converged
    assert error.c_coarse > res.c and 0.5 < res.c_error < 10 and error.extrapolated == pytest.approx(res.c - res.c_error)
    if beads == 20 and bead_radius == 0.7:
        # measured: 78.66 +- 3.49 %, against c_inf 74.27 +- 0.83 % of the default mesh refined
        # twice (an effectivity of 0.80: benchmarks/bench_mesh_error.py, docs/speed-accuracy.md)
        assert res.c_error == pytest.approx(3.494, abs=0.01) and error.coarse_tetrahedra < res.mesh_stats["tetrahedra"] / 4
