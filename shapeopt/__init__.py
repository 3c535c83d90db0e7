"""shapeopt: discrete shape optimization on simplicial meshes.

Compose a problem from a :class:`Mesh`, :class:`Functional` energies and constraints, and
minimize it with a :class:`ShapeOptimizer`::

    import shapeopt as so
    m = so.meshgen.ball(radius=1.0, h=0.3)
    print(so.Volume().total(m))

Names from modules with heavy or optional dependencies load on first use.
"""

import importlib
from importlib import metadata as _metadata

from .errors import (
    FieldError,
    FunctionalError,
    MeshError,
    MeshFormatError,
    OptimizationError,
    ParameterError,
    PluginError,
    SelectionError,
    ShapeOptError,
    ShapeOptWarning,
)
from .field import Field
from .functionals import Functional
from .functionals.geometry import Area, AreaEnclosed, Length, Volume, VolumeEnclosed
from .functionals.physics import Gravity, SurfaceTension
from .mesh import Mesh
from .selection import Selection
from .testing import check_field_gradient, check_field_hessian, check_gradient, check_hessian

try:  # the installed distribution's version: one number, in pyproject.toml
    __version__ = _metadata.version("shapeopt")
except _metadata.PackageNotFoundError:  # imported from a source tree that was never installed
    __version__ = "0+unknown"

# modules reachable as attributes, imported on first access
_LAZY_MODULES = {
    "functionals": "shapeopt.functionals",
    "meshgen": "shapeopt.meshgen",
    "io": "shapeopt.io",
    "optimize": "shapeopt.optimize",
    "constraints": "shapeopt.constraints",
    "dofs": "shapeopt.dofs",
}

# name -> module that defines it (imported on first attribute access)
_LAZY = {
    "read": "shapeopt.io",
    "write": "shapeopt.io",
    "LineIntegral": "shapeopt.functionals.integrals",
    "AreaIntegral": "shapeopt.functionals.integrals",
    "VolumeIntegral": "shapeopt.functionals.integrals",
    "EquiElement": "shapeopt.functionals.regularization",
    "LinearElasticity": "shapeopt.functionals.elasticity",
    "GradSq": "shapeopt.functionals.fields",
    "NormSq": "shapeopt.functionals.fields",
    "LineCurvatureSq": "shapeopt.functionals.curvature",
    "MeanCurvatureSq": "shapeopt.functionals.curvature",
    "OptimizationProblem": "shapeopt.problem",
    "Term": "shapeopt.terms",
    "Tether": "shapeopt.terms",
    "Constraint": "shapeopt.constraints",
    "MeanRotation": "shapeopt.constraints",
    "Unknowns": "shapeopt.dofs",
    "DofLayout": "shapeopt.dofs",
    "Optimizer": "shapeopt.optimize",
    "ShapeOptimizer": "shapeopt.optimize",
    "FieldOptimizer": "shapeopt.optimize",
    "OptimizeResult": "shapeopt.optimize",
}

__all__ = [
    "Area", "AreaEnclosed", "Field", "FieldError", "Functional", "FunctionalError", "Gravity",
    "Length", "Mesh", "MeshError", "MeshFormatError", "OptimizationError", "ParameterError",
    "PluginError", "Selection", "SelectionError", "ShapeOptError", "ShapeOptWarning",
    "SurfaceTension", "Volume", "VolumeEnclosed", "check_field_gradient", "check_field_hessian",
    "check_gradient", "check_hessian",
] + sorted(_LAZY) + sorted(_LAZY_MODULES)


def __getattr__(name):
    if name in _LAZY_MODULES:
        value = importlib.import_module(_LAZY_MODULES[name])
    elif name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
    else:
        raise AttributeError(f"module 'shapeopt' has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_LAZY) | set(_LAZY_MODULES))
