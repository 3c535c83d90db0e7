"""The measurements of a run: swelling suppression, bead spacing (``closest_distance``, from
:mod:`shapeopt_hydrogel.beads`), and the analyses of ``shapeopt_hydrogel.analysis`` that the
requested outputs need."""

import numpy as np

from shapeopt.errors import ParameterError

from ..beads import closest_distance
from .outputs import OUTPUTS

__all__ = ["swelling_suppression", "closest_distance", "analyze"]


def swelling_suppression(V_i, V_free, V_conf):
    """The paper's ``c = (dV_free - dV_conf) / dV_free * 100`` with ``dV = V - V_i`` (percent)."""
    dV_free = V_free - V_i
    if not dV_free > 0:
        raise ParameterError(f"swelling suppression needs a gel that swells freely (V_free - V_i = {dV_free:g} <= 0)")
    return float((dV_free - (V_conf - V_i)) / dV_free * 100.0)


def analyze(free, confined, gel, bead_centers=None, bead_radius=None, outputs=OUTPUTS, image_resolution=128,
            energies=(), obstacles=(), held=()):
    """Compute the analyses that ``outputs`` need (all by default) and return an
    :class:`~.results.Analysis`.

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
    from .results import Analysis

    want = set(outputs)
    out = Analysis()
    if free is not None and want & {"meshes", "slice", "profiles", "summary"}:
        inv = an.strain_invariants(free, confined)
        out.I1, out.I3 = inv.I1, inv.I3
        if want & {"profiles", "summary"}:
            centres = an.element_centroids(confined)
            w = confined.measures()
            centre = an.gel_centroid(confined)
            # 20 bins, the empty ones (near the centre on a coarse mesh) merged outwards
            out.profiles = {q: an.radial_profile(v, centres, center=centre, bins=20, weights=w, merge_empty=True)
                            for q, v in (("I1", inv.I1), ("I3", inv.I3))}
        if "slice" in want:
            out.strain_slice = an.slice_elements(confined, inv.I1, axis="z", offset=0.0)
    if want & {"meshes", "forces", "contact", "summary"}:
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
        out.pressure = an.contact_pressure(out.forces, confined)
        if bead_centers is not None and len(bead_centers) and want & {"contact", "summary"}:
            out.contact_profile = an.contact_profile(confined, out.pressure.magnitude, bead_centers, bead_radius)
            ok = np.isfinite(out.contact_profile.mean)
            if np.count_nonzero(ok) >= 3:
                try:
                    out.hertz = an.fit_hertz(out.contact_profile.d, out.contact_profile.mean)
                except (RuntimeError, ValueError, ParameterError):
                    out.hertz = None  # too few contacts for a fit: reported as null
    if "image" in want:
        out.image = an.projection_image(confined, axis="z", resolution=image_resolution)
    return out
