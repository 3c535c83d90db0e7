"""Hydrogel: values against hand-derived numbers, exact derivatives on every grade, free
swelling of meshes, and behaviour at the edges of the energy's domain (the scalar physics
alone: test_thermodynamics.py)."""

import math
import warnings

import numpy as np
import pytest
from conftest import cube_mesh, mixed_orientation, one_tetrahedron, square_mesh
from test_thermodynamics import pressure_by_hand

import shapeopt as so
from shapeopt.testing import random_perturbation
from shapeopt_hydrogel import Hydrogel
from shapeopt_hydrogel.thermodynamics import (
    NoEquilibriumError,
    element_pressure_of_phi,
    equilibrium_phi,
    osmotic_pressure,
    phi0_for_swelling_ratio,
    swelling_ratio,
)

PAPER = dict(a=0.0, b=1.0, c=0.499, d=-1.0, phiref=0.0359465)


def energy_by_hand(V, V0, phi0, a, b, c, d, phiref):
    """DESIGN.md section 5, written out literally with math.log (no log1p tricks)."""
    phi = phi0 * V0 / V
    mix = a * phi * math.log(phi) + b * (1 - phi) * math.log(1 - phi) + c * phi * (1 - phi)
    return mix * V + d * (math.log(phiref / phi) / 3 - (phiref / phi) ** (2 / 3) + 1) * V0


# -- Morpho parity: values and gradients derived by hand ------------------------------------
def test_one_tetrahedron_value_and_gradient_match_the_formula():
    # the unit right tetrahedron, V0 = 1/6, scaled by s = 1.5: V = s^3/6, phi = 0.6 / s^3
    ref = one_tetrahedron()
    s = 1.5
    cur = ref.with_vertices(ref.vertices * s)
    params = dict(a=0.2, **{k: v for k, v in PAPER.items() if k != "a"})
    gel = Hydrogel(ref, phi0=0.6, **params)
    V, V0 = s ** 3 / 6, 1 / 6
    assert gel.total(cur) == pytest.approx(energy_by_hand(V, V0, 0.6, **params), rel=1e-13)
    # vertex 3 = (0, 0, s) moves the apex of the base triangle (area s^2/2): dV/dz3 = s^2/6,
    # so dE/dz3 = P * s^2 / 6 and dE/dx3 = dE/dy3 = 0
    P = pressure_by_hand(0.6 / s ** 3, 0.6, **params)
    g = gel.gradient(cur)
    np.testing.assert_allclose(g[3], [0.0, 0.0, P * s ** 2 / 6], rtol=1e-12, atol=1e-15)
    # translation invariance: the gradient sums to zero
    np.testing.assert_allclose(g.sum(axis=0), 0.0, atol=1e-14)


def test_triangle_and_interval_values_match_the_formula():
    # 2D: the unit right triangle (V0 = 1/2) stretched by 2 in x: V = 1; 1D: an edge of length 1 -> 3
    tri = so.Mesh(np.array([[0.0, 0], [1, 0], [0, 1]]), np.array([[0, 1, 2]]))
    gel = Hydrogel(tri, phi0=0.3, **PAPER)
    cur = tri.with_vertices(tri.vertices * [2.0, 1.0])
    assert gel.total(cur) == pytest.approx(energy_by_hand(1.0, 0.5, 0.3, **PAPER), rel=1e-13)
    # moving vertex 1 = (2, 0) along x changes the area by 1/2 per unit: dE/dx1 = P / 2
    P = pressure_by_hand(0.3 * 0.5 / 1.0, 0.3, **PAPER)
    assert gel.gradient(cur)[1, 0] == pytest.approx(P / 2, rel=1e-12)

    seg = so.Mesh(np.array([[0.0], [1.0]]), np.array([[0, 1]]))
    gel = Hydrogel(seg, phi0=0.45, **PAPER)
    cur = seg.with_vertices(seg.vertices * 3.0)
    assert gel.total(cur) == pytest.approx(energy_by_hand(3.0, 1.0, 0.45, **PAPER), rel=1e-13)
    np.testing.assert_allclose(gel.gradient(cur)[:, 0], [-1, 1] * np.array(pressure_by_hand(0.15, 0.45, **PAPER)),
                               rtol=1e-12)


@pytest.mark.parametrize("a", [0.0, 0.2])
@pytest.mark.parametrize("make", [lambda: square_mesh(3), lambda: cube_mesh(2)], ids=["2D", "3D"])
def test_every_path_uses_the_same_pressure(make, a):
    # the gradient's fused kernel, the Hessian and element_pressure share one formula: the
    # same bits, so a Newton model and the forces it is built from never disagree
    ref = mixed_orientation(make())
    cur = random_perturbation(ref.with_vertices(ref.vertices * 1.6), 0.1, seed=2)
    d = so.Field(ref, -np.random.default_rng(0).uniform(0.5, 1.5, ref.count(ref.max_grade)), grade=ref.max_grade)
    gel = Hydrogel(ref, a=a, b=1.0, c=0.499, d=d, phiref=0.0359465, phi0=0.45)
    el = gel.elements(cur)
    V, _ = gel._state(el, need_gradient=False)
    phi, ok = gel._phi(el, V)
    _, P = gel._energy(el, V, phi, ok, with_pressure=True)
    assert np.all(ok)
    assert np.array_equal(gel.element_pressure(cur), P)
    assert np.array_equal(element_pressure_of_phi(phi, a, 1.0, 0.499, d.values, 0.0359465, 0.45), P)


def test_energy_in_the_reference_state_is_the_density_times_V0():
    ref = random_perturbation(cube_mesh(2), 0.1, seed=3)
    gel = Hydrogel(ref, phi0=0.4, **PAPER)
    density = energy_by_hand(1.0, 1.0, 0.4, **PAPER)  # phi = phi0 everywhere
    assert gel.total(ref) == pytest.approx(density * so.Volume().total(ref), rel=1e-12)


def test_element_pressure_is_dE_dV_and_osmotic_pressure_its_negative():
    ref = random_perturbation(square_mesh(3), 0.1, seed=1)
    cur = ref.with_vertices(ref.vertices * 1.7)
    gel = Hydrogel(ref, phi0=0.5, **PAPER)
    phi = gel.element_phi(cur)
    np.testing.assert_allclose(phi, 0.5 / 1.7 ** 2, rtol=1e-12)
    expected = [pressure_by_hand(p, 0.5, **PAPER) for p in phi]
    np.testing.assert_allclose(gel.element_pressure(cur), expected, rtol=1e-12)
    np.testing.assert_allclose(gel.osmotic_pressure(cur), -np.array(expected), rtol=1e-12)
    # the Appendix: Pi_mix = -(phi + ln(1-phi) + chi phi^2)
    assert osmotic_pressure(0.2, chi=0.3) == pytest.approx(-(0.2 + math.log(0.8) + 0.3 * 0.04), rel=1e-14)
    assert osmotic_pressure(0.2, chi=0.499, phi_initial=0.5) == pytest.approx(-pressure_by_hand(0.2, 0.5, **PAPER))


def test_flory_rehner_is_the_coefficient_form():
    ref = cube_mesh(1)
    cur = random_perturbation(ref.with_vertices(ref.vertices * 1.4), 0.1, seed=2)
    physical = Hydrogel.flory_rehner(ref, chi=0.45, phi_initial=0.35, phi_ref=0.04, elastic=0.7)
    coefficient = Hydrogel(ref, a=0, b=1, c=0.45, d=-0.7, phiref=0.04, phi0=0.35)
    assert physical.total(cur) == pytest.approx(coefficient.total(cur), rel=1e-14)


# -- exact derivatives on every grade ----------------------------------------------------
@pytest.mark.parametrize("a", [0.0, 0.3])
def test_gradient_and_hessian_on_random_meshes(any_dim_mesh, a):
    ref, cur = any_dim_mesh
    cur = cur.with_vertices(cur.vertices * 1.6)  # swollen, every element inside the domain
    gel = Hydrogel(ref, a=a, b=1.0, c=0.499, d=-1.0, phiref=0.0359465, phi0=0.5)
    assert np.isfinite(gel.total(cur))
    assert so.check_gradient(gel, cur) < 1e-7
    assert so.check_hessian(gel, cur) < 1e-6
    H = gel.hessian(cur)
    assert abs(H - H.T).max() < 1e-12 * abs(H).max()


def test_gradient_on_a_surface_in_space():
    # grade 2 in 3D: unsigned areas, no orientation
    ref = cube_mesh(1)
    surf = so.Mesh(ref.vertices, ref.cells(2)[ref.boundary(2)])
    cur = random_perturbation(surf.with_vertices(surf.vertices * 1.3), 0.1, seed=5)
    gel = Hydrogel(surf, phi0=0.5, **PAPER)
    assert so.check_gradient(gel, cur) < 1e-7
    assert so.check_hessian(gel, cur) < 1e-6


def test_phi0_and_d_fields_and_their_field_gradients():
    ref = mixed_orientation(square_mesh(3))
    cur = random_perturbation(ref.with_vertices(ref.vertices * 1.8), 0.1, seed=4)
    n = ref.count(2)
    rng = np.random.default_rng(0)
    phi0 = so.Field(ref, rng.uniform(0.2, 0.6, n), grade=2)
    d = so.Field(ref, -rng.uniform(0.5, 1.5, n), grade=2)
    gel = Hydrogel(ref, a=0.1, b=1, c=0.499, d=d, phiref=0.0359465, phi0=phi0)
    # value: the sum of one-element gels with each element's own parameters
    per_element = gel.integrand(cur)
    for e in (0, 7, n - 1):
        one_ref = so.Mesh(ref.vertices, ref.cells(2)[[e]])
        one = Hydrogel(one_ref, a=0.1, b=1, c=0.499, d=d.values[e], phiref=0.0359465, phi0=phi0.values[e])
        assert per_element[e] == pytest.approx(one.total(so.Mesh(cur.vertices, ref.cells(2)[[e]])), rel=1e-13)
    assert so.check_gradient(gel, cur) < 1e-7
    assert so.check_hessian(gel, cur) < 1e-6
    assert so.check_field_gradient(gel, cur, phi0) < 1e-7
    assert so.check_field_gradient(gel, cur, d) < 1e-7
    # a selection keeps the field gradient of its elements and zeroes the others
    sel = so.Selection(cur, lambda P: P[:, 0] > 0.9)
    inside = np.zeros(n, dtype=bool)
    inside[sel.ids(2)] = True
    assert 0 < inside.sum() < n
    full = gel.field_gradient(cur, phi0)
    part = gel.field_gradient(cur, phi0, sel)
    assert part.shape == phi0.values.shape
    np.testing.assert_array_equal(part[inside], full[inside])
    assert np.all(part[~inside] == 0)


def test_mixed_orientations_give_the_same_energy():
    # sphereweighted.mesh has half its tetrahedra negatively ordered: orientation must not matter
    ref = cube_mesh(2)
    flipped = mixed_orientation(ref)
    assert np.any(flipped.orientation() != ref.orientation())
    cur = random_perturbation(ref.with_vertices(ref.vertices * 1.5), 0.1, seed=0)
    a = Hydrogel(ref, phi0=0.5, **PAPER).total(cur)
    b = Hydrogel(flipped, phi0=0.5, **PAPER).total(flipped.with_vertices(cur.vertices))
    assert a == pytest.approx(b, rel=1e-13)


def test_the_papers_mesh_in_its_reference_state_is_finite():
    mesh_file = "examples/data/sphereweighted.mesh"
    import os

    path = os.path.join(os.path.dirname(__file__), "..", "..", mesh_file)
    rows = _read_morpho_tets(path)
    V, T = rows
    ref = so.Mesh(V, T)
    assert (ref.orientation() < 0).sum() == 5129
    gel = Hydrogel(ref, phi0=0.6, **PAPER)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        E, g = gel.value_and_gradient(ref)
    assert np.isfinite(E) and np.all(np.isfinite(g))
    # uniform state: E = density(phi0) * total volume (4.1591 per shared/data/README.md)
    assert E == pytest.approx(energy_by_hand(1.0, 1.0, 0.6, **PAPER) * so.Volume().total(ref), rel=1e-12)
    assert so.Volume().total(ref) == pytest.approx(4.1591, abs=1e-4)


def _read_morpho_tets(path):
    """Just enough of Morpho's .mesh format (vertices / volumes sections, 1-based ids)."""
    vertices, tets, section = [], [], None
    with open(path) as fh:
        for line in fh:
            words = line.split()
            if not words:
                continue
            if words[0] in ("vertices", "edges", "faces", "volumes"):
                section = words[0]
                continue
            if section == "vertices":
                vertices.append([float(w) for w in words[1:4]])
            elif section == "volumes":
                tets.append([int(w) - 1 for w in words[1:5]])
    return np.array(vertices), np.array(tets)


# -- free swelling physics -----------------------------------------------------------------
def test_a_uniformly_swollen_mesh_at_r_sw_is_stationary_and_stable(any_dim_mesh):
    ref, _ = any_dim_mesh
    ref = random_perturbation(ref, 0.1, seed=7)
    dim = ref.dim
    phi0 = phi0_for_swelling_ratio(3.0)
    gel = Hydrogel(ref, phi0=phi0, **PAPER)
    g_initial = np.abs(gel.gradient(ref)).max()
    swollen = ref.with_vertices(ref.vertices * 3.0 ** (1 / dim))
    assert swollen.measures().sum() / ref.measures().sum() == pytest.approx(3.0, rel=1e-12)
    assert np.abs(gel.gradient(swollen)).max() < 1e-10 * g_initial
    # stable: the energy grows along the uniform scaling direction either way
    E = gel.total(swollen)
    for t in (0.99, 1.01):
        assert gel.total(swollen.with_vertices(swollen.vertices * t)) > E


def test_the_free_swelling_minimum_of_the_instance():
    gel = Hydrogel(one_tetrahedron(), phi0=0.6, **PAPER)
    assert gel.free_swelling_ratio() == pytest.approx(5.961254451, abs=1e-9)
    assert Hydrogel.equilibrium_phi(0.6) == gel.free_swelling_phi()


# -- extremes ----------------------------------------------------------------------------
def test_phi0_close_to_one_stays_finite():
    ref = one_tetrahedron()
    gel = Hydrogel(ref, phi0=0.999, **PAPER)
    E, g = gel.value_and_gradient(ref)
    assert np.isfinite(E) and np.all(np.isfinite(g))
    # P = ln(1 - 0.999) + ... < 0: strongly swelling
    assert gel.element_pressure(ref)[0] < -5
    assert so.check_gradient(gel, ref.with_vertices(ref.vertices * 1.001), h=1e-8) < 1e-5
    assert np.isfinite(equilibrium_phi(0.999))


def test_r_sw_of_ten_is_a_clear_error_with_the_paper_parameters_and_works_with_softer_gels():
    # phi_eq ~ 0.1 for every phi0, so r_sw = 10 would need phi0 >= 1
    with pytest.raises(NoEquilibriumError, match="largest reachable ratio"):
        phi0_for_swelling_ratio(10)
    phi0 = phi0_for_swelling_ratio(10, elastic=0.5)
    assert swelling_ratio(phi0, elastic=0.5) == pytest.approx(10, rel=1e-10)
    ref = one_tetrahedron()
    gel = Hydrogel.flory_rehner(ref, chi=0.499, phi_initial=phi0, phi_ref=0.0359465, elastic=0.5)
    swollen = ref.with_vertices(ref.vertices * 10 ** (1 / 3))
    assert abs(gel.gradient(swollen)).max() < 1e-9 * abs(gel.gradient(ref)).max()


@pytest.mark.parametrize("chi", [0.4999, 0.55])
def test_chi_near_and_past_one_half(chi):
    phi = equilibrium_phi(0.6, chi=chi)
    assert 0 < phi < 0.6 and np.isfinite(phi)
    assert osmotic_pressure(phi, chi=chi, phi_initial=0.6) == pytest.approx(0.0, abs=1e-14)
    ref = one_tetrahedron()
    gel = Hydrogel.flory_rehner(ref, chi=chi, phi_initial=0.6, phi_ref=0.0359465)
    swollen = ref.with_vertices(ref.vertices * (0.6 / phi) ** (1 / 3))
    assert abs(gel.gradient(swollen)).max() < 1e-9 * abs(gel.gradient(ref)).max()


def test_compressed_or_inverted_elements_give_inf_and_a_warning_naming_them():
    ref = mixed_orientation(cube_mesh(1))
    gel = Hydrogel(ref, phi0=0.5, **PAPER)
    squeezed = ref.with_vertices(ref.vertices * 0.5)  # V = V0/8, phi = 4 >= 1
    with pytest.warns(so.ShapeOptWarning, match=r"element 0 is compressed"):
        assert gel.total(squeezed) == np.inf
    # move vertex 7 (the far corner, in every tetrahedron) through the opposite faces
    inverted = ref.copy()
    inverted.vertices[7] = [-1.0, -1.0, -1.0]
    with pytest.warns(so.ShapeOptWarning, match="inverted relative to the reference"):
        E, g = gel.value_and_gradient(inverted)
    assert E == np.inf
    assert not np.all(np.isfinite(g))
    with pytest.warns(so.ShapeOptWarning):
        assert np.all(gel.integrand(inverted) == np.inf)


def test_no_warning_in_the_domain():
    ref = cube_mesh(1)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        gel = Hydrogel(ref, phi0=0.5, **PAPER)
        gel.total(ref), gel.gradient(ref), gel.hessian(ref)


# -- validation at construction -----------------------------------------------------------
@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(phi0=float("nan")), r"phi0 is nan.*\(0, 1\)"),
        (dict(phi0=1.0), r"phi0 = 1.0 is outside its valid range \(0, 1\)"),
        (dict(phi0=0.0), r"phi0 = 0.0 is outside"),
        (dict(phi0=0.5, phiref=0.0), r"phiref = 0.0 is outside its valid range \(0, inf\)"),
        (dict(phi0=0.5, phiref=-1.0), r"phiref"),
        (dict(phi0=0.5, c=float("inf")), r"parameter c is inf"),
        (dict(phi0=0.5, d="stiff"), r"parameter d must be a number"),
        (dict(phi0=None), r"phi0 is required"),
        (dict(phi0=0.5, grade=3), r"grade = 3 is not available.*1\.\.2"),
        (dict(phi0=0.5, grade=0), r"grade = 0"),
        (dict(phi0=0.5, grade=1.5), r"grade must be an integer"),
    ],
)
def test_bad_parameters_raise_at_construction(kwargs, message):
    params = dict(PAPER)
    params.update(kwargs)
    with pytest.raises(so.ParameterError, match=message):
        Hydrogel(square_mesh(2), **params)


def test_bad_fields_and_degenerate_references_raise_at_construction():
    ref = square_mesh(2)
    n = ref.count(2)
    values = np.full(n, 0.4)
    values[5] = 1.2
    with pytest.raises(so.ParameterError, match=r"phi0 is 1.2 on element 5"):
        Hydrogel(ref, phi0=so.Field(ref, values, grade=2), **PAPER)
    with pytest.raises(so.ParameterError, match=r"Field on grade 0"):
        Hydrogel(ref, phi0=so.Field(ref, 0.4, grade=0), **PAPER)
    flat = so.Mesh(np.array([[0.0, 0], [1, 0], [2, 0]]), np.array([[0, 1, 2]]))
    with pytest.raises(so.ParameterError, match=r"reference element 0 .* zero measure"):
        Hydrogel(flat, phi0=0.5, **PAPER)
    with pytest.raises(so.ParameterError, match="elastic"):
        Hydrogel.flory_rehner(ref, chi=0.5, phi_initial=0.5, phi_ref=0.03, elastic=-1)


def test_a_mesh_with_another_topology_is_refused():
    gel = Hydrogel(square_mesh(2), phi0=0.5, **PAPER)
    with pytest.raises(so.FunctionalError, match="reference's topology"):
        gel.total(square_mesh(3))


def test_registered_as_a_plugin():
    assert so.functionals.get("Hydrogel") is Hydrogel


def test_the_polymer_weight_is_fixed_by_the_reference():
    import shapeopt as so
    from shapeopt_hydrogel import Hydrogel

    ref = so.meshgen.box([0.0, 0.0, 0.0], [1.0, 2.0, 1.0], 0.5)
    phi0 = so.Field(ref, np.linspace(0.2, 0.4, ref.count(3)), grade=3)
    gel = Hydrogel.flory_rehner(ref, chi=0.499, phi_initial=phi0, phi_ref=0.0359465)
    weight = gel.polymer_weight(0.3, g=2.0)
    assert weight.mass == pytest.approx(0.3 * float(phi0.values @ ref.measures(3)))
    swollen = ref.with_vertices(1.5 * ref.vertices)  # swelling takes up solvent: the weight is unchanged
    heights = swollen.vertices[swollen.cells(3)].mean(axis=1)[:, 2]
    assert weight.total(swollen) == pytest.approx(2.0 * 0.3 * float((phi0.values * ref.measures(3)) @ heights))
