"""The measurements of a confined equilibrium: the analyses of ``shapeopt_hydrogel.analysis``
that the requested outputs need (:func:`analyze`), gathered in an :class:`Analysis`; and the
bead spacing (``closest_distance``, from :mod:`shapeopt_hydrogel.beads`)."""

from dataclasses import dataclass

import numpy as np

from shapeopt.errors import ParameterError

from ..beads import closest_distance
from .output_kinds import OUTPUTS, needed_analyses

__all__ = ["Analysis", "closest_distance", "analyze"]


@dataclass
class Analysis:
    """The measurements of one confined equilibrium (entries not asked for are ``None``).

    Attributes
    ----------
    I1, I3 : ndarray (n_tets,)
        Invariants of the Cauchy–Green tensor of the confined state relative to the free one.
    profiles : dict
        ``{"I1": RadialProfile, "I3": RadialProfile}`` vs normalized radius.
    strain_slice : MeshSlice
        ``tr CG`` on the plane ``z = 0``.
    forces : ndarray (nv, 3)
        Contact forces: minus the gradient of the whole energy at the vertices that touch an
        obstacle (zero elsewhere).
    contacts : ndarray of bool (nv,)
        Those vertices.
    free_surface_force : float
        The largest ``|dE/dx|`` on the rest of the surface: the solve's residual there (zero
        at an exact equilibrium).
    held_force : float
        With the gel's rotation held (``ConfinementParameters.hold_rotation``): the largest
        per-vertex force of the hold's reaction, taken out of the contact forces (the torque
        the mesh's facets exert along the rotations the continuum does not see; None when
        nothing is held).
    tangential_fraction : float
        The share of the contact forces along the obstacles' surfaces (sum of tangential
        magnitudes over the sum of magnitudes): frictionless contacts push along the normal
        of what they touch, so this is 0 but where a vertex touches two beads at once.
        Held at the vertices only: a surface held whole (``contact="surface"``) shares each
        face's push among its vertices, each share along the normal at the contact point,
        not at the vertex, so there it measures the faceting, not friction.
    torque_fraction : float
        With beads: the contact forces' torque about the centres of the beads they push
        on, over the sum of ``|x - c| |f|``
        (:func:`~shapeopt_hydrogel.analysis.bead_torque_fraction`): a frictionless push on a
        sphere passes through its centre, so this is 0 either way the surface is held, but
        where a vertex touches two beads at once.
    pressure : ContactPressure
    contact_profile : ContactProfile
    hertz : HertzFit
    image : ProjectionImage
    """

    I1: np.ndarray | None = None
    I3: np.ndarray | None = None
    profiles: dict | None = None
    strain_slice: object | None = None
    forces: np.ndarray | None = None
    contacts: np.ndarray | None = None
    free_surface_force: float | None = None
    held_force: float | None = None
    tangential_fraction: float | None = None
    torque_fraction: float | None = None
    pressure: object | None = None
    contact_profile: object | None = None
    hertz: object | None = None
    image: object | None = None

    def hertz_summary(self):
        """The Hertz fit's parameters as a dict (``None`` without a fit)."""
        h = self.hertz
        if h is None:
            return None
        return {"a": h.a, "d0": h.d0, "r_squared": h.r_squared, "n_points": h.n_points}



def analyze(free, confined, gel, bead_centers=None, bead_radius=None, outputs=OUTPUTS, image_resolution=128,
            energies=(), obstacles=(), held=()):
    """Compute the analyses that ``outputs`` need (all by default; what each output needs:
    :data:`~.output_kinds.OUTPUT_KINDS`) and return an :class:`Analysis`.  The others stay
    ``None``: a run that writes no figure computes no slice, no profiles and no image.

    ``free`` may be ``None`` (no strain analysis then).  Strain needs ``free``; the contact
    profile and Hertz fit need beads.  The contact forces are minus the gradient of the whole
    energy (``gel`` and ``energies``, ``(functional, prefactor)`` pairs) at the vertices that
    touch one of ``obstacles``; elsewhere on the surface that gradient is the solve's residual
    (``Analysis.free_surface_force``).  ``held``: Jacobians ``(m, nv * 3)`` of equality rows
    the answer also balances (a held rotation); their reaction, fitted where nothing touches
    (:func:`~shapeopt_hydrogel.analysis.held_reaction`), is taken out of that gradient first
    and its largest per-vertex force kept (``Analysis.held_force``).
    """
    from .. import analysis as an

    need = needed_analyses(outputs)
    out = Analysis()
    if free is not None and "strain" in need:
        inv = an.strain_invariants(free, confined)
        out.I1, out.I3 = inv.I1, inv.I3
        if "profiles" in need:
            centres = an.element_centroids(confined)
            w = confined.measures()
            centre = an.gel_centroid(confined)
            # 20 bins, the empty ones (near the centre on a coarse mesh) merged outwards
            out.profiles = {q: an.radial_profile(v, centres, center=centre, bins=20, weights=w, merge_empty=True)
                            for q, v in (("I1", inv.I1), ("I3", inv.I3))}
        if "slice" in need:
            out.strain_slice = an.slice_elements(confined, inv.I1, axis="z", offset=0.0)
    if "forces" in need:
        everything = [(gel, 1.0)] + list(energies)
        gradient = an.total_gradient(everything, confined)
        touching = an.contact_vertices(confined, obstacles)
        if len(held):
            from scipy import sparse

            reaction, _ = an.held_reaction(gradient, sparse.vstack(list(held)), touching)
            gradient = gradient - reaction
            out.held_force = float(np.linalg.norm(reaction, axis=1).max())
        surface = an.contact_forces(gradient, confined)
        out.contacts = touching & np.any(surface != 0, axis=1)
        out.forces = np.where(out.contacts[:, None], surface, 0.0)
        free_surface = np.linalg.norm(surface[~out.contacts], axis=1)
        out.free_surface_force = float(free_surface.max()) if free_surface.size else 0.0
        if obstacles:
            # along the obstacles' own normals (a faceted surface's vertex normals differ)
            out.tangential_fraction = an.tangential_fraction(out.forces, an.obstacle_normals(confined, obstacles))
        if bead_centers is not None and len(bead_centers):
            out.torque_fraction = an.bead_torque_fraction(confined.vertices, out.forces, bead_centers)
        out.pressure = an.contact_pressure(out.forces, confined)
        if bead_centers is not None and len(bead_centers) and "contact_profile" in need:
            out.contact_profile = an.contact_profile(confined, out.pressure.magnitude, bead_centers, bead_radius)
            ok = np.isfinite(out.contact_profile.mean)
            if np.count_nonzero(ok) >= 3:
                try:
                    out.hertz = an.fit_hertz(out.contact_profile.d, out.contact_profile.mean)
                except (RuntimeError, ValueError, ParameterError):
                    out.hertz = None  # too few contacts for a fit: reported as null
    if "image" in need:
        out.image = an.projection_image(confined, axis="z", resolution=image_resolution)
    return out
