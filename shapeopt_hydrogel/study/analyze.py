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


def analyze(free, confined, gel, bead_centers=None, bead_radius=None, outputs=OUTPUTS, image_resolution=128):
    """Compute the analyses that ``outputs`` need (all by default) and return an
    :class:`~.results.Analysis`.

    ``free`` may be ``None`` (no strain analysis then).  Strain needs ``free``; the contact
    profile and Hertz fit need beads.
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
            out.profiles = {q: an.radial_profile(v, centres, center=centre, bins=20, weights=w)
                            for q, v in (("I1", inv.I1), ("I3", inv.I3))}
        if "slice" in want:
            out.strain_slice = an.slice_elements(confined, inv.I1, axis="z", offset=0.0)
    if want & {"meshes", "forces", "contact", "summary"}:
        out.forces = an.contact_forces(gel, confined)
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
