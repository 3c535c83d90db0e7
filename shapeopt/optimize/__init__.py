"""Optimizers: fixed-step relax (the paper's), line search, conjugate gradients, L-BFGS and
constrained Newton–Krylov, for shapes (:class:`ShapeOptimizer`), fields
(:class:`FieldOptimizer`), any layout of unknowns (:class:`Optimizer`) and plain vectors
(:func:`minimize_vector`).

``opt.minimize(method, n, **options)`` is the one entry: :data:`METHODS` maps each method's
name to its stepper (:mod:`.relax`, :mod:`.linesearch`, :mod:`.cg`, :mod:`.lbfgs`,
:mod:`.newton`; each an algorithm on flat vectors) and its options dataclass.  An
:class:`~shapeopt.optimize.engine.Engine` runs a stepper: trial points, constraints, safety,
convergence, the loop.  The problem target (:mod:`.target`) turns the problem's blocks of
unknowns into flat vectors; Newton factors through a linear-solver backend (:mod:`.linalg`);
obstacles are found by the barrier strategy (:mod:`.contact`).  Every run returns an
:class:`OptimizeResult`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ..dofs import DofLayout, FieldBlock, Unknowns, VertexBlock
from ..errors import ParameterError
from ..field import Field
from ..mesh import Mesh
from .adjoint import Adjoint, adjoint
from .allocator import retain_freed_memory
from .contact import BarrierContact
from .driver import Optimizer
from .engine import Engine, Settings
from .linalg import LINEAR_SOLVERS, LinearSolver, get_linear_solver, register_linear_solver
from .methods import METHODS, Method, get_method, register_method
from .result import MESSAGES, OptimizeResult, OptimizeState
from .stepper import Stepper
from .target import ProblemTarget
from .vector import FunctionTerm, minimize_vector

if TYPE_CHECKING:
    from ..problem import OptimizationProblem

__all__ = ["ShapeOptimizer", "FieldOptimizer", "Optimizer", "OptimizeResult", "OptimizeState", "MESSAGES",
           "METHODS", "Method", "register_method", "get_method", "Stepper", "Engine", "Settings",
           "LINEAR_SOLVERS", "LinearSolver", "register_linear_solver", "get_linear_solver",
           "ProblemTarget", "BarrierContact", "minimize_vector", "FunctionTerm", "retain_freed_memory",
           "Adjoint", "adjoint"]


class ShapeOptimizer(Optimizer):
    """Optimize the vertex positions of ``mesh`` (and the problem's extra
    :class:`~shapeopt.dofs.Unknowns`, if any) for ``problem``.

    Parameters
    ----------
    problem : OptimizationProblem
    mesh : Mesh, optional
        Defaults to the problem's mesh.  It holds the last accepted vertices at every moment.

    Examples
    --------
    >>> import numpy as np, shapeopt as so
    >>> t = np.linspace(0, 2 * np.pi, 25)[:-1]
    >>> loop = so.Mesh(np.c_[np.cos(t), 0.6 * np.sin(t)], [[i, (i + 1) % 24] for i in range(24)])
    >>> prob = so.OptimizationProblem(loop)
    >>> _ = prob.add_energy(so.Length())
    >>> _ = prob.add_constraint(so.AreaEnclosed())
    >>> opt = so.ShapeOptimizer(prob, loop)
    >>> opt.quiet = True
    >>> res = opt.newton(50)
    >>> res.converged
    True
    """

    def __init__(self, problem: OptimizationProblem, mesh: Mesh | None = None) -> None:
        mesh = problem.mesh if mesh is None else mesh
        if not isinstance(mesh, Mesh):
            raise ParameterError("ShapeOptimizer needs a Mesh (pass it, or build the problem with one)")
        self.mesh: Mesh = mesh
        super().__init__(problem, DofLayout([VertexBlock(mesh)] + list(problem.unknowns)))


class FieldOptimizer(Optimizer):
    """Optimize the values of ``field`` (on its mesh, or ``mesh``) and the problem's extra
    :class:`~shapeopt.dofs.Unknowns`, if any, for ``problem``."""

    def __init__(self, problem: OptimizationProblem, field: Field, mesh: Mesh | None = None) -> None:
        if not isinstance(field, Field):
            raise ParameterError("FieldOptimizer needs a shapeopt Field")
        self.field: Field = field
        problem.add_field(field)
        layout = DofLayout([FieldBlock(field)] + list(problem.unknowns), mesh=field.mesh if mesh is None else mesh)
        super().__init__(problem, layout)
