"""The shear stiffness of the polymer network (the neo-Hookean completion of Flory–Rehner).

The Flory–Rehner elastic term of :class:`~shapeopt_hydrogel.hydrogel.Hydrogel` assumes the
network stretches isotropically: it depends on each element's volume only, through
``alpha^2 = (V / V0)^(2/3)``.  The affine network model it comes from has energy density
``~ tr(C) / 3`` in general, with ``C`` the right Cauchy–Green tensor, which equals
``alpha^2`` exactly when the deformation is isotropic.  The difference is this functional:

    W = modulus * V0 * (tr(C) / k - (V / V0)^(2/k)),      C = G_ref^-1 G

per element of grade k (``G``, ``G_ref`` the Gram matrices of the current and reference edge
vectors).  By the AM–GM inequality on the eigenvalues of ``C``, ``W >= 0``, with equality
exactly for isotropic (pure swelling) deformations: free swelling is untouched, while the
gel now resists shear like a rubber.

Without it the Hydrogel energy is a sum ``sum_e V0_e f(J_e)`` over the elements' volume
ratios ``J = V / V0`` alone, with ``f`` convex (with the paper's parameters and ``r_sw = 3``,
for every ``J`` below 15.5), so by Jensen's inequality a true minimiser at a fixed total volume
has uniform ``J``: in the continuum it has no shear stiffness.  On a mesh, its exact Hessian at
the free equilibrium has 11 zero eigenvalues: the 6 rigid-body motions and the 5 isochoric
affine deformations ``x -> A x`` with ``det A = 1``, which keep every element's volume; every
other deformation is held only by volumetric locking (more elements than vertex coordinates).
With this functional only the 6 rigid modes remain (``tests/hydrogel/test_zero_modes.py``;
``docs/paper-protocol.md``).

For a gel built by ``Hydrogel(ref, ..., d, phiref, phi0)`` the network's modulus in these
units is ``-d * (phiref / phi0)^(2/3)``: :meth:`NetworkShear.for_gel` reads it off.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from shapeopt.errors import FunctionalError, MeshError, ParameterError
from shapeopt.field import Field
from shapeopt.functionals.base import Functional
from shapeopt.functionals.packed import PackedHessians
from shapeopt.mesh.mesh import kernel_chunk
from shapeopt.mesh import measure as _measure

if TYPE_CHECKING:
    from shapeopt.mesh import Mesh

    from .hydrogel import Hydrogel

__all__ = ["NetworkShear"]


def _tet_hessian_basis():
    """``(25, 144)``: rows 0-8 the tetrahedron's ``d2(6 V_signed)`` per coordinate-major edge
    coordinate (:data:`shapeopt.mesh.measure.TET_VOLUME_HESSIAN_BASIS_T`), rows 9-24 the map
    of a vertex weight ``M_ab`` onto ``H[a, i, b, i]`` for every coordinate ``i``."""
    kron = np.zeros((16, 4, 3, 4, 3))
    for a in range(4):
        for b in range(4):
            for i in range(3):
                kron[4 * a + b, a, i, b, i] = 1.0
    return np.vstack([_measure.TET_VOLUME_HESSIAN_BASIS_T, kron.reshape(16, 144)])


_TET_HESSIAN_BASIS = _tet_hessian_basis()


class NetworkShear(Functional):
    """Shear energy of a swollen network (see the module docstring).

    Parameters
    ----------
    reference_mesh : Mesh
        The reference (as-prepared) state; its top-grade elements are the elements.
    modulus : float or Field
        Shear modulus in energy per reference measure (a Field on the top grade for
        spatially varying networks).
    grade : int, optional
        Defaults to the reference's top grade.
    """

    def __init__(self, reference_mesh: Mesh, modulus: float | Field = 1.0, grade: int | None = None) -> None:
        super().__init__()
        k = reference_mesh.max_grade if grade is None else int(grade)
        if k < 1 or k > reference_mesh.max_grade:
            raise ParameterError(f"NetworkShear grade must be between 1 and {reference_mesh.max_grade}, got {grade!r}")
        self.grade = k
        values: Any
        if isinstance(modulus, Field):
            if modulus.grade != k or modulus.shape != ():
                raise ParameterError(f"a NetworkShear modulus Field must hold one number per grade-{k} element")
            values = modulus.values
        else:
            try:
                values = float(modulus)
            except (TypeError, ValueError):
                raise ParameterError(f"NetworkShear modulus must be a number or a Field, got {modulus!r}") from None
        if not np.all(np.isfinite(values)) or np.any(np.asarray(values) < 0):
            raise ParameterError(f"NetworkShear modulus must be finite and >= 0, got {modulus!r}")
        self.modulus = modulus
        X = reference_mesh.element_coordinates(k)
        E = _measure.edge_vectors(X)
        S = np.einsum("nai,nbi->nab", E, E)
        V0 = _measure.measure(X)
        bad = np.flatnonzero(~(V0 > 0))
        if bad.size:
            raise MeshError(f"reference element {int(bad[0])} of NetworkShear is degenerate (zero measure)")
        self._S_inv = np.linalg.inv(S)
        self._V0 = V0
        self._count = X.shape[0]

    @classmethod
    def for_gel(cls, gel: Hydrogel) -> NetworkShear:
        """The network shear matching a :class:`~shapeopt_hydrogel.hydrogel.Hydrogel`'s
        elastic term: modulus ``-d (phiref / phi0)^(2/3)`` on its reference."""
        d = gel.d.values if isinstance(gel.d, Field) else gel.d
        phi0 = gel.phi0.values if isinstance(gel.phi0, Field) else gel.phi0
        modulus: Any = -np.asarray(d, dtype=float) * np.cbrt((gel.phiref / np.asarray(phi0, dtype=float)) ** 2)
        if np.ndim(modulus):
            modulus = Field(gel.reference, modulus, grade=gel.grade if gel.grade is not None else gel.reference.max_grade)
        else:
            modulus = float(modulus)
        return cls(gel.reference, modulus, grade=gel.grade)

    def element_data(self, mesh, grade):
        if mesh.count(grade) != self._count:
            raise FunctionalError(
                f"NetworkShear was built on a reference with {self._count} grade-{grade} elements; "
                f"this mesh has {mesh.count(grade)}")
        data = {"S_inv": self._S_inv, "V0": self._V0}
        if isinstance(self.modulus, Field):
            data["modulus"] = self.modulus.values
        return data

    def _modulus(self, el):
        return el.data["modulus"] if "modulus" in el.data else self.modulus

    def _parts(self, el):
        E = _measure.edge_vectors(el.X)
        Sinv = el.data["S_inv"]
        V0 = el.data["V0"]
        k = E.shape[1]
        V, dV = _measure.measure_gradient(el.X)
        ratio = V / V0
        return E, Sinv, V0, k, V, dV, ratio

    def element_values(self, el):
        E, Sinv, V0, k, V, _, ratio = self._parts(el)
        trace = np.einsum("nab,nai,nbi->n", Sinv, E, E)
        return self._modulus(el) * V0 * (trace / k - ratio ** (2.0 / k))

    def element_gradients(self, el):
        if el.grade == 3 and el.mesh.dim == 3:
            return self._tet_gradients(el)
        E, Sinv, V0, k, V, dV, ratio = self._parts(el)
        mu = self._modulus(el) * np.ones_like(V0)
        trace = np.einsum("nab,nai,nbi->n", Sinv, E, E)
        value = mu * V0 * (trace / k - ratio ** (2.0 / k))
        dE = 2.0 * np.einsum("nab,nbi->nai", Sinv, E) / k  # d(tr/k)/d edges
        grad = np.zeros_like(el.X)
        grad[:, 1:] = dE
        grad[:, 0] = -dE.sum(axis=1)
        grad *= (mu * V0)[:, None, None]
        # d/dx of V0 (V/V0)^(2/k) = (2/k) (V/V0)^(2/k - 1) dV
        grad -= ((2.0 / k) * mu * ratio ** (2.0 / k - 1.0))[:, None, None] * dV
        return value, grad

    def _tet_gradients(self, el):
        """The tetrahedron case on coordinate-major coordinates ``(3, 4, n)``: the same
        formulas as the general path, on long unit-stride rows; a large batch chunk by chunk
        into whole-batch outputs."""
        value, grad = np.empty(el.n), np.empty((3, 4, el.n))
        for part, chunk in el.chunks(kernel_chunk(el.n)):
            value[part] = self._tet_values_and_gradients(chunk, grad[:, :, part])
        return value, grad.transpose(2, 1, 0)

    def _tet_values_and_gradients(self, el, grad):
        """Element values, and their gradients written into ``grad`` ``(3, 4, n)``."""
        XT = el.scratch_XT()
        V, G = _measure.measure_gradient_T(XT)  # |V| and d|V|/dx, (n,) and (3, 4, n)
        E = XT[:, 1:, :] - XT[:, :1, :]  # E[j, a]: coordinate j of edge a, (3, 3, n)
        S = el.data["S_inv"]  # (n, 3, 3)
        V0 = el.data["V0"]
        mu = self._modulus(el) * np.ones_like(V0)
        W = np.empty_like(E)  # W[:, a] = sum_b S_ab E_b: half the gradient of tr(C) per edge
        for a in range(3):
            np.multiply(S[:, a, 0], E[:, 0], out=W[:, a])
            W[:, a] += S[:, a, 1] * E[:, 1]
            W[:, a] += S[:, a, 2] * E[:, 2]
        trace = np.einsum("jan,jan->n", E, W)
        ratio = V / V0
        p = 2.0 / 3.0
        value = mu * V0 * (trace / 3.0 - ratio ** p)
        # d(tr C / 3)/d edge a = (2/3) W_a, onto the edge's end vertex and minus onto vertex 0
        W *= mu * V0 * p
        grad[:, 1:] = W
        np.sum(W, axis=1, out=grad[:, 0])
        np.negative(grad[:, 0], out=grad[:, 0])
        # minus d/dx of V0 (V/V0)^(2/3) = (2/3) (V/V0)^(-1/3) dV
        G *= p * mu * ratio ** (p - 1.0)
        grad -= G
        return value

    def element_hessians(self, el):
        packed = self.element_packed_hessians(el)
        if packed is not None:
            return packed.full()
        E, Sinv, V0, k, V, dV, ratio = self._parts(el)
        mu = self._modulus(el) * np.ones_like(V0)
        n, kp1, dim = el.X.shape
        # tr(Sinv G)/k is quadratic: Hessian 2 Sinv_ab delta_ij / k on edges, spread to vertices
        D = np.zeros((kp1, k))
        D[1:, :] = np.eye(k)
        D[0, :] = -1.0
        M = (D @ Sinv @ D.T) * ((2.0 / k) * mu * V0)[:, None, None]  # vertex-vertex weights
        p = 2.0 / k
        c1 = mu * p * ratio ** (p - 1.0)  # coefficient of d2V
        c2 = mu * p * (p - 1.0) * ratio ** (p - 2.0) / V0  # coefficient of dV dV^T
        flat = dV.reshape(n, kp1 * dim)
        # -c2 dV dV^T, written straight into the output (no temporaries of the block size)
        H = np.multiply(flat[:, :, None], (-c2[:, None] * flat)[:, None, :]).reshape(n, kp1, dim, kp1, dim)
        for i in range(dim):  # the quadratic term couples equal coordinates only
            H[:, :, i, :, i] += M
        if k == 3 and dim == 3:
            # d2V = sign d2(6 V_signed) / 6, added in place
            _measure.add_tet_volume_hessian(H, el.X, -c1 * np.sign(_measure.signed_measure(el.X)) / 6.0)
        else:
            H -= c1[:, None, None, None, None] * _measure.measure_hessian(el.X)
        return H

    def element_packed_hessians(self, el):
        """The tetrahedron case: the volume term's Hessian and the quadratic term's
        ``M (x) I`` are both linear in per-element coefficients (the scaled edges, the 4 x 4
        vertex weights ``M``), so they are one product with a constant ``(25, 144)`` basis;
        the ``dV dV^T`` term is an outer product.  Equal to the general path."""
        if not (el.grade == 3 and el.mesh.dim == 3):
            return None
        packed = PackedHessians.empty(el.n, 4, 3)
        # each chunk's geometry stays in the cache while its entries are written
        for part, chunk in el.chunks(kernel_chunk(el.n, packed.chunk)):
            self._add_packed_tet_hessians(chunk, packed.section(part))
        packed.mark_written()
        return packed

    def _add_packed_tet_hessians(self, el, packed):
        XT = el.scratch_XT()
        Vs, G = _measure.signed_tet_volume_gradient_T(XT)  # (n,), (3, 4, n)
        n = Vs.shape[0]
        S = el.data["S_inv"]
        V0 = el.data["V0"]
        mu = self._modulus(el) * np.ones_like(V0)
        ratio = np.abs(Vs) / V0
        p = 2.0 / 3.0
        c1 = mu * p * ratio ** (p - 1.0)  # coefficient of d2|V| = sign d2(6 V_signed) / 6
        c2 = mu * p * (p - 1.0) * ratio ** (p - 2.0) / V0  # coefficient of dV dV^T (the sign squares away)
        coef = np.empty((25, n))
        np.multiply(_measure.tet_edges_T(XT), -c1 * np.sign(Vs) / 6.0, out=coef[:9])
        # M = D S D^T (2/3) mu V0 with D the edge-to-vertex map: M[a+1, b+1] = S_ab,
        # M[0, b+1] = -sum_a S_ab, M[0, 0] = sum_ab S_ab
        M = coef[9:].reshape(4, 4, n)
        M[1:, 1:] = S.transpose(1, 2, 0)
        M[0, 1:] = -S.sum(axis=1).T
        M[1:, 0] = M[0, 1:]
        M[0, 0] = S.sum(axis=(1, 2))
        coef[9:] *= (2.0 / 3.0) * mu * V0
        packed.add_outer(G.transpose(1, 0, 2), -c2)
        packed.add_linear(_TET_HESSIAN_BASIS, coef)

    def __repr__(self):
        m = "Field" if isinstance(self.modulus, Field) else f"{self.modulus:g}"
        return f"NetworkShear(modulus={m}, grade={self.grade})"
