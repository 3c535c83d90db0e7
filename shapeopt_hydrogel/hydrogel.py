"""The Flory-Rehner hydrogel functional.

Per top-grade element with current measure ``V``, reference measure ``V0`` and polymer
fraction ``phi = phi0 V0 / V`` (Morpho's coefficient form, DESIGN.md section 5):

    E = (a phi ln phi + b (1-phi) ln(1-phi) + c phi (1-phi)) V
        + d (ln(phiref/phi)/3 - (phiref/phi)^(2/3) + 1) V0

The energy depends on each element's ``V`` only, so its shape gradient is
``dE/dx = P(phi) dV/dx`` with the element pressure ``P = dE/dV`` and its Hessian is
``dP/dV dV dV^T + P d2V`` with ``dP/dV = -(phi/V) dP/dphi``.  The pressure, its slope and
an ionic gel's Donnan term are those of :mod:`shapeopt_hydrogel.thermodynamics`, which also
holds the scalar physics of free swelling.

The physical form (paper section 2) is ``a = 0, b = 1, c = chi, d = -elastic,
phi0 = phi_initial, phiref = phi_ref``: :meth:`Hydrogel.flory_rehner`.

Outside the energy's domain (``phi >= 1``, or an element whose orientation differs from the
reference's) the energy is ``+inf`` and the gradient is NaN on the offending elements, so an
optimizer sees a non-finite trial energy and rejects the step; nothing is clipped.
"""

from __future__ import annotations

import numbers
import warnings
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from shapeopt.errors import FunctionalError, ParameterError, ShapeOptWarning
from shapeopt.field import Field
from shapeopt.functionals.base import Functional
from shapeopt.functionals.packed import PackedHessians
from shapeopt.mesh import measure as _measure
from shapeopt.mesh.mesh import kernel_chunk

from .thermodynamics import (
    check_parameter,
    check_parameter_values,
    donnan_log,
    donnan_pressure,
    element_pressure_of_phi,
    equilibrium_phi,
    free_swelling_phi,
    is_ionic,
    phi0_for_swelling_ratio,
    pressure_from_shared_terms,
    pressure_slope,
    swelling_ratio,
)

if TYPE_CHECKING:
    from shapeopt.functionals.physics import Gravity
    from shapeopt.mesh import Mesh
    from shapeopt.selection import Selection

__all__ = ["Hydrogel"]

# polymer fractions this close to 1 (or below this) are finite but lose most of their digits
_PHI_NEAR_ONE = 1e-10
_PHI_TINY = 1e-12


class Hydrogel(Functional):
    """Flory-Rehner free energy of a hydrogel, per top-grade element (Morpho's coefficient form).

    Parameters
    ----------
    reference_mesh : Mesh
        The reference state: its element measures ``V0`` (unsigned) and, where grade == dim,
        element orientations are computed once here.  Evaluated meshes must have the same
        elements of this grade.
    a : float
        Coefficient of the mixing energy's ``phi ln phi`` (per current measure; the module
        docstring has the whole energy).
    b : float
        Coefficient of ``(1 - phi) ln(1 - phi)``.
    c : float
        Coefficient of ``phi (1 - phi)``: the Flory-Huggins ``chi`` of the physical form.
    d : float or Field
        Coefficient of the elastic term ``(ln(phiref/phi)/3 - (phiref/phi)^(2/3) + 1) V0``:
        ``-elastic`` in the physical form; a :class:`~shapeopt.Field` on the element grade
        for a spatially varying stiffness.
    phiref : float
        Reference polymer fraction of the elastic network, > 0.
    phi0 : float or Field
        Polymer fraction of each element in the reference state, in (0, 1); a number or a
        Field on the element grade.
    grade : int, optional
        Element grade, default the reference mesh's top grade.
    charge_fraction : float or Field
        Fixed charges per monomer ``f`` in [0, 1) (a number or a Field on the element grade);
        default 0, a neutral gel.  Nonzero adds the ideal Donnan term (:mod:`~shapeopt_hydrogel.thermodynamics`).
    salt : float
        Salt concentration ``c_s >= 0`` of the bath, per lattice site (``c_s`` in mol/L times
        ``N_A nu_s``; for water ``nu_s = 0.030 nm^3``, 1 M is 0.018).  Default 0: counterions only.

    Notes
    -----
    The paper's gel is ``Hydrogel(m, a=0, b=1, c=0.499, d=-1, phiref=0.0359465, phi0=0.6)``,
    or equivalently ``Hydrogel.flory_rehner(m, chi=0.499, phi_initial=0.6, phi_ref=0.0359465)``.

    Outside the domain (an element with ``phi >= 1`` or inverted relative to the reference)
    ``total`` is ``+inf`` and the gradient is NaN on those elements; a :class:`ShapeOptWarning`
    names the first such element.  Finite but suspicious states (``phi`` within 1e-10 of 1
    or below 1e-12) also warn.
    """

    def __init__(
        self,
        reference_mesh: Mesh,
        a: float = 0.0,
        b: float = 1.0,
        c: float = 0.0,
        d: float | Field | ArrayLike = -1.0,
        phiref: float | None = None,
        phi0: float | Field | ArrayLike | None = None,
        grade: int | None = None,
        charge_fraction: float | Field | ArrayLike = 0.0,
        salt: float = 0.0,
    ) -> None:
        super().__init__()
        if not hasattr(reference_mesh, "max_grade"):
            raise ParameterError(f"Hydrogel needs a reference Mesh as its first argument, got {reference_mesh!r}")
        top = reference_mesh.max_grade
        if grade is None:
            grade = top
        if isinstance(grade, bool) or not isinstance(grade, numbers.Integral):
            raise ParameterError(f"Hydrogel parameter grade must be an integer, got {grade!r}")
        if top < 1 or not 1 <= grade <= top:
            raise ParameterError(
                f"Hydrogel parameter grade = {grade} is not available on the reference mesh, whose grades with a "
                f"measure are 1..{top}; give a grade in that range (default: the top grade {top})"
            )
        self.grade = int(grade)
        self.a: float = check_parameter("a", a)
        self.b: float = check_parameter("b", b)
        self.c: float = check_parameter("c", c)
        if phiref is None:
            raise ParameterError("Hydrogel parameter phiref is required: a number > 0 (the paper uses 0.0359465)")
        self.phiref: float = check_parameter("phiref", phiref, low=0.0)
        if phi0 is None:
            raise ParameterError("Hydrogel parameter phi0 is required: a number in (0, 1) or a Field on the element grade")
        self.phi0: float | Field = self._coefficient("phi0", phi0, reference_mesh, low=0.0, high=1.0)
        self.d: float | Field = self._coefficient("d", d, reference_mesh)
        self.charge_fraction: float | Field
        if isinstance(charge_fraction, Field):
            self.charge_fraction = self._coefficient("charge_fraction", charge_fraction, reference_mesh)
            values = charge_fraction.values
            if np.any(values < 0) or np.any(values >= 1):
                e = int(np.flatnonzero((values < 0) | (values >= 1))[0])
                raise ParameterError(f"Hydrogel parameter charge_fraction is {float(values[e])!r} on element {e}; "
                                     "it must be in [0, 1) on every element")
        else:
            self.charge_fraction = check_parameter("charge_fraction", charge_fraction, low=0.0, high=1.0,
                                                   low_open=False, valid="[0, 1)")
        self.salt: float = check_parameter("salt", salt, low=0.0, low_open=False, valid="[0, inf)")
        self.fields = tuple(f for f in (self.phi0, self.d, self.charge_fraction) if isinstance(f, Field))

        X = reference_mesh.element_coordinates(self.grade)
        V0 = _measure.measure(X)
        self._signed = reference_mesh.dim == self.grade
        sign = np.sign(_measure.signed_measure(X)) if self._signed else np.ones_like(V0)
        bad = np.flatnonzero(~(V0 > 0) | (sign == 0))
        if bad.size:
            e = int(bad[0])
            raise ParameterError(
                f"Hydrogel reference element {e} (vertices {reference_mesh.cells(self.grade)[e].tolist()}) has zero "
                f"measure ({bad.size} degenerate reference element(s)); fix the reference mesh"
            )
        self.reference: Mesh = reference_mesh
        self._V0 = V0
        self._sign = sign
        self._phi0_near_one_warning()

    @classmethod
    def flory_rehner(
        cls,
        reference: Mesh,
        chi: float,
        phi_initial: float | Field | ArrayLike,
        phi_ref: float,
        elastic: float | Field | ArrayLike = 1.0,
        grade: int | None = None,
        charge_fraction: float | Field | ArrayLike = 0.0,
        salt: float = 0.0,
    ) -> Hydrogel:
        """The physical form (paper section 2): ``a=0, b=1, c=chi, d=-elastic``,
        ``phi0=phi_initial``, ``phiref=phi_ref``; ``phi_initial``, ``elastic`` and
        ``charge_fraction`` may be Fields.  ``charge_fraction`` and ``salt``: an ionic gel."""
        if isinstance(elastic, Field):
            d = -elastic
            check_parameter_values("elastic", elastic.values, low=0.0)
        else:
            d = -check_parameter("elastic", elastic, low=0.0, low_open=False, valid="[0, inf)")
        return cls(reference, a=0.0, b=1.0, c=check_parameter("chi", chi), d=d, phiref=phi_ref, phi0=phi_initial,
                   grade=grade, charge_fraction=charge_fraction, salt=salt)

    def polymer_weight(self, buoyant_density: float, g: float | ArrayLike = 9.81) -> Gravity:
        """The gel's weight in its solvent: a :class:`shapeopt.Gravity` whose mass is the
        polymer's, ``buoyant_density * phi0 * V_reference`` per element.

        ``buoyant_density`` is the polymer's density minus the solvent's (mass per polymer
        volume).  The solvent the gel takes up is neutrally buoyant, so the weight is fixed by
        the reference state however far the gel swells, and where the origin is does not
        change the answer.  ``g`` is :class:`shapeopt.Gravity`'s.
        """
        from shapeopt.functionals.physics import Gravity

        rho = check_parameter("buoyant_density", buoyant_density)
        phi0 = self.phi0.values if isinstance(self.phi0, Field) else self.phi0
        return Gravity(rho * np.asarray(phi0, dtype=float) * np.ones(self.reference.count(self.element_grade(self.reference))), g,
                          reference=self.reference)

    def _coefficient(self, name, value, mesh, low=None, high=None):
        if isinstance(value, Field):
            if value.grade != self.grade:
                raise ParameterError(
                    f"Hydrogel parameter {name} is a Field on grade {value.grade}; it must live on the element grade "
                    f"{self.grade} (Field(mesh, values, grade={self.grade}))"
                )
            if value.shape != ():
                raise ParameterError(f"Hydrogel parameter {name} must be a scalar Field, got value shape {value.shape}")
            if value.values.shape[0] != mesh.count(self.grade):
                raise ParameterError(
                    f"Hydrogel parameter {name} has {value.values.shape[0]} values; the reference mesh has "
                    f"{mesh.count(self.grade)} grade-{self.grade} elements"
                )
            check_parameter_values(name, value.values, low, high)
            return value
        return check_parameter(name, value, low=low, high=high)

    def _phi0_near_one_warning(self):
        phi0 = self.phi0.values if isinstance(self.phi0, Field) else np.asarray([self.phi0])
        near = np.flatnonzero(phi0 > 1.0 - 1e-6)
        if near.size:
            warnings.warn(
                f"Hydrogel phi0 = {phi0[near[0]]!r} (element {int(near[0])}) is within 1e-6 of 1: the reference state is "
                "almost pure polymer and any compression leaves the energy's domain",
                ShapeOptWarning, stacklevel=3)

    # -- parameters per element -----------------------------------------------------------
    def _parameters(self, el):
        """``(phi0, d, charge_fraction)`` of the batch: numbers, or per-element values of Fields."""
        values = iter(el.fields)
        return tuple(next(values) if isinstance(v, Field) else v for v in (self.phi0, self.d, self.charge_fraction))

    def element_data(self, mesh, grade):
        if mesh.count(grade) != self._V0.shape[0]:
            raise FunctionalError(
                f"Hydrogel was built on a reference with {self._V0.shape[0]} grade-{grade} elements; this mesh has "
                f"{mesh.count(grade)}: evaluate it on meshes with the reference's topology"
            )
        return {"V0": self._V0, "sign": self._sign}

    # -- kernels ----------------------------------------------------------------------------
    def _state(self, el, need_gradient):
        """Current measure, its gradient (optional) and the in-domain mask."""
        X = el.X
        if self._signed:
            if need_gradient:
                Vs, dV = _measure.signed_measure_gradient(X)
            else:
                Vs, dV = _measure.signed_measure(X), None
            sign = el.data["sign"]
            V = Vs * sign
            if dV is not None:
                dV *= sign[:, None, None]
        else:
            if need_gradient:
                V, dV = _measure.measure_gradient(X)
            else:
                V, dV = _measure.measure(X), None
        return V, dV

    def _phi(self, el, V):
        phi0 = self._parameters(el)[0]
        V0 = el.data["V0"]
        with np.errstate(divide="ignore", invalid="ignore"):
            phi = phi0 * V0 / V
        ok = (V > 0) & (phi < 1.0)
        return phi, ok

    def _energy(self, el, V, phi, ok, with_pressure=False):
        """Element energies (+inf outside the domain) and, optionally, pressures P = dE/dV
        (NaN outside), sharing the three transcendental evaluations between them."""
        phi0, d, f = self._parameters(el)
        V0 = el.data["V0"]
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            n = phi0 * V0  # polymer content phi V, exact in the reference
            log_phi = np.log(phi)
            log_solvent = np.log1p(-phi)  # ln(1 - phi), accurate as phi -> 0
            cbrt_phi = np.cbrt(phi)
            c23 = np.cbrt(self.phiref * self.phiref)
            # (1-phi) V = V - phi V = V - n: no cancellation in (1-phi) for small phi
            E = self.c * n * (1.0 - phi)
            if self.a != 0.0:
                E += self.a * n * log_phi
            if self.b != 0.0:
                E += self.b * (V - n) * log_solvent
            # elastic: ln(phiref/phi)/3 - (phiref/phi)^(2/3) + 1
            E += d * V0 * ((np.log(self.phiref) - log_phi) / 3.0 - c23 / (cbrt_phi * cbrt_phi) + 1.0)
            if is_ionic(f):
                E += V * donnan_pressure(phi, f, self.salt) + n * f * donnan_log(phi, f, self.salt)
            E[~ok] = np.inf
            if not with_pressure:
                return E
            P = pressure_from_shared_terms(phi, log_solvent, cbrt_phi, self.a, self.b, self.c, d, c23, phi0, f,
                                           self.salt)
            P[~ok] = np.nan
        return E, P

    def _pressure(self, el, phi):
        phi0, d, f = self._parameters(el)
        return element_pressure_of_phi(phi, self.a, self.b, self.c, d, self.phiref, phi0, f, self.salt)

    def _warn(self, el, phi, ok):
        if not np.all(ok):
            bad = np.flatnonzero(~ok)
            e = int(el.ids[bad[0]])
            why = "is inverted relative to the reference" if not phi[bad[0]] > 0 or not np.isfinite(phi[bad[0]]) \
                else "is compressed to phi >= 1"
            warnings.warn(
                f"Hydrogel element {e} {why} ({bad.size} element(s) outside the energy's domain): the energy is +inf "
                "and an optimizer rejects this step", ShapeOptWarning, stacklevel=4)
            return
        edge = np.flatnonzero((phi > 1.0 - _PHI_NEAR_ONE) | (phi < _PHI_TINY))
        if edge.size:
            e = int(el.ids[edge[0]])
            warnings.warn(
                f"Hydrogel element {e} has a polymer fraction phi at the edge of (0, 1) (within 1e-10 of 1 or below 1e-12) "
                f"({edge.size} such element(s)): its energy is finite but loses precision",
                ShapeOptWarning, stacklevel=4)

    def element_values(self, el):
        if self._signed and el.grade == 3:
            return self._tet_values(el)
        V, _ = self._state(el, need_gradient=False)
        phi, ok = self._phi(el, V)
        self._warn(el, phi, ok)
        return self._energy(el, V, phi, ok)

    def _tet_values(self, el):
        """The 3D fast path; a large batch chunk by chunk (:func:`~shapeopt.mesh.mesh.kernel_chunk`)."""
        E, phi, ok = np.empty(el.n), np.empty(el.n), np.empty(el.n, dtype=bool)
        for part, chunk in el.chunks(kernel_chunk(el.n)):
            V = _measure.signed_tet_volume_T(chunk.scratch_XT())
            V *= chunk.data["sign"]
            phi[part], ok[part] = self._phi(chunk, V)
            E[part] = self._energy(chunk, V, phi[part], ok[part])
        self._warn(el, phi, ok)
        return E

    def element_gradients(self, el):
        if self._signed and el.grade == 3:
            return self._tet_gradients(el)
        V, dV = self._state(el, need_gradient=True)
        phi, ok = self._phi(el, V)
        self._warn(el, phi, ok)
        E, P = self._energy(el, V, phi, ok, with_pressure=True)
        return E, dV * P[:, None, None]

    def _tet_gradients(self, el):
        """The 3D fast path on coordinate-major coordinates (unit-stride arithmetic); a large
        batch chunk by chunk into whole-batch outputs (the one scatter reads them)."""
        n = el.n
        E, G = np.empty(n), np.empty((3, 4, n))
        phi, ok = np.empty(n), np.empty(n, dtype=bool)
        for part, chunk in el.chunks(kernel_chunk(el.n)):
            Gp = G[:, :, part]
            Vs, _ = _measure.signed_tet_volume_gradient_T(chunk.scratch_XT(), out=(np.empty(chunk.n), Gp))
            sign = chunk.data["sign"]
            V = Vs * sign
            phi[part], ok[part] = self._phi(chunk, V)
            E[part], P = self._energy(chunk, V, phi[part], ok[part], with_pressure=True)
            P *= sign  # dV/dx = sign * d(signed V)/dx
            Gp *= P
        self._warn(el, phi, ok)
        return E, G.transpose(2, 1, 0)

    def element_packed_hessians(self, el):
        if not (self._signed and el.grade == 3):
            return None
        # dP/dV dV dV^T + P d2V, with d2V = sign d2(6 V_signed) / 6 linear in the edges;
        # chunk by chunk, each chunk's geometry in the cache while its entries are written
        packed = PackedHessians.empty(el.n, 4, 3)
        phi, ok = np.empty(el.n), np.empty(el.n, dtype=bool)
        for part, chunk in el.chunks(kernel_chunk(el.n, packed.chunk)):
            XT = chunk.scratch_XT()
            Vs, G = _measure.signed_tet_volume_gradient_T(XT)
            sign = chunk.data["sign"]
            V = Vs * sign
            G *= sign
            phi[part], ok[part] = self._phi(chunk, V)
            P, dPdV = self._pressure_and_slope(chunk, V, phi[part], ok[part])
            section = packed.section(part)
            section.add_outer(G.transpose(1, 0, 2), dPdV)
            edges = _measure.tet_edges_T(XT)
            edges *= P * sign / 6.0
            section.add_linear(_measure.TET_VOLUME_HESSIAN_BASIS_T, edges)
        packed.mark_written()
        self._warn(el, phi, ok)
        return packed

    def element_hessians(self, el):
        packed = self.element_packed_hessians(el)
        if packed is not None:
            return packed.full()
        V, dV = self._state(el, need_gradient=True)
        P, dPdV = self._pressure_and_slope(el, V)
        n, kp1, dim = dV.shape
        flat = dV.reshape(n, kp1 * dim)
        # dP/dV dV dV^T, written straight into the output
        H = np.multiply(flat[:, :, None], (dPdV[:, None] * flat)[:, None, :]).reshape(n, kp1, dim, kp1, dim)
        # measure_hessian uses the current orientation, equal to the reference's where ok
        H += _measure.measure_hessian(el.X) * P[:, None, None, None, None]
        return H

    def _pressure_and_slope(self, el, V, phi=None, ok=None):
        """``P = dE/dV`` and ``dP/dV`` per element (NaN outside the domain); warns of elements
        outside it unless the caller passes their ``phi`` and ``ok`` (and warns itself)."""
        if phi is None:
            phi, ok = self._phi(el, V)
            self._warn(el, phi, ok)
        phi0, d, f = self._parameters(el)
        P = np.where(ok, self._pressure(el, phi), np.nan)
        with np.errstate(divide="ignore", invalid="ignore"):
            dPdV = -(phi / V) * pressure_slope(phi, self.a, self.b, self.c, d, self.phiref, phi0, f, self.salt)
        return P, np.where(ok, dPdV, np.nan)

    def element_field_gradients(self, el):
        V, _ = self._state(el, need_gradient=False)
        phi, ok = self._phi(el, V)
        phi0, d, f = self._parameters(el)
        V0 = el.data["V0"]
        out = []
        with np.errstate(divide="ignore", invalid="ignore"):
            L = donnan_log(phi, f, self.salt) if is_ionic(f) else 0.0
            if isinstance(self.phi0, Field):
                # dE/dphi0 = (dE/dphi at fixed V) * V0 / V, with
                # dE/dphi = V (a (ln phi + 1) - b (ln(1-phi) + 1) + c (1 - 2 phi) + f L) + d V0 g'(phi)
                dfdphi = self.a * (np.log(phi) + 1.0) - self.b * (np.log1p(-phi) + 1.0) + self.c * (1.0 - 2.0 * phi)
                dfdphi = dfdphi + f * L
                dg = -1.0 / (3.0 * phi) + (2.0 / 3.0) * np.cbrt(self.phiref ** 2) / np.cbrt(phi ** 5)
                grad = (V * dfdphi + d * V0 * dg) * V0 / V
                out.append(np.where(ok, grad, np.nan))
            if isinstance(self.d, Field):
                ratio = self.phiref / phi
                out.append(np.where(ok, (np.log(ratio) / 3.0 - np.cbrt(ratio * ratio) + 1.0) * V0, np.nan))
            if isinstance(self.charge_fraction, Field):
                out.append(np.where(ok, phi0 * V0 * L, np.nan))  # dE/df = n L
        return tuple(out)

    # -- per-element physics ------------------------------------------------------------------
    def element_phi(self, mesh: Mesh, selection: Selection | None = None) -> NDArray[np.float64]:
        """Polymer fraction ``phi = phi0 V0 / V`` of every element (NaN outside the selection;
        ``inf``/negative where an element is degenerate or inverted)."""
        el = self.elements(mesh, selection)
        V, _ = self._state(el, need_gradient=False)
        out = np.full(mesh.count(el.grade), np.nan)
        out[el.ids] = self._phi(el, V)[0]
        return out

    def element_pressure(self, mesh: Mesh, selection: Selection | None = None) -> NDArray[np.float64]:
        """``P = dE/dV`` of every element (NaN outside the selection or the domain).

        ``P < 0``: the element pushes outwards.  The force of the gel on vertex ``i`` is
        ``-sum_e P_e dV_e/dx_i``; at a contact this is the reaction of the obstacle."""
        el = self.elements(mesh, selection)
        V, _ = self._state(el, need_gradient=False)
        phi, ok = self._phi(el, V)
        out = np.full(mesh.count(el.grade), np.nan)
        out[el.ids] = np.where(ok, self._pressure(el, phi), np.nan)
        return out

    def osmotic_pressure(self, mesh: Mesh, selection: Selection | None = None) -> NDArray[np.float64]:
        """Osmotic pressure ``Pi = -P`` of every element (the paper's Appendix, with elasticity)."""
        return -self.element_pressure(mesh, selection)

    def free_swelling_phi(self) -> float:
        """Equilibrium polymer fraction of this gel swelling freely (scalar phi0 and d only)."""
        if self.fields:
            raise FunctionalError("free_swelling_phi needs a homogeneous gel: phi0, d or charge_fraction is a Field "
                                  "here")
        # a homogeneous gel: phi0, d and charge_fraction are numbers here, not Fields
        return free_swelling_phi(self.a, self.b, self.c, self.d, self.phiref, self.phi0, self.charge_fraction,  # type: ignore[arg-type]
                                 self.salt)

    def free_swelling_ratio(self) -> float:
        """``V_f / V_i`` of this gel swelling freely (scalar phi0 and d only)."""
        return self.phi0 / self.free_swelling_phi()  # type: ignore[return-value]  # a number here

    equilibrium_phi = staticmethod(equilibrium_phi)
    phi0_for_swelling_ratio = staticmethod(phi0_for_swelling_ratio)
    swelling_ratio = staticmethod(swelling_ratio)

    def __repr__(self) -> str:
        def show(v):
            return "Field" if isinstance(v, Field) else repr(v)

        ionic = (f", charge_fraction={show(self.charge_fraction)}, salt={self.salt!r}"
                 if isinstance(self.charge_fraction, Field) or self.charge_fraction else "")
        return (f"Hydrogel(a={self.a!r}, b={self.b!r}, c={self.c!r}, d={show(self.d)}, phiref={self.phiref!r}, "
                f"phi0={show(self.phi0)}, grade={self.grade}{ionic})")
