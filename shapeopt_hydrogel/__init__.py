"""shapeopt_hydrogel: Flory-Rehner hydrogels under confinement, as a shapeopt plugin.

Functionals (registered under the ``shapeopt.functionals`` entry points): :class:`Hydrogel`,
:class:`ScalarPotential`, :class:`PairwisePotential`, :class:`NetworkShear` (the network's
shear stiffness); obstacles (level-set potentials for
one-sided constraints): :class:`Sphere`, :class:`Ellipsoid`, :class:`Superellipsoid`,
:class:`Plane`, :class:`Beads`; bead placement: :func:`place_beads`; and the scalar swelling
physics: :func:`equilibrium_phi`, :func:`phi0_for_swelling_ratio`, :func:`swelling_ratio`,
:func:`osmotic_pressure`, :func:`free_swelling_phi`.

Every name loads on first use, so that ``import shapeopt_hydrogel`` (which the ``hydrogel``
command's every start pays) imports neither numpy nor scipy.
"""

from typing import TYPE_CHECKING

from shapeopt.lazy import lazy_names

if TYPE_CHECKING:  # what the lazy names below are, for type checkers and the API reference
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

_THERMODYNAMICS = ("PAPER_PARAMETERS", "NoEquilibriumError", "element_pressure_of_phi",
                   "energy_per_reference_measure", "equilibrium_phi", "free_swelling_phi", "osmotic_pressure",
                   "phi0_for_swelling_ratio", "swelling_ratio")

# name -> module (loaded on first use, so `import shapeopt_hydrogel` stays light)
_LAZY = {
    "Hydrogel": "shapeopt_hydrogel.hydrogel",
    **{name: "shapeopt_hydrogel.thermodynamics" for name in _THERMODYNAMICS},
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

# modules that importing the package made attributes before its names were lazy
_LAZY_MODULES = {"hydrogel": "shapeopt_hydrogel.hydrogel", "thermodynamics": "shapeopt_hydrogel.thermodynamics"}

__all__ = [
    "Hydrogel", "NoEquilibriumError", "PAPER_PARAMETERS", "element_pressure_of_phi",
    "energy_per_reference_measure", "equilibrium_phi", "free_swelling_phi", "osmotic_pressure",
    "phi0_for_swelling_ratio", "swelling_ratio",
] + sorted(set(_LAZY) - {"Hydrogel", *_THERMODYNAMICS})


def _version():
    """Shipped in the shapeopt distribution, so its version."""
    import shapeopt

    return shapeopt.__version__


__getattr__, __dir__ = lazy_names(globals(), _LAZY, _LAZY_MODULES, {"__version__": _version})
