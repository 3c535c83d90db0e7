"""The parameters of one confined-bead run, and the one place their defaults live.

The Flory–Rehner defaults are the paper's (``shapeopt_hydrogel.thermodynamics.PAPER_PARAMETERS``);
the rest are its Fig. 3 case and the study's solver settings.  The command line
(``hydrogel``) and scene files take their defaults from here (:meth:`ConfinementParameters.defaults`).

The module imports neither numpy nor the solvers (the names of the optimizer methods are
listed here, :data:`METHOD_NAMES`), so that ``hydrogel --help`` and a bad option's error
cost no more than Python's start.
"""

import math
import sys
from dataclasses import MISSING, dataclass, fields, replace

from shapeopt.errors import ParameterError

__all__ = ["PAPER_FLORY_REHNER", "METHOD_NAMES", "DEFAULT_MESH_SIZE", "FACES_PER_BEAD_RADIUS", "bead_surface_bound", "DEFAULT_BEAD_COUNTS", "NETWORKS", "PROTOCOLS",
           "QualityPreset", "QUALITY_PRESETS", "ConfinementParameters", "method_names", "check_method"]

#: The paper's Flory–Rehner parameters, ``shapeopt_hydrogel.thermodynamics.PAPER_PARAMETERS``
#: written out (that module loads numpy; the two are tested equal).
PAPER_FLORY_REHNER = {"chi": 0.499, "phi_ref": 0.0359465, "elastic": 1.0}

#: The optimizer methods shapeopt registers itself, in the order of
#: ``shapeopt.optimize.METHODS`` (tested equal to it): the command line lists and checks them
#: without loading the optimizers.
METHOD_NAMES = ("relax", "linesearch", "conjugate_gradient", "lbfgs", "newton")

#: The default edge length of the generated ball, for the study and for scene files (chosen
#: so ``hydrogel confine`` with its defaults finishes in well under a minute; see
#: docs/study.md for the measurements).
DEFAULT_MESH_SIZE = 0.2

#: Swollen boundary edges per bead radius the generated ball is given by default, so that
#: its faces resolve the contacts (a bead smaller than the faces slips between vertices):
#: the surface edge length is at most ``R_b / (FACES_PER_BEAD_RADIUS * r_sw^(1/3))``.
FACES_PER_BEAD_RADIUS = 2.0


def bead_surface_bound(params):
    """The largest surface edge length that resolves ``params``' beads:
    ``R_b / (FACES_PER_BEAD_RADIUS * r_sw^(1/3))`` (None without beads)."""
    if not params.beads:
        return None
    return params.bead_radius / (FACES_PER_BEAD_RADIUS * params.swelling_ratio ** (1.0 / 3.0))

# measured on the default case (20 beads, R_b 0.7, r_sw 3, the whole surface held) on a
# 2-core machine by benchmarks/bench_mesh_error.py, each with its error bar (the partner's
# solve included in the time; docs/speed-accuracy.md)
DRAFT_SUMMARY = "1,390 tetrahedra, ~10 s, c 80.61 +- 4.40 %"
DEFAULT_SUMMARY = "4,833 tetrahedra, ~16 s, c 78.66 +- 3.49 %"
PUBLICATION_SUMMARY = "the default mesh refined once: 38,664 tetrahedra, ~2 min, 1.0 GB, c 76.18 +- 1.70 %"


@dataclass(frozen=True)
class QualityPreset:
    """A mesh resolution a user picks by name (``--quality``), placed on the measured
    speed-accuracy front (``benchmarks/bench_speed_accuracy.py``, docs/speed-accuracy.md).

    Attributes
    ----------
    name : str
    mesh_size : float
        Edge length of the generated ball.
    refinements : int
        Uniform refinements of it (nested meshes).
    summary : str
        What it costs and how close it comes, measured on the default case.
    surface_cap : float, optional
        The surface edge length is at most this times the gel radius (and the beads' rule:
        two swollen edges per bead radius).  None: the study's rule
        (:func:`~.model.surface_mesh_size`, at most ``0.18 R``).
    """

    name: str
    mesh_size: float
    refinements: int
    summary: str
    surface_cap: float | None = None

    def surface_mesh_size(self, params):
        """The surface edge length this preset gives ``params`` (None: the study's rule)."""
        if self.surface_cap is None:
            return None
        h = min(self.mesh_size, self.surface_cap * params.gel_radius)
        bound = bead_surface_bound(params)
        return h if bound is None else min(h, bound)


#: ``--quality`` presets, coarse to fine (the measurements behind each summary: docs/speed-accuracy.md)
QUALITY_PRESETS = {
    "draft": QualityPreset("draft", 0.4, 0, DRAFT_SUMMARY, surface_cap=0.24),
    "default": QualityPreset("default", DEFAULT_MESH_SIZE, 0, DEFAULT_SUMMARY),
    "publication": QualityPreset("publication", DEFAULT_MESH_SIZE, 1, PUBLICATION_SUMMARY),
}

#: The bead counts of the default sweep (the paper's Fig. 3G).
DEFAULT_BEAD_COUNTS = tuple(range(5, 41, 5))

#: The network elasticities a gel can have (see :class:`ConfinementParameters`).
NETWORKS = ("neo-hookean", "isotropic")

#: How a run is solved: ``"equilibrium"`` (Newton to the force test, the default) or
#: ``"paper"`` (the paper's fixed-step protocol: the volume-only energy relaxed by a fixed
#: number of steps, which is not an equilibrium).
PROTOCOLS = ("equilibrium", "paper")
#: how the beads hold the gel: at its boundary vertices, or on its whole boundary surface
CONTACTS = ("vertices", "surface")
#: how the beads hold the gel unless told: its whole surface (no part of it inside a bead);
#: the paper's protocol holds its boundary vertices, as the paper did
DEFAULT_CONTACT, PAPER_CONTACT = "surface", "vertices"
#: how the confined solve of a large swelling ratio starts (:mod:`~.continuation`)
CONTINUATIONS = ("auto", "off")
#: how a run estimates the discretization error of its c (:mod:`~.mesh_error`): ``"pair"``
#: (the case solved again on a mesh twice as coarse) or ``"none"`` (no error bar)
ERROR_ESTIMATES = ("pair", "none")


def method_names():
    """The optimizer methods a stage can run: the names registered in
    ``shapeopt.optimize.METHODS``.  Until the optimizers are loaded nothing can have
    registered another method, so that is :data:`METHOD_NAMES`, without loading them."""
    registry = sys.modules.get("shapeopt.optimize.methods")
    return METHOD_NAMES if registry is None else tuple(registry.METHODS)


def _scalar_types(*builtin):
    """``builtin`` and numpy's scalar types of that kind, when numpy is loaded (a value cannot
    be a numpy scalar otherwise): validation without importing numpy."""
    np = sys.modules.get("numpy")
    if np is None:
        return builtin
    extra = {int: (np.integer,), float: (np.floating,), bool: (np.bool_,)}
    return builtin + tuple(t for b in builtin for t in extra[b])


def check_method(method):
    """``None`` if ``method`` names a registered optimizer method, or several joined by ``+``
    (run in turn, e.g. ``lbfgs+newton``); otherwise the sentence saying what it must be."""
    names = method_names()
    if isinstance(method, str) and all(m in names for m in method.split("+")):
        return None
    return f"must be one of {', '.join(names)} (or several joined by '+'), got {method!r}"


@dataclass
class ConfinementParameters:
    """Every parameter of one confined-bead run (the defaults are the paper's Fig. 3 case).

    Attributes
    ----------
    beads : int
        Number of beads ``N_b`` (0: no confinement).
    bead_radius : float
        ``R_b`` in units of the initial gel radius.
    swelling_ratio : float
        ``r_sw = V_free / V_i`` of the unconfined gel; sets ``phi0``.
    chi, phi_ref, elastic : float
        Flory–Rehner parameters (default: the paper's, :data:`PAPER_FLORY_REHNER`).
    charge_fraction, salt : float
        An ionic gel: fixed charges per monomer ``f`` in [0, 1) and the bath's salt
        concentration per lattice site (the ideal Donnan term of
        :class:`~shapeopt_hydrogel.Hydrogel`); ``swelling_ratio`` is then the ionic gel's free
        swelling ratio.  Default 0, 0: a neutral gel, as in the paper.
    bead_stiffness : float, optional
        Tether the beads to their places with ``K/2 |c - c0|^2`` (a finite confinement:
        :class:`~shapeopt_hydrogel.movable_beads.TetheredBeads`), ``K`` > 0 in the gel's units.
        None (default): fixed beads, the paper's infinitely stiff confinement.
    gel_radius : float
        Radius ``R`` of the initial (reference) ball.
    mesh_size : float
        Target edge length ``h`` of the generated ball (:data:`DEFAULT_MESH_SIZE`).
    refinements : int
        Uniform refinements of the generated ball (0: none): each halves every edge (eight
        times the tetrahedra), the new surface vertices projected onto the sphere, so the
        meshes of ``refinements = 0, 1, 2...`` are nested and ``c`` converges along them
        (:mod:`~shapeopt_hydrogel.study.convergence`).  ``mesh_size`` and
        ``surface_mesh_size`` are the coarsest mesh's.
    surface_mesh_size : float, optional
        Edge length on its sphere.  Default: ``so.meshgen.ball``'s ``min(h, 0.18 R)``, and
        with beads at most ``R_b / (2 r_sw^(1/3))``, so the swollen surface has two edges per
        bead radius (:data:`FACES_PER_BEAD_RADIUS`) where the beads press.
    contact_mesh_size : float, optional
        A graded ball (``so.meshgen.ball(..., size=...)``): this edge length on the patches
        of the surface that face the beads (where the gel will touch them), growing by 0.3
        per unit distance to ``surface_mesh_size`` on the rest of the surface and to
        ``mesh_size`` in the interior (:func:`~.model.contact_sizing`).  Must be finer than
        the surface edge.  None (default): the ungraded ball.
    contact_patch_radius : float, optional
        Radius of those patches on the reference sphere.  Default ``R_b / r_sw^(1/3)``, the
        bead's radius in reference lengths (:func:`~.model.contact_patch_radius`).
    method : str
        Optimizer for both equilibria: a method registered in ``shapeopt.optimize.METHODS``
        (``newton``, the default, ``lbfgs``, ``conjugate_gradient``, ``linesearch``,
        ``relax``...); several separated by ``+`` run in turn (e.g. ``lbfgs+newton``).
    max_iterations : int
        Iteration cap of each optimizer call.
    gtol : float
        Convergence: the projected force below ``gtol`` times its scale (the first iterate's
        force and gradient), with the constraints within ``ctol`` (1e-10).
    etol : float
        Also stop when an iteration changes the energy by less than this relative amount
        (0, the default: never; such a stop is not convergence).
    ctol : float
        Constraint residual.
    hold_rotation : bool
        Hold the gel's mean rotation against its reference ball at zero in the confined solve
        (:class:`shapeopt.constraints.MeanRotation`; True, the default).  The continuum
        problem does not see the material relabelled by a rotation (the reference is a ball,
        the energy isotropic, the beads act on the deformed gel), so its answer is a family
        of equal states; a mesh turns that family into a valley whose floor its facets set,
        along which Newton crawls (many times the iterations on fine meshes) and ends at a
        rotation its path chose.  Holding the rotation picks one member of the family: the
        deformed gel the continuum predicts, whose c differs from the free solve's by less
        than c differs between meshes (the measurements: ``docs/speed-accuracy.md``).  False:
        the mesh's own minimum, rotation free.  Not used by the paper's protocol, which runs
        Morpho's problem as it is.
    contact : str
        How the beads hold the gel: ``"surface"`` (the default: its whole boundary surface
        outside every bead, faces and edges too, so no part of the gel is inside a bead:
        :class:`shapeopt.constraints.SurfaceContact`, moving with tethered beads; its flat
        faces stand off a bead by up to their chord error) or ``"vertices"`` (one-sided rows
        on its boundary vertices, whose flat faces dip into a bead by their chord error: the
        paper's model, and the default of ``protocol="paper"``).  The two differ by about the
        chord error in c (``docs/speed-accuracy.md``).  Left ``None`` it is resolved once,
        when the parameters are made: ``dataclasses.replace(p, protocol="paper")`` keeps
        ``p``'s contact (pass ``contact`` too to change it).
    self_contact : bool
        Keep the gel's surface from passing through itself in the confined solve
        (:class:`shapeopt.constraints.SelfContact`, a barrier within a hundredth of an edge
        and every step's collision check), and check the solved state for
        self-intersection.  Off by default: no case measured here brings the surface near
        itself (a gel wrapping a small bead, or folding between beads, could).
    continuation : str
        ``"auto"`` (default): a swelling ratio above 3 is reached by continuation, the
        confined equilibria of gels swelling less solved first, each from the one before
        (:mod:`~.continuation`: from the reference, a far-swelling gel jams against the beads);
        ``"off"``: straight from the reference.  The paper's protocol never continues.
    restarts : int
        Check the confined answer by solving again this many times from it pushed by a
        smooth random displacement of a quarter edge length (:mod:`~.restarts`): the result
        says whether every restart came back to the same equilibrium, and a lower one found
        becomes the answer.  0 (default): no check.  Fixed beads only (not with
        ``bead_stiffness``).
    seed : int
        Seed of the bead placement and of the mesh generator.
    image_resolution : int
        Voxels across the simulated image.
    network : str
        ``"neo-hookean"`` (default): the Flory–Rehner network also resists shear
        (:class:`~shapeopt_hydrogel.shear.NetworkShear`, zero for pure swelling, so free
        swelling is unchanged).  ``"isotropic"``: the paper's energy exactly, which depends
        on element volumes only: besides the rigid motions its Hessian has 5 isochoric zero
        modes and is otherwise held only by volumetric locking, so a confined gel has no
        isolated minimum (see ``docs/paper-protocol.md``).
    network_scale : float
        Prefactor of the network's shear energy, between 0 (the volume-only energy) and 1
        (the neo-Hookean network, the default).
    protocol : str
        ``"equilibrium"`` (default): both states solved to the force test.  ``"paper"``: the
        paper's protocol, labelled as such: the volume-only energy (``network`` is taken as
        ``"isotropic"``) relaxed by ``steps`` fixed steps of ``stepsize`` (Morpho's
        ``relax``), the free state by the same steps; the result is not an equilibrium.
    steps : int
        Fixed steps of the paper's protocol (the paper ran 100,000).
    stepsize : float
        Its step (the paper's 0.1).
    error_estimate : str
        ``"pair"`` (default): the run also solves its case on a mesh twice as coarse (the
        mesh it refines, or the ball generated at twice its edge lengths) and reports the
        estimated discretization error of ``c`` (``c_error``, :mod:`~.mesh_error`), at about
        a fifth of the run's time more.  ``"none"``: no estimate (``c`` without an error bar).
        What a run reports, not what it solves: it does not name sweep records or checkpoints.
    sensitivities : bool
        ``True`` (default): the run also reports the derivatives of ``c`` with respect to
        ``chi``, ``elastic``, ``swelling_ratio``, ``bead_radius`` and every bead's centre, from
        one adjoint solve per equilibrium (:mod:`~.sensitivities`, ``sensitivities`` in
        summary.json).  A reporting parameter, like ``error_estimate``.
    """

    beads: int = 20
    bead_radius: float = 0.7
    swelling_ratio: float = 3.0
    chi: float = PAPER_FLORY_REHNER["chi"]
    phi_ref: float = PAPER_FLORY_REHNER["phi_ref"]
    elastic: float = PAPER_FLORY_REHNER["elastic"]
    charge_fraction: float = 0.0
    salt: float = 0.0
    bead_stiffness: float | None = None
    gel_radius: float = 1.0
    mesh_size: float = DEFAULT_MESH_SIZE
    refinements: int = 0
    surface_mesh_size: float | None = None
    contact_mesh_size: float | None = None
    contact_patch_radius: float | None = None
    method: str = "newton"
    max_iterations: int = 500
    gtol: float = 1e-10
    etol: float = 0.0
    ctol: float = 1e-10
    hold_rotation: bool = True
    contact: str | None = None  # "surface", or "vertices" under protocol="paper" (__post_init__)
    continuation: str = "auto"
    self_contact: bool = False
    restarts: int = 0
    seed: int = 0
    image_resolution: int = 128
    network: str = NETWORKS[0]
    network_scale: float = 1.0
    protocol: str = PROTOCOLS[0]
    steps: int = 2000
    stepsize: float = 0.1
    error_estimate: str = "pair"
    sensitivities: bool = True

    def __post_init__(self):
        if self.contact is None:
            self.contact = PAPER_CONTACT if self.protocol == "paper" else DEFAULT_CONTACT
        self.validate()

    @classmethod
    def preset(cls, quality, **overrides):
        """The parameters of a :data:`QUALITY_PRESETS` entry (its mesh), with ``overrides``
        applied on top (an explicit ``mesh_size`` or ``surface_mesh_size`` wins)."""
        if quality not in QUALITY_PRESETS:
            raise ParameterError(f"quality must be one of {', '.join(QUALITY_PRESETS)}, got {quality!r}")
        q = QUALITY_PRESETS[quality]
        mesh = dict(mesh_size=q.mesh_size, refinements=q.refinements)
        given = {k: v for k, v in overrides.items() if v is not None or k not in (*mesh, "surface_mesh_size")}
        params = cls(**{**mesh, **given})
        if given.get("surface_mesh_size") is None and q.surface_cap is not None:
            params = replace(params, surface_mesh_size=q.surface_mesh_size(params))
        return params

    @classmethod
    def defaults(cls):
        """``{name: default}`` of every parameter (what the CLI and scene files fall back to)."""
        return {f.name: f.default for f in fields(cls) if f.default is not MISSING}

    def validate(self):
        """Raise :class:`~shapeopt.errors.ParameterError` naming the first bad parameter."""
        def number(name, low=None, low_open=True, integer=False):
            value = getattr(self, name)
            ok = isinstance(value, _scalar_types(int, float)) and not isinstance(value, _scalar_types(bool))
            if ok and integer:
                ok = float(value).is_integer()
            if ok:
                ok = math.isfinite(value) and (low is None or (value > low if low_open else value >= low))
            if not ok:
                kind = "an integer" if integer else "a finite number"
                bound = "" if low is None else f" {'>' if low_open else '>='} {low}"
                raise ParameterError(f"parameter {name} must be {kind}{bound}, got {value!r}")

        for name in ("surface_mesh_size", "contact_mesh_size", "contact_patch_radius"):
            if getattr(self, name) is not None:
                number(name, 0.0)
        if self.contact_mesh_size is not None and not self.beads:
            raise ParameterError("parameter contact_mesh_size grades the mesh towards the beads' contacts; "
                                 "with beads = 0 there are none: leave it out")
        number("beads", 0, low_open=False, integer=True)
        for name in ("bead_radius", "gel_radius", "mesh_size", "phi_ref", "gtol", "ctol"):
            number(name, 0.0)
        number("etol", 0.0, low_open=False)
        number("swelling_ratio", 1.0)
        number("chi")
        number("elastic", 0.0)
        number("charge_fraction", 0.0, low_open=False)
        if self.charge_fraction >= 1.0:
            raise ParameterError(f"parameter charge_fraction must be below 1 (charges per monomer), "
                                 f"got {self.charge_fraction!r}")
        number("salt", 0.0, low_open=False)
        if self.bead_stiffness is not None:
            number("bead_stiffness", 0.0)
        number("max_iterations", 1, low_open=False, integer=True)
        number("seed", 0, low_open=False, integer=True)
        number("refinements", 0, low_open=False, integer=True)
        if self.contact not in CONTACTS:
            raise ParameterError(f"parameter contact must be one of {', '.join(CONTACTS)}, got {self.contact!r}")
        if self.continuation not in CONTINUATIONS:
            raise ParameterError(f"parameter continuation must be one of {', '.join(CONTINUATIONS)}, "
                                 f"got {self.continuation!r}")
        if not isinstance(self.hold_rotation, _scalar_types(bool)):
            raise ParameterError(f"parameter hold_rotation must be true or false, got {self.hold_rotation!r}")
        number("restarts", 0, low_open=False, integer=True)
        if self.restarts and self.protocol == "paper":
            raise ParameterError("parameter restarts checks an equilibrium, and the paper's fixed-step protocol does "
                                 "not end at one: leave restarts at 0 with protocol 'paper'")
        if self.restarts and self.bead_stiffness is not None:
            raise ParameterError("parameter restarts restarts the gel with its beads where they are, and tethered "
                                 "beads (bead_stiffness) move with each solve: leave restarts at 0 with "
                                 "bead_stiffness, or fix the beads")
        number("image_resolution", 8, low_open=False, integer=True)
        if self.network not in NETWORKS:
            raise ParameterError(f"parameter network must be one of {', '.join(NETWORKS)}, got {self.network!r}")
        if self.protocol not in PROTOCOLS:
            raise ParameterError(f"parameter protocol must be one of {', '.join(PROTOCOLS)}, got {self.protocol!r}")
        number("network_scale", 0.0, low_open=False)
        if self.network_scale > 1.0:
            raise ParameterError(f"parameter network_scale must be between 0 and 1, got {self.network_scale!r}")
        if not isinstance(self.sensitivities, _scalar_types(bool)):
            raise ParameterError(f"parameter sensitivities must be True or False, got {self.sensitivities!r}")
        if self.error_estimate not in ERROR_ESTIMATES:
            raise ParameterError(f"parameter error_estimate must be one of {', '.join(ERROR_ESTIMATES)}, "
                                 f"got {self.error_estimate!r}")
        number("steps", 1, low_open=False, integer=True)
        number("stepsize", 0.0)
        complaint = check_method(self.method)
        if complaint is not None:
            raise ParameterError(f"parameter method {complaint}")

    @property
    def edge_length(self):
        """The mesh's nominal edge length: ``mesh_size`` halved by each refinement."""
        return self.mesh_size / 2 ** self.refinements

    @property
    def model_network(self):
        """The network the run models: ``"isotropic"`` under the paper's protocol."""
        return "isotropic" if self.protocol == "paper" else self.network

    @property
    def protocol_note(self):
        """What every output of a paper-protocol run says it is (None for an equilibrium)."""
        if self.protocol != "paper":
            return None
        return (f"fixed-step protocol (relax, stepsize {self.stepsize:g}, {self.steps} steps, volume-only energy): "
                "not an equilibrium")

    #: parameters added after records were first written, with the value every earlier record
    #: had (:meth:`identity` leaves them out there)
    LATER = (("contact", "vertices"), ("continuation", "auto"), ("self_contact", False))
    #: parameters that change what a run reports, not the case it solves
    REPORTING = ("error_estimate", "sensitivities")

    def as_dict(self):
        """Every parameter by name, as a plain dict (JSON-ready): ``ConfinementParameters(**d)``
        is this case again.  ``summary.json`` reports it."""
        return {f.name: getattr(self, f.name) for f in fields(self)}

    def identity(self):
        """The parameters that name this case's sweep record and checkpoint
        (:func:`~.records.parameter_hash`): :meth:`as_dict` less those of :attr:`LATER` at
        the value the records written before them had (``contact`` ``"vertices"``, its
        default then), so that those records keep their names and are never taken for a
        case of another contact, and less the :attr:`REPORTING` ones (the same case, however
        reported, has one name)."""
        out = self.as_dict()
        for name in self.REPORTING:
            del out[name]
        for name, then in self.LATER:
            if out[name] == then:
                del out[name]
        return out
