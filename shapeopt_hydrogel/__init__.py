"""shapeopt_hydrogel: Flory-Rehner hydrogels under confinement, as a shapeopt plugin.

Functionals (registered under the ``shapeopt.functionals`` entry points): :class:`Hydrogel`,
:class:`ScalarPotential`, :class:`PairwisePotential`, :class:`NetworkShear` (the network's
shear stiffness); obstacles (level-set potentials for
one-sided constraints): :class:`Sphere`, :class:`Ellipsoid`, :class:`Superellipsoid`,
:class:`Plane`, :class:`Beads`; bead placement: :func:`place_beads`; and the scalar swelling
physics: :func:`equilibrium_phi`, :func:`phi0_for_swelling_ratio`, :func:`swelling_ratio`,
:func:`osmotic_pressure`, :func:`free_swelling_phi`.
"""

import importlib
from importlib import metadata as _metadata

from .hydrogel import Hydrogel
from .thermodynamics import (
    PAPER_PARAMETERS,
    NoEquilibriumError,
    element_pressure_of_phi,
    energy_per_reference_measure,
    equilibrium_phi,
    free_swelling_phi,
    osmotic_pressure,
    phi0_for_swelling_ratio,
    swelling_ratio,
)

try:  # shipped in the shapeopt distribution, so its version
    __version__ = _metadata.version("shapeopt")
except _metadata.PackageNotFoundError:  # imported from a source tree that was never installed
    __version__ = "0+unknown"

# name -> module (loaded on first use, so `import shapeopt_hydrogel` stays light)
_LAZY = {
    "ScalarPotential": "shapeopt_hydrogel.potentials",
    "PairwisePotential": "shapeopt_hydrogel.potentials",
    "Sphere": "shapeopt_hydrogel.obstacles",
    "Ellipsoid": "shapeopt_hydrogel.obstacles",
    "Superellipsoid": "shapeopt_hydrogel.obstacles",
    "Plane": "shapeopt_hydrogel.obstacles",
    "Beads": "shapeopt_hydrogel.obstacles",
    "NetworkShear": "shapeopt_hydrogel.shear",
    "place_beads": "shapeopt_hydrogel.beads",
    "bead_overlap": "shapeopt_hydrogel.beads",
}

__all__ = [
    "Hydrogel", "NoEquilibriumError", "PAPER_PARAMETERS", "element_pressure_of_phi",
    "energy_per_reference_measure", "equilibrium_phi", "free_swelling_phi", "osmotic_pressure",
    "phi0_for_swelling_ratio", "swelling_ratio",
] + sorted(_LAZY)


def __getattr__(name):
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'shapeopt_hydrogel' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_LAZY))
