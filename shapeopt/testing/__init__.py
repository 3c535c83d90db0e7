"""Checks for functionals, constraints and whole problems, shipped for users as well as for
our own tests.

* :func:`check_gradient`, :func:`check_hessian`, :func:`check_field_gradient`,
  :func:`check_field_hessian` and :func:`check_problem_derivatives` compare derivatives with
  central differences and return the largest relative error (``1e-6``: six correct digits).
* :func:`check_functional` and :func:`check_constraint` run the whole contract of a
  functional or a constraint (derivatives, shapes, symmetry, selections, pickling, the input
  left untouched) and raise ``AssertionError`` naming every check that fails, as a plugin's
  own tests call them; they return a :class:`ContractReport` otherwise.
* :func:`random_perturbation` makes a mesh without symmetry to check on.
"""

from typing import TYPE_CHECKING, Any

from .derivatives import (
    check_field_gradient,
    check_field_hessian,
    check_gradient,
    check_hessian,
    check_problem_derivatives,
    random_perturbation,
)

if TYPE_CHECKING:
    from .constraint_contract import check_constraint
    from .functional_contract import check_functional
    from .report import ContractReport

__all__ = ["check_gradient", "check_hessian", "check_field_gradient", "check_field_hessian",
           "check_problem_derivatives", "random_perturbation", "check_functional", "check_constraint",
           "ContractReport"]

# the contract checks load on first use: `import shapeopt` imports this package
_CONTRACT = {"check_functional": "functional_contract", "check_constraint": "constraint_contract",
             "ContractReport": "report"}


def __getattr__(name: str) -> Any:
    if name in _CONTRACT:
        import importlib

        return getattr(importlib.import_module(f"{__name__}.{_CONTRACT[name]}"), name)
    raise AttributeError(f"module 'shapeopt.testing' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_CONTRACT))
