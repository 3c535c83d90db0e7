"""The contract every registered functional keeps (built-ins and the hydrogel plugin).

For each name in ``so.functionals.available()`` a case builds an instance on a small random,
non-symmetric mesh, and ``shapeopt.testing.check_functional`` (the suite plugins run in their
own tests) checks it: an integrand of one value per element that sums to the total, a
gradient and, where claimed, a symmetric Hessian that match central differences, a positive
semidefinite convex model, a selection that restricts it, its fields' derivatives, rigid-motion
invariance where physical, a pickle round trip, and the input mesh untouched.  A functional
this distribution registers without a case fails
``test_every_functional_this_distribution_registers_has_a_contract_case``; one another
installed distribution registers is reported as a skip.
"""

from typing import Callable, NamedTuple

import numpy as np
import pytest

import shapeopt as so
from shapeopt.testing import check_functional, random_perturbation

_CUBE_TETS = np.array([[0, 1, 3, 7], [0, 1, 5, 7], [0, 2, 3, 7], [0, 2, 6, 7], [0, 4, 5, 7], [0, 4, 6, 7]])


def cube_mesh(n=2, seed=0):
    g = np.arange(n + 1)
    X, Y, Z = np.meshgrid(g, g, g, indexing="ij")
    V = np.c_[X.ravel(), Y.ravel(), Z.ravel()].astype(float) / n - 0.5
    vid = lambda i, j, k: (i * (n + 1) + j) * (n + 1) + k  # noqa: E731
    i, j, k = (a.ravel() for a in np.meshgrid(np.arange(n), np.arange(n), np.arange(n), indexing="ij"))
    corners = np.stack([vid(i + (c & 1), j + ((c >> 1) & 1), k + ((c >> 2) & 1)) for c in range(8)], axis=1)
    return random_perturbation(so.Mesh(V, corners[:, _CUBE_TETS].reshape(-1, 4)), 0.15, seed)


def surface_mesh(seed=1):
    m = cube_mesh(2, seed)
    return so.Mesh(m.vertices, m.cells(2)[m.boundary(2)])


def loop_mesh(n=11, seed=2):
    t = 2 * np.pi * np.arange(n) / n
    m = so.Mesh(np.c_[np.cos(t), 0.7 * np.sin(t), 0.2 * np.sin(2 * t)], np.c_[np.arange(n), (np.arange(n) + 1) % n])
    return random_perturbation(m, 0.1, seed)


def _hydrogel(m):
    from shapeopt_hydrogel import Hydrogel

    return Hydrogel(m.copy(), a=0.0, b=1.0, c=0.499, d=-1.0, phiref=0.0359465, phi0=0.3)


def _deformed(m, seed=7):
    return random_perturbation(m, 0.05, seed)


def _field(m, seed=3):
    rng = np.random.default_rng(seed)
    return so.Field(m, rng.normal(size=m.nv))


def _saddle(x, y, z):
    return x * x + y * z


def _coulomb(r):
    return 1.0 / r


class Case(NamedTuple):
    factory: Callable  # mesh -> functional
    mesh: Callable  # () -> mesh
    invariant: bool  # under rigid motions (potentials, gravity, enclosed measures depend on position)
    picklable: bool = True


def _cases():
    """name -> Case"""
    from shapeopt_hydrogel import NetworkShear, PairwisePotential, ScalarPotential

    def integral(cls):
        import sympy

        x, y, z = sympy.symbols("x y z")
        return lambda m: cls(x * y + z**2 + 1)

    return {
        "Length": Case(lambda m: so.Length(), loop_mesh, True),
        "Area": Case(lambda m: so.Area(), surface_mesh, True),
        "Volume": Case(lambda m: so.Volume(), cube_mesh, True),
        "AreaEnclosed": Case(lambda m: so.AreaEnclosed(), loop_mesh, False),
        "VolumeEnclosed": Case(lambda m: so.VolumeEnclosed(), surface_mesh, False),
        "SurfaceTension": Case(lambda m: so.SurfaceTension(0.3), cube_mesh, True),
        "Gravity": Case(lambda m: so.Gravity(2.0, 9.81, reference=_deformed(m)), cube_mesh, False),
        # a drag against a still medium: moving the body rigidly costs (not invariant), moving
        # it together with its previous state does not (the translation test below)
        "Friction": Case(lambda m: so.Friction(1.7, reference=_deformed(m)), cube_mesh, False),
        "LineIntegral": Case(integral(so.LineIntegral), loop_mesh, False),
        "AreaIntegral": Case(integral(so.AreaIntegral), surface_mesh, False),
        "VolumeIntegral": Case(integral(so.VolumeIntegral), cube_mesh, False),
        "EquiElement": Case(lambda m: so.EquiElement(), surface_mesh, True),
        "LinearElasticity": Case(lambda m: so.LinearElasticity(_deformed(m)), cube_mesh, True),
        "GradSq": Case(lambda m: so.GradSq(_field(m)), cube_mesh, True),
        "NormSq": Case(lambda m: so.NormSq(_field(m)), cube_mesh, True),
        "LineCurvatureSq": Case(lambda m: so.LineCurvatureSq(), loop_mesh, True),
        "MeanCurvatureSq": Case(lambda m: so.MeanCurvatureSq(), surface_mesh, True),
        "Hydrogel": Case(_hydrogel, cube_mesh, True),
        "ScalarPotential": Case(lambda m: ScalarPotential(_saddle), cube_mesh, False),
        # its radial function keeps a local lambda, which pickle cannot send to a worker process
        "PairwisePotential": Case(lambda m: PairwisePotential(_coulomb), cube_mesh, True, picklable=False),
        "NetworkShear": Case(lambda m: NetworkShear(_deformed(m), 1.3), cube_mesh, True),
    }


CASES = _cases()

#: the distribution whose functionals (built-ins and the hydrogel plugin) must each have a case
THIS_DISTRIBUTION = "shapeopt"


def _registered_by():
    """name -> the distribution that registers it."""
    from importlib.metadata import entry_points

    found = {}
    for ep in entry_points(group=so.functionals.registry.GROUP):
        found.setdefault(ep.name, ep.dist.name if ep.dist is not None else "an unnamed distribution")
    return found


def test_every_functional_this_distribution_registers_has_a_contract_case():
    registered_by = _registered_by()
    missing = sorted(n for n in so.functionals.available() if n not in CASES
                     and registered_by.get(n) == THIS_DISTRIBUTION)
    assert not missing, f"add contract cases for {missing} to CASES in {__file__}"


def test_functionals_other_distributions_register_are_reported():
    """A plugin installed here (shapeopt-magnetic from examples/plugin, say) is checked by its
    own tests (``shapeopt.testing.check_functional``); without a case here it is reported."""
    registered_by = _registered_by()
    others = sorted(n for n in so.functionals.available() if n not in CASES)
    if others:
        pytest.skip("no contract case for " + ", ".join(f"{n} (from {registered_by.get(n, '?')})" for n in others)
                    + f": its package's tests should call shapeopt.testing.check_functional, or add a Case to CASES "
                      f"in {__file__}")


@pytest.fixture(params=sorted(CASES))
def case(request):
    name = request.param
    case = CASES[name]
    mesh = case.mesh()
    functional = case.factory(mesh)
    assert isinstance(functional, so.functionals.get(name))
    return name, functional, mesh, case


def test_the_contract(case):
    """Derivatives against central differences, shapes, symmetry, the convex model, selections,
    fields, rigid motions where physical, pickling and the input left untouched
    (shapeopt.testing.check_functional)."""
    _, f, m, spec = case
    check_functional(f, m, invariant=spec.invariant, picklable=spec.picklable, n_coords=40)


def test_a_hessian_wherever_one_is_known(case):
    name, f, _, _ = case
    if not f.has_hessian:
        assert name in {"EquiElement", "LineCurvatureSq", "MeanCurvatureSq"}


#: what a translation of the mesh (and of everything built from it: references, fields) does
#: to each registered functional, by physics.  Absent: the energy is unchanged.  "constant":
#: it changes by a constant that does not depend on the state (a uniform field's potential:
#: the forces, hence every answer, are unchanged).  "position": it depends on where the body
#: is by design (an explicit function of the coordinates, or a measure of cones from the
#: origin).
TRANSLATION = {
    "Gravity": "constant",                 # mass per reference measure: - M g . shift
    "LineIntegral": "position",            # integrands of x, y, z
    "AreaIntegral": "position",
    "VolumeIntegral": "position",
    "ScalarPotential": "position",         # a potential of x, y, z
    # unsigned cones from the origin (Morpho's definition): the enclosed measure only for a
    # curve or surface star-shaped about the origin
    "AreaEnclosed": "position",
    "VolumeEnclosed": "position",
}


def test_translation_changes_no_energy_that_physics_keeps(case):
    """Translate the mesh and what the functional was built from (its reference, its fields):
    the energy and the forces must not change unless the functional depends on position by
    design (TRANSLATION); a uniform field's potential changes by a constant only."""
    name, f, m, spec = case
    shift = np.array([3.0, -7.0, 11.0])[: m.dim]
    moved = m.with_vertices(m.vertices + shift)
    g = spec.factory(moved)  # its reference and fields built from the translated mesh
    state = random_perturbation(m, 0.05, seed=11)
    moved_state = state.with_vertices(state.vertices + shift)
    kind = TRANSLATION.get(name, "invariant")
    if kind == "position":
        return
    assert np.allclose(g.gradient(moved_state), f.gradient(state), rtol=1e-9, atol=1e-9), name
    if kind == "invariant":
        assert g.total(moved_state) == pytest.approx(f.total(state), rel=1e-9, abs=1e-12), name
    else:  # the same constant at every state
        assert g.total(moved_state) - f.total(state) == pytest.approx(g.total(moved) - f.total(m), rel=1e-9), name


def test_position_dependent_functionals_do_depend_on_position():
    """TRANSLATION names only functionals whose forces really change under a translation, so
    the test above cannot excuse one that should be invariant."""
    for name, kind in TRANSLATION.items():
        spec = CASES[name]
        m = spec.mesh()
        shift = np.array([3.0, -7.0, 11.0])[: m.dim]
        moved = m.with_vertices(m.vertices + shift)
        f, g = spec.factory(m), spec.factory(moved)
        same_forces = np.allclose(g.gradient(moved), f.gradient(m), rtol=1e-9, atol=1e-9)
        assert same_forces == (kind == "constant"), name
        if kind == "constant":
            assert g.total(moved) != pytest.approx(f.total(m)), name


def test_rigid_motion_leaves_position_dependent_energies_finite(case):
    _, f, m, spec = case
    if not spec.invariant:  # depends on position by design (potentials, gravity, enclosed measures from the origin)
        q, _ = np.linalg.qr(np.random.default_rng(5).normal(size=(3, 3)))
        assert np.isfinite(f.total(m.with_vertices(m.vertices @ q.T + [0.3, -0.2, 0.1])))


def test_convex_model_of_convex_blocks_is_exact():
    """Blocks that are already positive semidefinite pass through the projection unchanged."""
    from shapeopt.functionals.base import psd_blocks

    rng = np.random.default_rng(0)
    A = rng.normal(size=(5, 12, 12))
    spd = (A @ A.transpose(0, 2, 1)).reshape(5, 4, 3, 4, 3)
    assert np.allclose(psd_blocks(spd), spd)
    indefinite = (A + A.transpose(0, 2, 1)).reshape(5, 4, 3, 4, 3)
    w = np.linalg.eigvalsh(psd_blocks(indefinite).reshape(5, 12, 12))
    assert w.min() > -1e-12
