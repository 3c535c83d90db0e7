"""The zero modes of the volume-only Flory–Rehner energy at the free equilibrium.

The ``Hydrogel`` energy depends on each element's volume only, so every deformation that keeps
every element's volume costs nothing to second order: the 6 rigid-body motions and the 5
isochoric affine deformations ``x -> A x`` (``A`` symmetric and traceless to first order,
``det A = 1``).  On a mesh with more elements than vertex coordinates nothing else keeps every
volume (volumetric locking), so the exact Hessian has exactly 11 zero eigenvalues.  The
network's shear stiffness (``NetworkShear``) leaves only the 6 rigid modes.
"""

import numpy as np
import pytest

import shapeopt as so
from shapeopt_hydrogel import Hydrogel, NetworkShear, phi0_for_swelling_ratio
from shapeopt_hydrogel.study import confine

#: an eigenvalue below this fraction of the largest is zero to round-off (measured: <= 1e-15)
ZERO = 1e-10


@pytest.fixture(scope="module")
def gel():
    ref = so.meshgen.ball(radius=1.0, h=0.4, surface_h=0.4, seed=0)
    # more elements than vertex coordinates: the volumes lock every non-affine deformation
    assert ref.count(3) > ref.vertices.size
    return ref, Hydrogel.flory_rehner(ref, chi=0.499, phi_initial=phi0_for_swelling_ratio(3.0), phi_ref=0.0359465)


def free_equilibrium(ref, gel, energies=()):
    mesh, stage = confine(ref, gel, (), name="free", progress=False, method="newton", gtol=1e-13,
                          extra_energies=energies)
    assert stage.converged and stage.force < 1e-13 * stage.force_scale
    assert so.Volume().total(mesh) / so.Volume().total(ref) == pytest.approx(3.0, rel=1e-8)
    return mesh


def spectrum(H):
    """Eigenvalues relative to the largest in magnitude, sorted by magnitude, and their vectors."""
    w, Q = np.linalg.eigh(H)
    order = np.argsort(np.abs(w))
    return np.abs(w[order]) / np.abs(w).max(), Q[:, order]


def rigid_fields(mesh):
    """The 3 translations and 3 rotations about the centroid, as flat vertex-major vectors."""
    x = mesh.vertices - mesh.vertices.mean(axis=0)
    fields = [np.tile(e, (len(x), 1)) for e in np.eye(3)]
    fields += [np.cross(e, x) for e in np.eye(3)]
    return np.column_stack([f.ravel() for f in fields])


def isochoric_affine_fields(mesh):
    """``x -> (A - tr(A)/3 I) x`` for a basis of the 5 symmetric traceless matrices ``A``."""
    x = mesh.vertices - mesh.vertices.mean(axis=0)
    basis = []
    for i, j in ((0, 1), (0, 2), (1, 2)):
        A = np.zeros((3, 3))
        A[i, j] = A[j, i] = 1.0
        basis.append(A)
    for k in (0, 1):
        A = np.zeros((3, 3))
        A[k, k], A[k + 1, k + 1] = 1.0, -1.0
        basis.append(A)
    fields = []
    for A in basis:
        A = A - np.trace(A) / 3.0 * np.eye(3)
        fields.append((x @ A.T).ravel())
    return np.column_stack(fields)


def span_cosines(fields, null):
    """Cosines of the principal angles between span(fields) and span(null) (orthonormal)."""
    basis, _ = np.linalg.qr(fields)
    return np.linalg.svd(basis.T @ null, compute_uv=False)


def out_of(null, fields):
    """Relative size of each field's component outside span(null) (orthonormal columns)."""
    rest = fields - null @ (null.T @ fields)
    return np.linalg.norm(rest, axis=0) / np.linalg.norm(fields, axis=0)


def test_volume_only_energy_has_eleven_zero_modes(gel):
    ref, hydrogel = gel
    free = free_equilibrium(ref, hydrogel)
    rel, Q = spectrum(hydrogel.hessian(free).toarray())
    assert np.count_nonzero(rel < ZERO) == 11
    assert rel[10] < 1e-14 and rel[11] > 1e-6        # measured: 6e-17 and 3.2e-5
    null = Q[:, :11]
    rigid, affine = rigid_fields(free), isochoric_affine_fields(free)
    # every rigid motion and every isochoric affine deformation is a null vector ...
    assert out_of(null, rigid).max() < 1e-9
    assert out_of(null, affine).max() < 1e-9
    # ... and together they span the whole null space: the 5 extra modes are the affine ones
    cosines = span_cosines(np.column_stack([rigid, affine]), null)
    assert cosines.size == 11 and cosines.min() > 1 - 1e-9
    # the null space beyond the rigid modes (its part orthogonal to them) is 5-dimensional
    # and is the span of the isochoric affine fields (their parts orthogonal to the rigid modes)
    R, _ = np.linalg.qr(rigid)
    extra = null - R @ (R.T @ null)
    U, s, _ = np.linalg.svd(extra, full_matrices=False)
    assert np.count_nonzero(s > 1e-6) == 5 and s[5:].max() < 1e-9
    assert span_cosines(affine - R @ (R.T @ affine), U[:, :5]).min() > 1 - 1e-9


def test_free_equilibria_of_the_volume_only_energy_are_affine(gel):
    """Volumetric locking: a free equilibrium (every element at the same volume ratio) is the
    reference mapped by one affine map of determinant r_sw, whichever one Newton lands on."""
    ref, hydrogel = gel
    free = free_equilibrium(ref, hydrogel)
    J = free.measures() / ref.measures()
    assert np.ptp(J) < 1e-12 * J.mean()
    X = np.column_stack([ref.vertices, np.ones(ref.count(0))])
    fit, *_ = np.linalg.lstsq(X, free.vertices, rcond=None)
    assert np.abs(X @ fit - free.vertices).max() < 1e-10
    assert np.linalg.det(fit[:3]) == pytest.approx(3.0, rel=1e-10)


def test_network_shear_leaves_only_the_rigid_modes(gel):
    ref, hydrogel = gel
    shear = NetworkShear.for_gel(hydrogel)
    free = free_equilibrium(ref, hydrogel, energies=[(shear, 1.0)])
    H = (hydrogel.hessian(free) + shear.hessian(free)).toarray()
    rel, Q = spectrum(H)
    assert np.count_nonzero(rel < ZERO) == 6
    assert rel[5] < 1e-14 and rel[6] > 1e-3          # measured: 5e-16 and 2.1e-2
    null = Q[:, :6]
    rigid, affine = rigid_fields(free), isochoric_affine_fields(free)
    assert span_cosines(rigid, null).min() > 1 - 1e-9
    # the isochoric affine deformations now cost energy
    assert out_of(null, affine).min() > 0.99
    rayleigh = np.einsum("ik,ij,jk->k", affine, H, affine) / np.einsum("ik,ik->k", affine, affine)
    assert rayleigh.min() > 1e-3 * np.abs(np.linalg.eigvalsh(H)).max()


def test_volume_only_energy_is_convex_in_the_volume_ratio():
    """``E = sum_e V0_e f(J_e)`` with ``f'(J) = P``, the element pressure: ``f`` is convex
    (``P`` rises with ``J``) from full compression (``phi = 1``) up to ``J = 15.5`` with the
    paper's parameters and ``r_sw = 3`` (its elastic term ``J^(2/3)`` is concave and wins
    beyond), so Jensen's inequality holds for every state of the study."""
    tet = so.Mesh(np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]]), np.array([[0, 1, 2, 3]]))
    phi0 = phi0_for_swelling_ratio(3.0)
    gel = Hydrogel.flory_rehner(tet, chi=0.499, phi_initial=phi0, phi_ref=0.0359465)

    def f2(J, h=1e-5):
        P = [gel.element_pressure(tet.with_vertices(tet.vertices * j ** (1 / 3)))[0]
             for j in (J * (1 - h), J * (1 + h))]
        return (P[1] - P[0]) / (2 * h * J)

    assert all(f2(J) > 0 for J in np.geomspace(phi0 * 1.001, 15.4, 200))
    assert all(f2(J) < 0 for J in np.geomspace(15.7, 100.0, 50))
