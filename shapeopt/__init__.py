"""shapeopt: discrete shape optimization on simplicial meshes.

Compose a problem from a :class:`Mesh`, :class:`Functional` energies and constraints, and
minimize it with a :class:`ShapeOptimizer`::

    import shapeopt as so
    m = so.meshgen.ball(radius=1.0, h=0.3)
    print(so.Volume().total(m))

Everything but the errors loads on first use (``so.Mesh`` imports the mesh module then),
so that ``import shapeopt`` alone costs next to nothing.
"""

from typing import TYPE_CHECKING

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
from .lazy import lazy_names

if TYPE_CHECKING:  # what the lazy names below are, for type checkers and the API reference
    from .field import Field
    from .functionals import Functional
    from .functionals.geometry import Area, AreaEnclosed, Length, Volume, VolumeEnclosed
    from .functionals.dissipation import Dissipation, Friction
    from .functionals.physics import Gravity, SurfaceTension
    from .mesh import Mesh
    from .optimize.flow import FlowResult, GradientFlow
    from .selection import Selection
    from .testing import check_field_gradient, check_field_hessian, check_gradient, check_hessian

# modules reachable as attributes, imported on first access
_LAZY_MODULES = {
    "field": "shapeopt.field",
    "mesh": "shapeopt.mesh",
    "selection": "shapeopt.selection",
    "testing": "shapeopt.testing",
    "functionals": "shapeopt.functionals",
    "meshgen": "shapeopt.meshgen",
    "io": "shapeopt.io",
    "optimize": "shapeopt.optimize",
    "constraints": "shapeopt.constraints",
    "dofs": "shapeopt.dofs",
}

# name -> module that defines it (imported on first attribute access: ``import shapeopt``
# loads the errors alone, so a command that only reports bad input never loads numpy or scipy)
_LAZY = {
    "Field": "shapeopt.field",
    "Functional": "shapeopt.functionals",
    "Area": "shapeopt.functionals.geometry",
    "AreaEnclosed": "shapeopt.functionals.geometry",
    "Length": "shapeopt.functionals.geometry",
    "Volume": "shapeopt.functionals.geometry",
    "VolumeEnclosed": "shapeopt.functionals.geometry",
    "Gravity": "shapeopt.functionals.physics",
    "SurfaceTension": "shapeopt.functionals.physics",
    "Dissipation": "shapeopt.functionals.dissipation",
    "Friction": "shapeopt.functionals.dissipation",
    "Mesh": "shapeopt.mesh",
    "Selection": "shapeopt.selection",
    "check_gradient": "shapeopt.testing",
    "check_hessian": "shapeopt.testing",
    "check_field_gradient": "shapeopt.testing",
    "check_field_hessian": "shapeopt.testing",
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
    "GradientFlow": "shapeopt.optimize.flow",
    "FlowResult": "shapeopt.optimize.flow",
}

__all__ = [
    "FieldError", "FunctionalError", "MeshError", "MeshFormatError", "OptimizationError", "ParameterError",
    "PluginError", "SelectionError", "ShapeOptError", "ShapeOptWarning",
] + sorted(_LAZY) + sorted(_LAZY_MODULES)


def _version():
    """The installed distribution's version: one number, in pyproject.toml (looked up on first
    use of ``__version__``: reading the distribution's metadata costs more than the rest of
    ``import shapeopt``)."""
    from importlib import metadata

    try:
        return metadata.version("shapeopt")
    except metadata.PackageNotFoundError:  # imported from a source tree that was never installed
        return "0+unknown"


__getattr__, __dir__ = lazy_names(globals(), _LAZY, _LAZY_MODULES, {"__version__": _version})
