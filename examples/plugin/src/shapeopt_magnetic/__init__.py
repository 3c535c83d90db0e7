"""shapeopt_magnetic: the magnetic energy of a weakly magnetizable body, as a shapeopt plugin.

:class:`MagneticEnergy` is registered under the ``shapeopt.functionals`` entry points, so
once this distribution is installed ``so.functionals.get("MagneticEnergy")`` finds it.
"""

from .energy import MU0, MagneticEnergy

__all__ = ["MU0", "MagneticEnergy"]
__version__ = "0.1.0"
