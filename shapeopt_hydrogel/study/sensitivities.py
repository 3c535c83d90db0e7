"""How the swelling suppression ``c`` of a solved run moves with the model's parameters: the
derivatives of ``c`` with respect to the gel's ``chi``, elastic strength and swelling ratio,
the beads' radius and every bead's centre, from one adjoint solve per equilibrium
(:mod:`shapeopt.optimize.adjoint`).

``c = 100 (dV_free - dV_conf) / dV_free`` with ``dV = V - V_i`` depends on the two solved
volumes, so

    dc/dp = 100 (V_free' (V_conf - V_i) - V_conf' (V_free - V_i)) / (V_free - V_i)^2

with ``V_conf'`` the derivative of the confined volume along its equilibrium (contacts held
as they are) and ``V_free'`` the free one's.  Each volume's adjoint is one sparse solve of the
equilibrium's KKT matrix; each parameter then costs two gradient evaluations at the solved
state (the gel's parameters: the functional rebuilt at ``p +- h``) or none (the bead centres,
whose derivatives come from the contact rows' exact Jacobian and curvature with the centres
as unknowns held fixed).  No equilibrium is solved again.

The derivatives are those of the discrete answer on this mesh, at this active set: the rate
at which ``c`` changes for a small change of a parameter, as finite differences of re-solved
runs find it (the tests check that).  A contact about to release (the smallest multiplier
near zero, ``weakest_multiplier``) makes the derivative one-sided.
"""

import time
from dataclasses import dataclass, replace

import numpy as np

__all__ = ["GEL_PARAMETERS", "RELATIVE_STEP", "Sensitivities", "sensitivities", "sensitivity_rows", "unsupported_reason",
           "gel_builder"]

#: the gel's parameters whose derivatives are reported (names of ConfinementParameters)
GEL_PARAMETERS = ("chi", "elastic", "swelling_ratio")
#: half-width of the central difference of the gradient, relative to the parameter
RELATIVE_STEP = 1e-5


@dataclass
class Sensitivities:
    """``dc/dp`` of one run, in points of ``c`` per unit of each parameter.

    Attributes
    ----------
    values : dict
        ``{name: dc/dp}`` for the gel's parameters (``GEL_PARAMETERS``), ``bead_radius`` and,
        for tethered beads, ``bead_stiffness``.
    bead_centers : (N_b, 3) array
        ``dc/dc_b``: the gradient of ``c`` with respect to each bead's centre (for tethered
        beads: where each is placed, its tether's anchor).
    parameters : dict
        The parameters' values, so ``p dc/dp`` (:meth:`relative`) says which matters most.
    adjoint_residual : float
        The larger relative residual of the two adjoint solves.
    weakest_multiplier : float
        The confined state's smallest contact multiplier over its largest.
    seconds : float
    """

    values: dict
    bead_centers: np.ndarray
    parameters: dict
    adjoint_residual: float
    weakest_multiplier: float
    seconds: float
    coarse_values: dict | None = None

    def with_partner(self, coarse):
        """Take the partner mesh's :class:`Sensitivities` (the run's error-estimate pair,
        :mod:`~.mesh_error`): each ``dc/dp`` then carries the pair's error bar."""
        self.coarse_values = dict(coarse.values)
        return self

    def errors(self):
        """``{name: error}`` of each ``dc/dp`` from the pair, at the order assumed for ``c``
        (:data:`~.mesh_error.MESH_ERROR_ORDER`; not measured for derivatives); None without
        a partner."""
        from .mesh_error import pair_estimate

        if self.coarse_values is None:
            return None
        return {name: pair_estimate(value, self.coarse_values[name])[0] for name, value in self.values.items()
                if name in self.coarse_values}

    def relative(self):
        """``p dc/dp`` per parameter: the points of ``c`` a 100 % change would give at this
        rate (a 1 % change gives a hundredth of it)."""
        return {name: float(value * self.parameters[name]) for name, value in self.values.items()}

    def radial(self):
        """Each bead's ``dc/dc_b`` along its outward direction from the gel's centre (points of
        c per unit outward move: negative, a bead pushed inwards raises c)."""
        C = np.asarray(self.parameters["bead_centers"], dtype=float)
        n = C / np.linalg.norm(C, axis=1, keepdims=True)
        return np.sum(self.bead_centers * n, axis=1)

    def as_dict(self):
        """JSON-ready: ``dc_dp``, ``p_dc_dp``, the parameters' values and the pair's error bars
        (``dc_dp_error``, ``dc_dp_coarse``; None without a partner) per parameter, the bead
        centres' gradients and their radial parts, and the solves' quality."""
        return {"method": "adjoint", "dc_dp": dict(self.values), "p_dc_dp": self.relative(),
                "parameters": {name: float(self.parameters[name]) for name in self.values},
                "dc_dp_error": self.errors(), "dc_dp_coarse": self.coarse_values,
                "bead_centers": self.bead_centers.tolist(), "bead_centers_radial": self.radial().tolist(),
                "adjoint_residual": self.adjoint_residual, "weakest_multiplier": self.weakest_multiplier,
                "seconds": self.seconds}


def sensitivity_rows(data):
    """The run table's rows for a record's ``sensitivities`` (:meth:`Sensitivities.as_dict`,
    or ``{"reason": ...}``; None: no rows): each parameter's ``dc/dp`` with ``p dc/dp``, and
    the bead whose inward push raises c most."""
    if not data:
        return []
    if "reason" in data:
        return [("sensitivities", f"none: {data['reason']}")]
    errors, p = data.get("dc_dp_error") or {}, data["parameters"]

    def entry(name, value):
        bar = "" if name not in errors else f" +- {abs(errors[name] * p[name]):.2g}"
        return f"{name} {value:+.3g}{bar}"

    names = ", ".join(entry(name, value) for name, value in data["p_dc_dp"].items())
    rows = [("p dc/dp", f"{names}  (points of c per 100 % change of p)")]
    radial = np.asarray(data["bead_centers_radial"], dtype=float)
    if radial.size:
        b = int(np.argmin(radial))
        rows.append(("most sensitive bead", f"bead {b}: dc/d(outward move) = {radial[b]:+.3g} points per unit length"))
    return rows


def unsupported_reason(case):
    """Why ``case``'s run gets no sensitivities (None: it gets them)."""
    if case.gel_at is None:
        return "the gel is not given by a uniform swelling ratio and elastic strength (phi_initial or regions)"
    if not case.obstacles or case.bead_centers is None:
        return "the run has no beads"
    if case.self_contact:
        return "self-contact's barrier has no sensitivities"
    if len(case.obstacles) != 1 or not callable(getattr(case.obstacles[0], "placed", None)):
        return "sensitivities are computed for one obstacle of beads"
    return None


def _volume_adjoint(problem, mesh, parameters=()):
    import shapeopt as so
    from shapeopt.optimize.adjoint import adjoint

    return adjoint(problem, mesh, so.Volume(), parameters=parameters)


class _Beads:
    """The case's beads as the sensitivities rebuild them: fixed beads whose centres are a
    parameter block of unknowns, or tethered beads whose solved centres are unknowns of the
    state and whose anchors and stiffness are the parameters."""

    def __init__(self, beads):
        import shapeopt as so

        from ..movable_beads import TetheredBeads

        self.tethered = isinstance(beads, TetheredBeads)
        self.radius = float(beads.radius)
        if self.tethered:
            self.placed, self.stiffness = np.array(beads.anchors, dtype=float), float(beads.stiffness)
            self.unknowns = so.Unknowns(np.array(beads.centers, dtype=float), name="bead centres")
        else:
            self.placed, self.stiffness = np.array(beads.centers, dtype=float), None
            self.unknowns = so.Unknowns(self.placed.copy(), name="bead centres (parameters)")

    def obstacle(self, radius=None, stiffness=None):
        from ..movable_beads import TetheredBeads
        from ..obstacles import Beads

        radius = self.radius if radius is None else radius
        if self.tethered:
            return TetheredBeads(self.placed, radius, self.stiffness if stiffness is None else stiffness)
        return Beads(self.placed, radius)

    @property
    def parameters(self):
        """The parameter blocks of the adjoint (the fixed centres; none for tethered beads)."""
        return () if self.tethered else (self.unknowns,)

    def center_rates(self, adjoint):
        """``dV/d placed centre`` ``(N_b, 3)``: the fixed centres' block derivative, or the
        anchors' (a tether ``K/2 |u - a|^2`` couples an anchor to its bead by ``-K``)."""
        if not self.tethered:
            return adjoint.block_derivative(self.unknowns)
        return self.stiffness * adjoint.w[adjoint.layout.slice(self.unknowns)].reshape(self.placed.shape)


def sensitivities(case, free, confined, V_i, V_free, V_conf):
    """The :class:`Sensitivities` of ``c`` for ``case``'s solved ``free`` and ``confined``
    meshes (``unsupported_reason(case)`` must be None)."""
    from .solver import confined_problem

    started = time.perf_counter()
    beads = _Beads(case.obstacles[0])
    # one mesh per state: every problem rebuilt at p +- h is evaluated at the solved point
    confined_mesh, free_mesh = confined.copy(), free.copy()

    def confined_at(gel, energies, obstacle):
        return confined_problem(confined_mesh, case.reference, gel, [obstacle], extra_energies=energies,
                                hold_rotation=case.hold_rotation, contact=case.contact,
                                moving={id(obstacle): beads.unknowns})

    def free_at(gel, energies):
        return confined_problem(free_mesh, case.reference, gel, (), extra_energies=energies)

    conf = _volume_adjoint(confined_at(case.gel, case.energies, beads.obstacle()), confined_mesh,
                           parameters=beads.parameters)
    free_adjoint = _volume_adjoint(free_at(case.gel, case.energies), free_mesh)
    dV_free, dV_conf = V_free - V_i, V_conf - V_i

    def dc(free_rate, conf_rate):
        return 100.0 * (free_rate * dV_conf - conf_rate * dV_free) / dV_free ** 2

    values, parameters = {}, dict(case.gel_parameters)
    for name in GEL_PARAMETERS:
        p = float(parameters[name])

        def gel_at(t, name=name, p=p):
            return case.gel_at(**{name: p + t})

        h = RELATIVE_STEP * max(abs(p), 1e-3)
        # (the gel's parameters do not enter the contacts: their rows are not evaluated again)
        conf_rate = conf.derivative(lambda t: confined_at(*gel_at(t), beads.obstacle()), h, rows=False)
        free_rate = free_adjoint.derivative(lambda t: free_at(*gel_at(t)), h, rows=False)
        values[name] = float(dc(free_rate, conf_rate))
    bead_parameters = {"bead_radius": beads.radius}
    if beads.tethered:
        bead_parameters["bead_stiffness"] = beads.stiffness
    for name, p in bead_parameters.items():
        def obstacle_at(t, name=name, p=p):
            return beads.obstacle(**{name.removeprefix("bead_"): p + t})

        rate = conf.derivative(lambda t: confined_at(case.gel, case.energies, obstacle_at(t)), RELATIVE_STEP * p)
        values[name] = float(dc(0.0, rate))
    parameters.update(bead_parameters, bead_centers=beads.placed.tolist())
    return Sensitivities(values=values, bead_centers=dc(0.0, beads.center_rates(conf)), parameters=parameters,
                         adjoint_residual=max(conf.residual, free_adjoint.residual),
                         weakest_multiplier=conf.weakest_multiplier, seconds=time.perf_counter() - started)


def gel_builder(reference, params):
    """``gel_at(**changes) -> (gel, energies)``: the gel of ``params`` with ``changes`` on
    ``reference`` (what :attr:`~.pipeline.Case.gel_at` holds for the parameters' runs)."""
    from .model import gel_functional, network_energies

    def gel_at(**changes):
        changed = replace(params, **changes)
        gel = gel_functional(reference, changed)
        return gel, network_energies(gel, changed)

    return gel_at
