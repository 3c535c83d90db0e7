"""Optimizers: fixed-step relax (the paper's), line search, conjugate gradients, L-BFGS and
constrained Newton, for shapes (:class:`ShapeOptimizer`) and fields (:class:`FieldOptimizer`).

Every method returns an :class:`OptimizeResult`.  Each algorithm is a stepper on flat
vectors (:mod:`.relax`, :mod:`.linesearch`, :mod:`.cg`, :mod:`.lbfgs`, :mod:`.newton`); the
driver (:mod:`.driver`) owns constraints, safety and the loop; the adapters
(:mod:`.target`) turn meshes and fields into flat vectors.
"""

from ..errors import ParameterError
from ..field import Field
from ..mesh import Mesh
from .driver import Optimizer
from .linalg import LINEAR_SOLVERS, LinearSolver, register_linear_solver
from .methods import METHODS, Method, register_method
from .result import MESSAGES, OptimizeResult, OptimizeState
from .target import FieldTarget, ShapeTarget

__all__ = ["ShapeOptimizer", "FieldOptimizer", "OptimizeResult", "OptimizeState", "Optimizer", "MESSAGES",
           "METHODS", "Method", "register_method", "LINEAR_SOLVERS", "LinearSolver", "register_linear_solver"]


class ShapeOptimizer(Optimizer):
    """Optimize the vertex positions of ``mesh`` for ``problem``.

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

    def __init__(self, problem, mesh=None):
        mesh = problem.mesh if mesh is None else mesh
        if not isinstance(mesh, Mesh):
            raise ParameterError("ShapeOptimizer needs a Mesh (pass it, or build the problem with one)")
        self.mesh = mesh
        super().__init__(problem, ShapeTarget(problem, mesh))


class FieldOptimizer(Optimizer):
    """Optimize the values of ``field`` (on its mesh) for ``problem``."""

    def __init__(self, problem, field, mesh=None):
        if not isinstance(field, Field):
            raise ParameterError("FieldOptimizer needs a shapeopt Field")
        self.field = field
        problem.add_field(field)
        super().__init__(problem, FieldTarget(problem, field, mesh))
