"""A Morpho-style loop of ``newton(1)`` calls continues one solve: the preconditioner, the
shift and the forcing terms carry from call to call, so the loop takes about the iterations of
one ``newton(n)`` call (it used to restart heavily damped every call)."""

import numpy as np

import shapeopt as so
from shapeopt_hydrogel import Hydrogel, phi0_for_swelling_ratio


def free_gel():
    reference = so.meshgen.ball(1.0, h=0.4)
    gel = reference.copy()
    problem = so.OptimizationProblem(gel)
    problem.add_energy(Hydrogel.flory_rehner(reference, chi=0.499, phi_initial=phi0_for_swelling_ratio(3.0),
                                             phi_ref=0.0359465))
    opt = so.ShapeOptimizer(problem, gel)
    opt.quiet, opt.etol = True, 0.0
    return reference, gel, opt


def volume_error(reference, gel):
    return abs(so.Volume().total(gel) / so.Volume().total(reference) - 3.0)


def test_a_loop_of_single_newton_iterations_costs_about_one_call():
    reference, gel, opt = free_gel()
    one = opt.newton(60, gtol=1e-12)
    assert one.converged and volume_error(reference, gel) < 1e-9
    reference, gel, opt = free_gel()
    calls = 0
    while volume_error(reference, gel) > 1e-9 and calls < 60:
        opt.newton(1)
        calls += 1
    assert volume_error(reference, gel) < 1e-9
    assert calls <= 1.5 * one.iterations + 1
    assert opt.carry["newton"]["preconditioner"] is not None


def test_the_carried_state_is_dropped_when_the_problem_or_options_change():
    reference, gel, opt = free_gel()
    opt.newton(2)
    key = opt.carry["newton"]["key"]
    opt.newton(1, shift=1e-4)  # other options: a fresh start, then its own state
    assert opt.carry["newton"]["key"] != key
    opt.problem.add_energy(so.SurfaceTension(), prefactor=1e-3)
    opt.newton(1)
    assert opt.carry["newton"]["key"][2] == len(opt.problem.energies) == 2
    res = opt.newton(60, gtol=1e-10)
    assert res.converged
    assert np.all(np.isfinite(gel.vertices))
