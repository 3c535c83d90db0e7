"""The discretization error of ``c``: every confined run's answer with its error bar.

A run's ``c`` is computed on one mesh; the continuum answer differs from it by the
discretization error, which no residual shows (the solver's force test says how well the
mesh's problem was solved, not how well the mesh represents the gel).  The run therefore
also solves its case on a *partner* mesh, coarser by a factor two in every edge length, and
estimates the error of its own ``c`` from the difference, as one step of Richardson
extrapolation with a known order ``p``:

    c_error = |c_h - c_2h| / (2^p - 1),      c_extrapolated = c_h + (c_h - c_2h) / (2^p - 1).

The partner is the mesh the run's mesh refines when it is a refinement (``refinements >= 1``:
a *nested* pair, whose elements tile each other, so the difference follows the one sequence
the family converges along), and otherwise the ball generated at twice the run's edge
lengths (interior, surface and contact patches): a *coarser-mesh* pair, whose two meshes are
not nested, so the difference also carries the meshes' scatter.

The order :data:`MESH_ERROR_ORDER` is measured, not assumed from theory: on nested families
of the 20-bead case and of a 6-bead case held on their whole surface, ``c`` falls
monotonically with observed orders 1.07 and 1.61 (``ball(h = 0.4, surface_h = 0.24)``) and
1.20 (the default mesh refined twice); the P1 error of the deformation at the contact line,
which dominates, converges at about 1.3.  With ``p = 1.3`` the estimate's effectivity
(estimate over true error) is ``(2^p_true - 1) / (2^1.3 - 1)``: 0.75 at the lowest measured
order, 1.4 at the highest, inside the 0.5-2 a trustworthy estimator must keep; measured on
the default case against its family's limit, 0.69 / 0.80 / 0.89 for the draft, default and
publication presets (docs/speed-accuracy.md, "The error bar on every answer").  The partner
costs about an eighth of the run's elements and a fifth of its time
(``error_estimate="none"`` leaves it out: no error bar).
"""

import math
import time
import warnings
from dataclasses import dataclass, replace

from shapeopt.errors import ShapeOptWarning

__all__ = ["MESH_ERROR_ORDER", "MeshError", "pair_estimate", "coarser_mesh", "coarser_parameters", "estimate",
           "no_estimate"]

#: The order in h of the discretization error of c that the pair estimate assumes (measured:
#: 1.07, 1.20 and 1.61 on nested 20- and 6-bead families; see the module docstring).
MESH_ERROR_ORDER = 1.3

#: the ratio of edge lengths between a run's mesh and its partner
_RATIO = 2.0


@dataclass(frozen=True)
class MeshError:
    """The estimated discretization error of a run's ``c``.

    Attributes
    ----------
    c : float
        The run's ``c`` (percent).
    error : float or None
        The estimated error of ``c`` in points of ``c`` (None: no estimate; ``reason`` says why).
    extrapolated : float or None
        ``c`` with the estimated error removed (the partner's side of the difference tells the sign).
    c_coarse : float or None
        ``c`` on the partner mesh.
    method : str
        ``"nested pair"``, ``"coarser-mesh pair"`` (see the module docstring) or ``"none"``.
    order : float
        The order in h the estimate assumes (:data:`MESH_ERROR_ORDER`).
    coarse_tetrahedra : int or None
        Elements of the partner mesh.
    coarse_edge_length : float or None
        Its nominal edge length.
    coarse_converged : bool or None
        Whether the partner's solves converged.
    seconds : float
        Wall time of the partner run.
    reason : str or None
        Why there is no estimate.
    """

    c: float
    error: float | None
    extrapolated: float | None
    c_coarse: float | None
    method: str
    order: float = MESH_ERROR_ORDER
    coarse_tetrahedra: int | None = None
    coarse_edge_length: float | None = None
    coarse_converged: bool | None = None
    seconds: float = 0.0
    reason: str | None = None

    def as_dict(self):
        """JSON-ready (``summary.json``'s ``mesh_error``, a sweep record's)."""
        return {"c_error": self.error, "c_extrapolated": self.extrapolated, "c_coarse": self.c_coarse,
                "method": self.method, "order": self.order, "coarse_tetrahedra": self.coarse_tetrahedra,
                "coarse_edge_length": self.coarse_edge_length, "coarse_converged": self.coarse_converged,
                "seconds": self.seconds, "reason": self.reason}

    @classmethod
    def from_dict(cls, c, data):
        """The estimate :meth:`as_dict` wrote, for a run whose ``c`` is ``c``."""
        return cls(c=c, error=data.get("c_error"), extrapolated=data.get("c_extrapolated"),
                   c_coarse=data.get("c_coarse"), method=data.get("method", "none"),
                   order=data.get("order", MESH_ERROR_ORDER), coarse_tetrahedra=data.get("coarse_tetrahedra"),
                   coarse_edge_length=data.get("coarse_edge_length"), coarse_converged=data.get("coarse_converged"),
                   seconds=data.get("seconds", 0.0), reason=data.get("reason"))

    def text(self):
        """``"78.66 % +- 2.71 (mesh error, coarser-mesh pair, order 1.3)"``, or why there is none."""
        if self.error is None:
            return f"{self.c:.2f} % (no mesh error estimate: {self.reason})"
        return f"{self.c:.2f} % +- {self.error:.2f} (mesh error, {self.method}, order {self.order:g})"

    def short(self):
        """``"c = 78.66 +- 2.71 %"`` for a figure's caption (``"c = 78.66 %"`` without an estimate)."""
        if self.error is None:
            return f"c = {self.c:.2f} %"
        return f"c = {self.c:.2f} $\\pm$ {self.error:.2f} %"


def pair_estimate(c, c_coarse, order=MESH_ERROR_ORDER, ratio=_RATIO):
    """``(error, extrapolated)`` of ``c`` computed at ``h`` from ``c_coarse`` at ``ratio h``,
    for an error that shrinks like ``h^order``.

    Examples
    --------
    >>> error, limit = pair_estimate(1.25, 2.0, order=1.0)   # 1 + h / 4 at h = 1 and 2
    >>> round(error, 12), round(limit, 12)
    (0.75, 0.5)
    """
    step = (float(c) - float(c_coarse)) / (ratio ** order - 1.0)
    return abs(step), float(c) + step


def coarser_mesh(mesh_size, refinements, surface_mesh_size, contact_mesh_size=None):
    """The partner of a generated ball's mesh and the pair's method: ``(sizes, method)``,
    ``sizes`` the ``mesh_size``, ``refinements``, ``surface_mesh_size`` and
    ``contact_mesh_size`` to generate it with.  A refined mesh's partner is the mesh it
    refines (``"nested pair"``); otherwise it is the ball generated at twice every edge
    length (``"coarser-mesh pair"``).  ``surface_mesh_size`` is the one the mesh was
    generated with (the study's rule resolved).

    Examples
    --------
    >>> coarser_mesh(0.2, 0, 0.18)
    ({'mesh_size': 0.4, 'refinements': 0, 'surface_mesh_size': 0.36, 'contact_mesh_size': None}, 'coarser-mesh pair')
    >>> coarser_mesh(0.2, 1, 0.18)[1]
    'nested pair'
    """
    if refinements >= 1:
        return dict(mesh_size=mesh_size, refinements=refinements - 1, surface_mesh_size=surface_mesh_size,
                    contact_mesh_size=contact_mesh_size), "nested pair"
    return dict(mesh_size=_RATIO * mesh_size, refinements=0, surface_mesh_size=_RATIO * surface_mesh_size,
                contact_mesh_size=None if contact_mesh_size is None else _RATIO * contact_mesh_size), \
        "coarser-mesh pair"


def coarser_parameters(params):
    """The partner of ``params`` (a :class:`~.parameters.ConfinementParameters`) and the
    pair's method (:func:`coarser_mesh`).  Everything but the mesh is the same case, restarts
    included; the partner estimates nothing itself."""
    from .model import surface_mesh_size

    if params.refinements >= 1:  # the same generated ball, refined once less
        return replace(params, refinements=params.refinements - 1, error_estimate="none"), "nested pair"
    sizes, method = coarser_mesh(params.mesh_size, params.refinements, surface_mesh_size(params),
                                 params.contact_mesh_size)
    return replace(params, **sizes, error_estimate="none"), method


def no_estimate(c, reason):
    """A :class:`MeshError` without an estimate, saying why."""
    return MeshError(c=c, error=None, extrapolated=None, c_coarse=None, method="none", reason=reason)


def estimate(c, run_partner, method, edge_length):
    """The :class:`MeshError` of a run whose ``c`` is ``c``: ``run_partner()`` solves the
    case on the partner mesh and returns ``(c_coarse, tetrahedra, converged)``.  A partner
    that cannot be solved leaves the run without an error bar, with a warning that says so
    and what to do; it never fails the run."""
    started = time.perf_counter()
    try:
        c_coarse, tetrahedra, converged = run_partner()
    except Exception as err:  # noqa: BLE001 - any failure of the partner only costs the estimate
        reason = f"the case on the mesh twice as coarse failed ({type(err).__name__}: {err})"
        warnings.warn(f"{reason}: c has no error bar; refine the mesh (a smaller mesh_size) so its partner can "
                      "be solved, or run 'hydrogel converge' for the mesh error", ShapeOptWarning, stacklevel=3)
        return replace(no_estimate(c, reason), seconds=time.perf_counter() - started)
    if c_coarse is None or not math.isfinite(c_coarse):
        return replace(no_estimate(c, "the partner mesh has no c"), seconds=time.perf_counter() - started)
    error, extrapolated = pair_estimate(c, c_coarse)
    if not converged:
        warnings.warn("the case on the mesh twice as coarse did not converge, so the error bar of c is rough: "
                      "raise max_iterations (--max-iterations), which both solves share", ShapeOptWarning,
                      stacklevel=3)
    return MeshError(c=c, error=error, extrapolated=extrapolated, c_coarse=c_coarse, method=method,
                     coarse_tetrahedra=tetrahedra, coarse_edge_length=edge_length, coarse_converged=bool(converged),
                     seconds=time.perf_counter() - started)
