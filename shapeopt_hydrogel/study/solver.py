"""The stage runner: one equilibrium of a gel (with its energies and obstacles), solved by
the framework's optimizer and reported as a :class:`~.results.StageResult`."""

from dataclasses import asdict, dataclass

import numpy as np

from shapeopt.errors import ParameterError

from ..progress import StageProgress
from .parameters import ConfinementParameters, check_method
from .results import StageResult

__all__ = ["SolverSettings", "solve_equilibrium", "confine"]

_DEFAULTS = ConfinementParameters.defaults()


@dataclass(frozen=True)
class SolverSettings:
    """How every equilibrium of a run is solved.

    Attributes
    ----------
    method : str
        A method of ``shapeopt.optimize.METHODS``, or several joined by ``+`` (run in turn,
        each with ``max_iterations``).
    max_iterations : int
    gtol, etol, ctol : float
        Force test (relative), energy-change stop (0: none) and constraint residual.
    """

    method: str = _DEFAULTS["method"]
    max_iterations: int = _DEFAULTS["max_iterations"]
    gtol: float = _DEFAULTS["gtol"]
    etol: float = _DEFAULTS["etol"]
    ctol: float = _DEFAULTS["ctol"]

    @classmethod
    def of(cls, params):
        """The solver settings of a :class:`~.parameters.ConfinementParameters`."""
        return cls(params.method, params.max_iterations, params.gtol, params.etol, params.ctol)

    def as_dict(self):
        """The settings as keyword arguments of :func:`solve_equilibrium`."""
        return asdict(self)


def solve_equilibrium(problem, mesh, name, method=_DEFAULTS["method"], max_iterations=_DEFAULTS["max_iterations"],
                      gtol=_DEFAULTS["gtol"], etol=_DEFAULTS["etol"], ctol=_DEFAULTS["ctol"], progress=True):
    """Minimize ``problem`` over the vertices of ``mesh`` (in place) and report the stage.

    ``method`` is a name in ``shapeopt.optimize.METHODS`` or several joined by ``+`` (run in
    turn, each with ``max_iterations``).  The trial steps the optimizer rejected are counted
    in :attr:`StageResult.rejected_trials`.
    """
    import shapeopt as so

    complaint = check_method(method)
    if complaint is not None:
        raise ParameterError(f"solver method {complaint}")
    opt = so.ShapeOptimizer(problem, mesh)
    opt.quiet = True
    opt.gtol = gtol
    opt.etol = etol
    opt.ctol = ctol
    methods = method.split("+")
    histories, results = [], []
    with StageProgress(name, max_iterations * len(methods), progress) as bar:
        for m in methods:
            res = opt.minimize(m, max_iterations, callback=bar.callback)
            results.append(res)
            histories.append(np.asarray(res.history, dtype=float)[(1 if histories else 0):])
    last = results[-1]
    return StageResult(
        name=name, method="+".join(r.method for r in results), converged=bool(last.converged),
        iterations=int(sum(r.iterations for r in results)), criterion=last.criterion, message=last.message,
        energy=float(last.energy), n_energy=int(sum(r.n_energy for r in results)),
        n_gradient=int(sum(r.n_gradient for r in results)), n_hessian=int(sum(r.n_hessian for r in results)),
        constraint_violation=float(last.constraint_violation), seconds=bar.seconds,
        history=np.concatenate(histories), rejected_trials=int(sum(r.rejected_trials for r in results)),
    )


def confine(reference, gel, obstacles, name="confined", progress=True, extra_energies=(), **solver):
    """The equilibrium of ``gel`` (plus ``extra_energies``: ``(functional, prefactor)``
    pairs) with each obstacle a one-sided constraint on the boundary vertices, started from
    ``reference``; without obstacles, the free equilibrium.  ``solver``: the keyword
    arguments of :func:`solve_equilibrium`.  Returns ``(mesh, StageResult)``."""
    import shapeopt as so

    mesh = reference.copy()
    problem = so.OptimizationProblem(mesh)
    problem.add_energy(gel)
    for functional, prefactor in extra_energies:
        problem.add_energy(functional, prefactor=prefactor)
    if obstacles:
        boundary = so.Selection(mesh, boundary=True)
        for obstacle in obstacles:
            problem.add_constraint(obstacle.constraint(boundary))
    return mesh, solve_equilibrium(problem, mesh, name, progress=progress, **solver)
