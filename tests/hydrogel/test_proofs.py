"""Physical proofs of the hydrogel plugin composed with other energies and obstacles (issue 4):
Laplace balance with surface tension, gravity against a wall, walls and bead cages, a swelling
bilayer against Timoshenko's formula, the extremes, and free swelling of a one-tetrahedron mesh.

Each test states its tolerance and where it comes from.  Meshes are small (about 100 to 1000
elements) so that the file runs in seconds.
"""

import warnings

import numpy as np
import pytest
from scipy.optimize import brentq, minimize_scalar

import shapeopt as so
from shapeopt_hydrogel import (
    Beads,
    Hydrogel,
    NetworkShear,
    NoEquilibriumError,
    Plane,
    Sphere,
    element_pressure_of_phi,
    energy_per_reference_measure,
    phi0_for_swelling_ratio,
    place_beads,
    swelling_ratio,
)

PAPER = dict(a=0.0, b=1.0, c=0.499, d=-1.0, phiref=0.0359465)


@pytest.fixture(autouse=True)
def _quiet_domain_warnings():
    # Newton's trial steps may leave the energy's domain (phi >= 1): the optimizer rejects
    # them and the Hydrogel warns each time; the assertions below check the accepted states.
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", so.ShapeOptWarning)
        yield


def coarse_ball(dim=3, h=0.6, center=None):
    if dim == 2:
        return so.meshgen.ball(1.0, h=0.2, dim=2, center=center)
    return so.meshgen.ball(1.0, h=h, surface_h=h, center=center)


def optimize(ref, energies, obstacles=(), iterations=100, callback=None, etol=0.0, gtol=1e-10):
    """Newton on a copy of ``ref`` with ``energies`` [(functional, prefactor)] and one-sided
    obstacle constraints on the boundary vertices, run to the force test (``gtol``, relative;
    no stop on the energy by default); returns (mesh, result)."""
    mesh = ref.copy()
    prob = so.OptimizationProblem(mesh)
    for functional, prefactor in energies:
        prob.add_energy(functional, prefactor=prefactor)
    boundary = so.Selection(mesh, boundary=True)
    for obstacle in obstacles:
        prob.add_local_constraint(obstacle, selection=boundary, onesided=True)
    opt = so.ShapeOptimizer(prob, mesh)
    opt.quiet = True
    opt.etol = etol
    opt.gtol = gtol
    result = opt.newton(iterations, callback=callback)
    return mesh, result


def volume(mesh):
    return float(mesh.measures(mesh.max_grade).sum())


# ---------------------------------------------------------------------------------------
# gel + surface tension: Laplace balance P(phi) + sigma dA/dV = 0
# ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("dim", [2, 3], ids=["2D", "3D"])
@pytest.mark.parametrize("sigma", [0.02, 0.05, 0.1])
def test_surface_tension_laplace_balance(dim, sigma):
    ref = coarse_ball(dim, h=0.4)
    phi0 = 0.6
    gel = Hydrogel(ref, phi0=phi0, **PAPER)
    mesh, result = optimize(ref, [(gel, 1.0), (so.SurfaceTension(sigma), 1.0)])
    assert result.converged
    V_i, A_i, V = volume(ref), so.SurfaceTension(1.0).total(ref), volume(mesh)

    def pressure(V):  # the uniform gel's P(phi) at total volume V
        return element_pressure_of_phi(phi0 * V_i / V, phi0=phi0, **PAPER)

    radius = (lambda V: (3 * V / (4 * np.pi)) ** (1 / 3)) if dim == 3 else (lambda V: np.sqrt(V / np.pi))
    # continuum: dA/dV = (dim - 1) / R with R from the volume
    V_continuum = brentq(lambda V: pressure(V) + sigma * (dim - 1) / radius(V), 1.0001 * V_i, 6 * V_i)
    # the discrete mesh's own relation: a self-similar mesh has A = A_i s^(dim-1), V = V_i s^dim,
    # so dA/dV = ((dim - 1) / dim) (A_i / V_i) / s
    V_discrete = brentq(
        lambda V: pressure(V) + sigma * (dim - 1) / dim * (A_i / V_i) / (V / V_i) ** (1 / dim), 1.0001 * V_i, 6 * V_i
    )
    # surface tension must have held the gel below its free volume
    assert V < 0.99 * V_i * gel.free_swelling_ratio()
    # Against the discrete relation: the 2D disk's boundary is a regular polygon, so its
    # equilibrium is exactly self-similar (measured 2e-15; tolerance 1e-9).  The 3D ball's
    # irregular surface triangulation is not, and the equilibrium deviates from a scaled copy
    # by 0.5-1e-4 in radius (measured); tolerance 3e-4.
    assert radius(V) == pytest.approx(radius(V_discrete), rel=1e-9 if dim == 2 else 3e-4)
    # Against the continuum sphere: an inscribed polyhedron/polygon's A/V differs from 3/R
    # (2/R) at O(h^2): measured 1.6e-4-5.4e-4 (2D, h=0.2) and 0.9e-3-1.5e-3 (3D, h=0.4);
    # tolerance 3e-3 (h^2 / 50 in 3D).
    assert radius(V) == pytest.approx(radius(V_continuum), rel=3e-3)


# ---------------------------------------------------------------------------------------
# gel + gravity on a wall
# ---------------------------------------------------------------------------------------
def test_gravity_settles_the_gel_on_a_wall_and_heavier_sits_lower():
    # Gravity's mass is per reference volume (fixed as the gel swells).  The Hydrogel energy
    # has no shear stiffness (element volumes only): a LinearElasticity term gives the gel a
    # shape, otherwise it would spread into a flat puddle.
    ref = coarse_ball(3, center=(0.0, 0.0, 1.0))
    gel = Hydrogel(ref, phi0=0.3, **PAPER)
    wall = Plane((0, 0, 1), 0.0)
    centres = []
    for density in (0.05, 0.1, 0.2):
        lowest = []

        def record(state):
            lowest.append(state.x.reshape(-1, 3)[:, 2].min())

        mesh, result = optimize(
            ref,
            [(gel, 1.0), (so.Gravity(density, 1.0, reference=ref), 1.0), (so.LinearElasticity(ref), 0.1)],
            obstacles=[wall],
            iterations=300,
            callback=record,
        )
        assert result.converged
        # never crosses the wall: every accepted state and the final one, to the active-set
        # tolerance of the reprojection (ctol 1e-10; tolerance 1e-9)
        assert len(lowest) == result.iterations and min(lowest) > -1e-9
        assert mesh.vertices[:, 2].min() > -1e-9
        # settles on it: some vertex touches the wall
        assert mesh.vertices[:, 2].min() < 1e-8
        w = mesh.measures(3)
        centres.append(float(w @ mesh.vertices[mesh.cells(3)].mean(axis=1)[:, 2] / w.sum()))
    assert centres[0] > centres[1] > centres[2] > 0.0


def test_where_the_origin_is_does_not_change_the_gel_on_a_wall():
    """The same gel on the same wall, both lifted by 5: the same swelling and the same shape,
    lifted.  (With a density per current volume the lifted gel is charged for swelling in
    proportion to its height and swells less.)"""
    states = []
    for height in (0.0, 5.0):
        ref = coarse_ball(3, center=(0.0, 0.0, 1.0 + height))
        gel = Hydrogel(ref, phi0=0.3, **PAPER)
        mesh, result = optimize(ref, [(gel, 1.0), (so.Gravity(0.1, 1.0, reference=ref), 1.0),
                                      (so.LinearElasticity(ref), 0.1)],
                                obstacles=[Plane((0, 0, 1), height)], iterations=300)
        assert result.converged
        states.append((mesh.vertices - [0.0, 0.0, height], so.Volume().total(mesh) / so.Volume().total(ref)))
    (grounded, swelling), (lifted, lifted_swelling) = states
    assert lifted_swelling == pytest.approx(swelling, rel=1e-8)
    assert np.allclose(lifted, grounded, atol=1e-7)
    assert 1.5 < swelling < gel.free_swelling_ratio()


def test_a_caged_gel_and_its_beads_translated_give_the_same_answer():
    """Six beads around the gel, held on the whole surface, everything moved by (5, -3, 2): the
    same confined volume and the same shape, moved."""
    from shapeopt.constraints import MeanRotation, SurfaceContact
    from shapeopt_hydrogel.obstacles import Beads

    directions = np.vstack([np.eye(3), -np.eye(3)])
    states = []
    for shift in (np.zeros(3), np.array([5.0, -3.0, 2.0])):
        ref = coarse_ball(3, h=0.8, center=shift)
        mesh = ref.copy()
        gel = Hydrogel(ref, phi0=0.3, **PAPER)
        problem = so.OptimizationProblem(mesh)
        problem.add_energy(gel)
        problem.add_energy(NetworkShear(ref, 0.05))
        problem.add_constraint(SurfaceContact(Beads(shift + 2.0 * directions, 0.9), so.Selection(mesh, boundary=True)))
        problem.add_constraint(MeanRotation(ref.vertices))
        result = so.ShapeOptimizer(problem, mesh).newton(200, quiet=True, etol=0.0, gtol=1e-10)
        assert result.converged
        states.append((mesh.vertices - shift, volume(mesh) / volume(ref)))
    (at_origin, swelling), (moved, moved_swelling) = states
    assert moved_swelling == pytest.approx(swelling, rel=1e-8)
    assert np.allclose(moved, at_origin, atol=1e-7)
    assert swelling < 0.9 * gel.free_swelling_ratio()  # the beads do confine it


# ---------------------------------------------------------------------------------------
# walls and beads
# ---------------------------------------------------------------------------------------
def _cavity_volume(obstacles, radius, shell=0.1, samples=400_000, seed=0):
    """Monte Carlo volume of the region outside every obstacle inside the ball |x| < radius,
    and whether the shell radius < |x| < radius + shell is entirely inside obstacles (then
    that region is a closed cavity)."""
    rng = np.random.default_rng(seed)
    P = rng.normal(size=(samples, 3))
    P *= ((radius + shell) * rng.uniform(size=samples) ** (1 / 3) / np.linalg.norm(P, axis=1))[:, None]
    outside = np.all([o.values_at(P) >= 0 for o in obstacles], axis=0)
    r = np.linalg.norm(P, axis=1)
    closed = not np.any(outside & (r > radius))
    return outside[r <= radius].sum() / samples * 4 / 3 * np.pi * (radius + shell) ** 3, closed


def _check_never_inside(obstacles):
    worst = [np.inf]

    def callback(state):
        x = state.x.reshape(-1, 3)
        worst[0] = min(worst[0], min(float(o.values_at(x).min()) for o in obstacles))

    return worst, callback


def test_closed_box_of_walls_keeps_the_gel_below_its_free_volume():
    ref = coarse_ball(3)
    gel = Hydrogel(ref, phi0=phi0_for_swelling_ratio(3.0), **PAPER)
    box = [Plane(n, -1.05) for n in np.vstack([np.eye(3), -np.eye(3)])]
    worst, callback = _check_never_inside(box)
    mesh, result = optimize(ref, [(gel, 1.0)], obstacles=box, iterations=40, callback=callback)
    # (Newton crawls into the box's corners here, so the run is capped, not converged: the
    # claims below hold for every accepted state.)
    assert np.all(np.isfinite(mesh.vertices))
    assert worst[0] > -1e-9 and min(float(o.values_at(mesh.vertices).min()) for o in box) > -1e-9
    # the box (2.1^3 = 9.26) holds less than the free gel (3 V_i = 10.9)
    assert volume(mesh) <= 2.1**3 < 0.9 * 3.0 * volume(ref)
    assert volume(mesh) > 1.5 * volume(ref)  # it swelled into the box


def test_gel_caged_by_overlapping_beads_ends_below_its_free_volume():
    # 12 beads of radius 2 on the shell r = 3 (an icosahedron) close a cage around the unit
    # gel: even towards the icosahedron's face centres, the farthest gap, the nearest beads
    # are 3 sin(37.4 deg) = 1.82 < 2 from the axis, so the cavity ends at r = 1.56.  Its volume
    # (Monte Carlo, 0.5% statistical error) is below the free gel's: no free swelling.
    ref = coarse_ball(3)
    gel = Hydrogel(ref, phi0=phi0_for_swelling_ratio(3.0), **PAPER)
    beads = Beads(place_beads(12, 2.0, seed=1), 2.0)
    worst, callback = _check_never_inside([beads])
    mesh, result = optimize(ref, [(gel, 1.0)], obstacles=[beads], iterations=40, callback=callback)
    assert np.all(np.isfinite(mesh.vertices))
    assert worst[0] > -1e-9 and beads.values_at(mesh.vertices).min() > -1e-9
    assert not beads.contains(mesh.vertices, tol=1e-9).any()
    cavity, closed = _cavity_volume([beads], 1.6)
    assert closed and cavity < 0.9 * 3.0 * volume(ref)
    # every vertex stays in the cavity; the gel's volume may exceed the cavity's a little
    # (the constraint holds the vertices only: coarse faces cut across the beads' caps,
    # measured 7.2 vs 6.8), but it ends well below the free volume 3 V_i = 10.9
    assert np.linalg.norm(mesh.vertices, axis=1).max() < 1.6
    assert volume(ref) < volume(mesh) < 0.75 * 3.0 * volume(ref)


def test_gel_among_open_beads_never_enters_them():
    # the paper's setting (beads on the shell, gaps between them) with the default network
    # (shear stiffness) and a surface that resolves the beads (swollen edges about R_b / 2):
    # converged, no vertex of the gel (interior ones included) inside a bead at any accepted
    # state, no bead centre inside the gel, and the beads hold it below its free volume
    ref = so.meshgen.ball(1.0, h=0.6, surface_h=0.3)
    gel = Hydrogel(ref, phi0=phi0_for_swelling_ratio(3.0), **PAPER)
    beads = Beads(place_beads(10, 0.6, seed=2), 0.6)
    worst, callback = _check_never_inside([beads])
    mesh = ref.copy()
    prob = so.OptimizationProblem(mesh)
    prob.add_energy(gel)
    prob.add_energy(NetworkShear.for_gel(gel))
    prob.add_constraint(beads.constraint(so.Selection(mesh, boundary=True)))  # one row per bead
    opt = so.ShapeOptimizer(prob, mesh)
    opt.quiet = True
    result = opt.newton(200, etol=0.0, gtol=1e-10, callback=callback)
    assert result.converged and result.active > 0
    assert worst[0] > -1e-9 and not beads.contains(mesh.vertices, tol=1e-9).any()
    assert not any(_inside_gel(mesh, c) for c in beads.centers)
    assert volume(ref) < volume(mesh) < 0.8 * 3.0 * volume(ref)  # measured 2.06 V_i


def _inside_gel(mesh, point):
    """Whether ``point`` lies in a tetrahedron of ``mesh`` (barycentric signs)."""
    from shapeopt.mesh.measure import signed_measure

    X = mesh.vertices[mesh.cells(3)]
    inside = np.ones(len(X), dtype=bool)
    for k in range(4):
        Y = X.copy()
        Y[:, k] = point
        inside &= np.sign(signed_measure(Y)) == np.sign(signed_measure(X))
    return bool(inside.any())


def test_gel_beside_one_open_wall_does_not_penetrate_it():
    # one wall touching the gel: the gel can slide away from it and may swell fully, so only
    # non-penetration and V <= V_free (1e-6: Newton's converged accuracy) are asserted
    ref = coarse_ball(3)
    gel = Hydrogel(ref, phi0=phi0_for_swelling_ratio(3.0), **PAPER)
    wall = Plane((1, 0, 0), -1.0)
    worst, callback = _check_never_inside([wall])
    mesh, result = optimize(ref, [(gel, 1.0)], obstacles=[wall], callback=callback)
    assert result.converged
    assert worst[0] > -1e-9 and mesh.vertices[:, 0].min() > -1.0 - 1e-9
    assert volume(mesh) <= 3.0 * volume(ref) * (1 + 1e-6)


# ---------------------------------------------------------------------------------------
# a swelling bilayer vs Timoshenko
# ---------------------------------------------------------------------------------------
def _bilayer_curvature(h, delta, L=8.0, thickness=1.0, modulus=0.1, nu=0.3, phi_bottom=0.3, flip=False):
    """Curvature of a 2D two-layer strip (Hydrogel with phi0 a Field by layer, plus
    LinearElasticity for shear stiffness) and Timoshenko's prediction for it."""
    t = thickness / 2
    ref = so.meshgen.box([-L / 2, -t], [L / 2, t], h)
    top = ref.vertices[ref.cells(2)].mean(axis=1)[:, 1] > 0
    phi_top = phi_bottom * (1 + delta)
    if flip:
        top = ~top
    gel = Hydrogel(ref, phi0=so.Field(ref, np.where(top, phi_top, phi_bottom), grade=2), **PAPER)
    # LinearElasticity's reference: the strip uniformly swollen by the mean layer's ratio (so
    # it stores no prestress there); the gel starts from it
    s_ref = np.sqrt(swelling_ratio(0.5 * (phi_bottom + phi_top)))
    elastic_ref = ref.with_vertices(ref.vertices * s_ref)
    mesh, result = optimize(elastic_ref, [(gel, 1.0), (so.LinearElasticity(elastic_ref, nu), modulus)])
    assert result.converged
    # each layer's stress-free linear stretch s (relative to the unswollen strip): the minimum
    # of its energy per unit reference area under isotropic scaling, gel + elastic
    mu, lam = 1 / (2 * (1 + nu)), nu / ((1 + nu) * (1 - 2 * nu))

    def natural_stretch(phi0):
        def energy(s):
            c = ((s / s_ref) ** 2 - 1) / 2  # Green-Lagrange strain of the scaling
            return energy_per_reference_measure(phi0 / s**2, phi0=phi0, **PAPER) + modulus * s_ref**2 * 2 * (mu + lam) * c * c

        return minimize_scalar(energy, bracket=(0.9 * s_ref, 1.1 * s_ref), tol=1e-14).x

    s_bottom, s_top = natural_stretch(phi_bottom), natural_stretch(phi_top)
    eps = s_top / s_bottom - 1  # the eigenstrain mismatch
    # Timoshenko, equal thickness m = 1 and (to first order in the mismatch) equal moduli
    # n = 1: kappa = 6 eps (1+m)^2 / (h (3 (1+m)^2 + (1+mn)(m^2 + 1/(mn)))) = 1.5 eps / h
    m = n = 1.0
    total = thickness * np.sqrt(s_bottom * s_top)
    kappa_timoshenko = 6 * eps * (1 + m) ** 2 / (total * (3 * (1 + m) ** 2 + (1 + m * n) * (m**2 + 1 / (m * n))))
    # curvature of the interface (reference y = 0) over the central half: algebraic circle fit
    V0 = ref.vertices
    X = mesh.vertices[(np.abs(V0[:, 1]) < 1e-12) & (np.abs(V0[:, 0]) < L / 4)]
    cx, cy, k = np.linalg.lstsq(np.c_[2 * X, np.ones(len(X))], (X**2).sum(axis=1), rcond=None)[0]
    # positive when the centre of curvature is below the strip (the top is convex)
    kappa = np.sign(X[:, 1].mean() - cy) / np.sqrt(k + cx**2 + cy**2)
    return kappa, kappa_timoshenko


def test_bilayer_bends_toward_the_less_swollen_layer_as_timoshenko_predicts():
    # The Hydrogel energy depends on element volumes only (no shear stiffness), so a pure gel
    # strip is not an elastic bilayer; LinearElasticity (Young's modulus 0.1, nu 0.3) supplies
    # the shear stiffness, and the eigenstrain mismatch eps comes from each layer's own
    # stress-free stretch.  Top layer 2% more phi0 (more swollen), so it must end convex.
    kappa_coarse, predicted = _bilayer_curvature(h=0.125, delta=0.02)
    kappa_fine, predicted_fine = _bilayer_curvature(h=0.0625, delta=0.02)
    assert predicted == pytest.approx(predicted_fine, rel=1e-12)
    assert kappa_coarse > 0 and kappa_fine > 0  # bends toward the less swollen (bottom) layer
    # Linear triangles are stiff in bending (locking): the error is O((h/t)^2) — measured
    # -11.5%, -3.4%, -1.0% at h = 0.25, 0.125, 0.0625 for the 1.0-thick strip.  Tolerances:
    # 5% at h = 0.125, 2% at h = 0.0625, and the error must shrink by at least 2.5x.
    assert kappa_coarse == pytest.approx(predicted, rel=0.05)
    assert kappa_fine == pytest.approx(predicted, rel=0.02)
    assert abs(kappa_fine / predicted - 1) < abs(kappa_coarse / predicted - 1) / 2.5


def test_bilayer_curvature_flips_with_the_layers_and_is_linear_in_the_mismatch():
    kappa, predicted = _bilayer_curvature(h=0.125, delta=0.02, flip=True)
    assert kappa < 0 and kappa == pytest.approx(-predicted, rel=0.05)
    kappa_double, predicted_double = _bilayer_curvature(h=0.125, delta=0.04)
    kappa_single, _ = _bilayer_curvature(h=0.125, delta=0.02)
    # small-mismatch limit: doubling the mismatch doubles the curvature to O(eps) ~ 1%
    assert kappa_double / kappa_single == pytest.approx(predicted_double / predicted, rel=0.01)


# ---------------------------------------------------------------------------------------
# extremes
# ---------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "params",
    [
        dict(chi=0.499, phi_initial=0.999),  # phi0 -> 1: r_sw = 9.99 with the paper's network
        dict(chi=0.4999, phi_initial=0.3),  # chi -> 1/2
        dict(chi=0.55, phi_initial=0.3),  # a poor solvent: the network still swells it
        dict(chi=0.55, phi_initial=0.6),
        dict(chi=0.499, phi_initial=phi0_for_swelling_ratio(10, elastic=0.5), elastic=0.5),  # r_sw = 10
    ],
    ids=["phi0=0.999", "chi=0.4999", "chi=0.55,phi0=0.3", "chi=0.55,phi0=0.6", "r_sw=10"],
)
def test_extreme_free_swelling_of_a_ball(params):
    # tolerance 1e-9: Newton converges quadratically to the uniform state (measured <= 4e-13).
    # The energy is flat to round-off (1e-16) within 1e-8 of the minimum, so convergence is
    # judged by the force (gtol), not by the energy change
    ref = coarse_ball(3)
    gel = Hydrogel.flory_rehner(ref, phi_ref=PAPER["phiref"], **params)
    mesh, result = optimize(ref, [(gel, 1.0)], etol=0.0, gtol=1e-11)
    assert result.converged and np.all(np.isfinite(mesh.vertices))
    assert volume(mesh) / volume(ref) == pytest.approx(gel.free_swelling_ratio(), rel=1e-9)
    if "elastic" in params:
        assert volume(mesh) / volume(ref) == pytest.approx(10.0, rel=1e-9)


def test_r_sw_ten_is_unreachable_with_the_papers_network():
    with pytest.raises(NoEquilibriumError):
        phi0_for_swelling_ratio(10)


@pytest.mark.parametrize("phi0", [0.2, 0.6, 0.999])
def test_one_tetrahedron_swells_to_r_sw(phi0):
    ref = so.Mesh(np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]]), np.array([[0, 1, 2, 3]]))
    gel = Hydrogel(ref, phi0=phi0, **PAPER)
    mesh, result = optimize(ref, [(gel, 1.0)])
    assert result.converged
    # tolerance 1e-9: one element, so the scalar root is reached to Newton's accuracy
    assert volume(mesh) / volume(ref) == pytest.approx(swelling_ratio(phi0), rel=1e-9)


def test_bead_overlapping_the_initial_gel_pushes_the_vertices_out():
    # a bead of radius 1 centred at z = 1.7 overlaps the unit gel to a depth of 0.3 (three
    # boundary vertices inside): the start is pushed clear of it, then the gel swells; one
    # bead cannot confine it, so it swells freely beside the bead: no NaN, no vertex inside,
    # the bead's centre not engulfed, the free swelling ratio reached
    ref = coarse_ball(3)
    bead = Sphere((0.0, 0.0, 1.7), 1.0)
    assert bead.contains(ref.vertices).sum() == 3  # it really overlaps the start
    gel = Hydrogel(ref, phi0=phi0_for_swelling_ratio(3.0), **PAPER)
    worst, callback = _check_never_inside([bead])
    energies = [(gel, 1.0), (NetworkShear.for_gel(gel), 1.0)]  # the default network: well posed
    mesh, result = optimize(ref, energies, obstacles=[bead], iterations=60, callback=callback)
    assert result.converged and result.force < 1e-10 * result.force_scale
    assert worst[0] > -1e-9 and not bead.contains(mesh.vertices, tol=1e-9).any()
    assert volume(mesh) / volume(ref) == pytest.approx(3.0, rel=1e-6)
    assert not _inside_gel(mesh, np.array([0.0, 0.0, 1.7]))  # the bead centre is in no tetrahedron


@pytest.mark.parametrize("contact", ["barrier", "active-set"])
def test_a_bead_deep_in_the_initial_gel_is_a_clear_error(contact):
    # 0.5 deep into the reference ball: moving its boundary vertices out of the bead squeezes
    # elements past phi = 1, so no valid start exists on this mesh; the error says so
    ref = coarse_ball(3)
    mesh = ref.copy()
    prob = so.OptimizationProblem(mesh)
    prob.add_energy(Hydrogel(ref, phi0=phi0_for_swelling_ratio(3.0), **PAPER))
    prob.add_local_constraint(Sphere((0.0, 0.0, 1.5), 1.0), selection=so.Selection(mesh, boundary=True),
                              onesided=True)
    opt = so.ShapeOptimizer(prob, mesh)
    opt.quiet = True
    with pytest.raises(so.OptimizationError, match="outside its obstacles") as error:
        opt.newton(20, contact=contact)
    assert "energy infinite" in str(error.value)
    assert np.array_equal(mesh.vertices, ref.vertices)  # nothing was accepted


# ---------------------------------------------------------------------------------------
# the paper's own mesh (coarsened: the full 10^4-tetrahedron run is in the benchmark)
# ---------------------------------------------------------------------------------------
def test_free_swelling_on_the_papers_mesh():
    """The paper's own mesh (10298 tetrahedra, half of them negatively ordered), phi0 = 0.6:
    the volume reaches V_i * 5.961254451 (the true root, not the script's 6.000) within 1e-6
    relative, as the issue asks (measured 2.5e-11)."""
    from pathlib import Path

    ref = so.read(str(Path(__file__).resolve().parents[2] / "examples" / "data" / "sphereweighted.mesh"))
    gel = Hydrogel(ref, phi0=0.6, **PAPER)
    # the cut leaves slivers (radius ratio ~1e-5) on the flat face, whose soft modes slow
    # Newton to a linear rate for a while (about 100 iterations here, against 7 on the full mesh)
    mesh, result = optimize(ref, [(gel, 1.0)], iterations=300)
    assert result.converged
    assert volume(mesh) / volume(ref) == pytest.approx(5.961254451, rel=1e-6)


def test_free_swelling_on_the_papers_mesh_coarsened():
    """A cap cut from the paper's sphereweighted.mesh (its mixed element orientation and
    graded sizes kept, about 1000 tetrahedra): free swelling is uniform on any mesh, so the
    volume must reach V_i * 5.961254451 (phi0 = 0.6)."""
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "examples" / "data" / "sphereweighted.mesh"
    full = so.read(str(path))
    tets = full.cells(3)
    centroids = full.vertices[tets].mean(axis=1)
    keep = tets[centroids[:, 2] > 0.55]  # a cap of the paper's mesh, orientation mix kept
    used, compact = np.unique(keep, return_inverse=True)
    ref = so.Mesh(full.vertices[used], compact.reshape(keep.shape))
    assert 200 < ref.count(3) < 2000
    gel = Hydrogel(ref, phi0=0.6, **PAPER)
    # the cut leaves slivers (radius ratio ~1e-5) on the flat face, whose soft modes slow
    # Newton to a linear rate for a while (about 100 iterations here, against 7 on the full mesh)
    mesh, result = optimize(ref, [(gel, 1.0)], iterations=300)
    assert result.converged
    # tolerance 1e-6, as the issue asks (measured better than 1e-10)
    assert volume(mesh) / volume(ref) == pytest.approx(5.961254451, rel=1e-6)
