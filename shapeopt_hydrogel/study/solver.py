"""The stage runner: one equilibrium of a gel (with its energies and obstacles), solved by
the framework's optimizer and reported as a :class:`~.record.StageResult`."""

from dataclasses import asdict, dataclass

import numpy as np

from shapeopt.errors import ParameterError

from ..bead_contacts import BeadContacts
from ..movable_beads import TetheredBeads
from ..progress import StageProgress
from .parameters import DEFAULT_CONTACT, ConfinementParameters, check_method
from .record import StageResult

__all__ = ["SolverSettings", "solve_equilibrium", "confine", "confined_problem"]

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
    stepsize : float
        The fixed step of ``relax``.
    """

    method: str = _DEFAULTS["method"]
    max_iterations: int = _DEFAULTS["max_iterations"]
    gtol: float = _DEFAULTS["gtol"]
    etol: float = _DEFAULTS["etol"]
    ctol: float = _DEFAULTS["ctol"]
    stepsize: float = _DEFAULTS["stepsize"]

    @classmethod
    def of(cls, params):
        """The solver settings of a :class:`~.parameters.ConfinementParameters` (for the
        paper's protocol: exactly ``steps`` fixed steps, no convergence test)."""
        if params.protocol == "paper":
            return cls("relax", params.steps, 0.0, 0.0, params.ctol, params.stepsize)
        return cls(params.method, params.max_iterations, params.gtol, params.etol, params.ctol, params.stepsize)

    def as_dict(self):
        """The settings as keyword arguments of :func:`solve_equilibrium`."""
        return asdict(self)


def solve_equilibrium(problem, mesh, name, method=_DEFAULTS["method"], max_iterations=_DEFAULTS["max_iterations"],
                      gtol=_DEFAULTS["gtol"], etol=_DEFAULTS["etol"], ctol=_DEFAULTS["ctol"],
                      stepsize=_DEFAULTS["stepsize"], progress=True, callback=None, checkpointer=None,
                      check_geometry=True):
    """Minimize ``problem`` over the vertices of ``mesh`` (in place) and report the stage.

    ``method`` is a name in ``shapeopt.optimize.METHODS`` or several joined by ``+`` (run in
    turn, each with ``max_iterations``).  The trial steps the optimizer rejected are counted
    in :attr:`StageResult.rejected_trials`.  ``callback(state)`` is called after every
    accepted iteration (besides the progress bar), as by ``Optimizer.minimize``.
    ``checkpointer`` (a :class:`~.checkpoint.Checkpointer`), when given, sees every accepted
    iteration and the finished stage, and gives a resumed stage its saved Newton state.
    ``check_geometry``: the framework's check of the solved state (``Optimizer.check_geometry``;
    the study's pipeline checks every stage itself, against the reference, and turns it off).
    """
    import shapeopt as so

    complaint = check_method(method)
    if complaint is not None:
        raise ParameterError(f"solver method {complaint}")
    opt = so.ShapeOptimizer(problem, mesh)
    opt.quiet = True
    opt.gtol = gtol
    opt.etol = etol
    opt.stepsize = stepsize
    opt.ctol = ctol
    opt.check_geometry = check_geometry
    if checkpointer is not None:
        checkpointer.prepare(name, opt)  # a resumed stage continues with the saved Newton state
    methods = method.split("+")
    results = []
    with StageProgress(name, max_iterations * len(methods), progress) as bar:
        def both(state):
            bar.callback(state)
            if checkpointer is not None:
                checkpointer.iteration(name, state, opt.carry)
            return None if callback is None else callback(state)

        for m in methods:
            results.append(opt.minimize(m, max_iterations, callback=both))
    chain = so.optimize.OptimizeResult.chain(results, "+".join(r.method for r in results), judge=results[-1:])
    stage = StageResult(
        name=name, method=chain.method, converged=bool(chain.converged), iterations=int(chain.iterations),
        criterion=chain.criterion, message=chain.message, energy=float(chain.energy),
        n_energy=int(chain.n_energy), n_gradient=int(chain.n_gradient), n_hessian=int(chain.n_hessian),
        constraint_violation=float(chain.constraint_violation), seconds=bar.seconds, history=chain.history,
        rejected_trials=int(chain.rejected_trials), force=float(chain.force), force_scale=float(chain.force_scale),
        gtol=float(gtol), active_contacts=int(chain.active),
        min_multiplier=None if not np.isfinite(chain.min_multiplier) else float(chain.min_multiplier),
        force_history=chain.force_history, violation_history=chain.violation_history,
        active_history=chain.active_history,
    )
    if checkpointer is not None:
        checkpointer.stage_finished(name, mesh, stage)
    return stage


def confine(reference, gel, obstacles, name="confined", progress=True, extra_energies=(), start=None, callback=None,
            hold_rotation=False, checkpointer=None, contact=DEFAULT_CONTACT, self_contact=False, **solver):
    """The equilibrium of ``gel`` (plus ``extra_energies``: ``(functional, prefactor)``
    pairs) with its boundary held outside each obstacle, started from
    ``reference`` (or from the vertex positions ``start``: a previous answer, a checkpoint,
    a neighbouring case); without obstacles, the free equilibrium.  ``hold_rotation``: with
    obstacles, the gel's mean rotation against ``reference`` is held at zero
    (:class:`shapeopt.constraints.MeanRotation`).  ``contact``: ``"surface"`` (the whole
    boundary surface held outside each obstacle: :class:`shapeopt.constraints.SurfaceContact`,
    moving with tethered beads) or ``"vertices"`` (each obstacle's own one-sided constraint
    on the boundary vertices, the paper's model).  ``self_contact``: with obstacles, the gel's surface is kept from passing through
    itself (:class:`shapeopt.constraints.SelfContact`).  ``solver``: the keyword arguments of
    :func:`solve_equilibrium`; ``callback(state)`` sees every accepted iteration, and
    ``checkpointer`` the solve (see :func:`solve_equilibrium`).  Returns ``(mesh, StageResult)``."""
    mesh = reference.copy() if start is None else reference.with_vertices(start)
    problem = confined_problem(mesh, reference, gel, obstacles, extra_energies=extra_energies,
                               hold_rotation=hold_rotation, contact=contact, self_contact=self_contact)
    return mesh, solve_equilibrium(problem, mesh, name, progress=progress, callback=callback,
                                   checkpointer=checkpointer, **solver)


def confined_problem(mesh, reference, gel, obstacles, extra_energies=(), hold_rotation=False,
                     contact=DEFAULT_CONTACT, self_contact=False, moving=None):
    """The problem :func:`confine` solves on ``mesh`` (see there for the arguments).
    ``moving``: ``{id(obstacle): Unknowns}``, fixed obstacles (on the whole surface, or fixed
    beads at the vertices) with their parts' positions as unknowns of the problem (the
    parameters of a sensitivity, :mod:`~.sensitivities`; the caller holds them fixed), and
    tethered beads with these unknowns as their centres (problems rebuilt around one solved
    state share them)."""
    import shapeopt as so

    problem = so.OptimizationProblem(mesh)
    problem.add_energy(gel)
    for functional, prefactor in extra_energies:
        problem.add_energy(functional, prefactor=prefactor)
    if obstacles:
        boundary = so.Selection(mesh, boundary=True)
        for obstacle in obstacles:  # its constraint; movable beads add their unknowns and energies too
            parts = None if moving is None else moving.get(id(obstacle))
            if isinstance(obstacle, TetheredBeads):
                obstacle.add_to(problem, boundary, contact=contact, unknowns=parts)
            elif contact == "surface":
                if parts is not None:
                    problem.add_unknowns(parts)
                problem.add_constraint(so.constraints.SurfaceContact(obstacle, boundary, moving=parts))
            elif parts is not None:  # fixed beads at the vertices, their centres a parameter block
                problem.add_unknowns(parts)
                problem.add_constraint(BeadContacts(parts, obstacle.radius, boundary))
            else:
                obstacle.add_to(problem, boundary)
        if hold_rotation:
            problem.add_constraint(so.constraints.MeanRotation(reference.vertices))
        if self_contact:
            problem.add_energy(so.constraints.SelfContact(mesh))
    return problem
