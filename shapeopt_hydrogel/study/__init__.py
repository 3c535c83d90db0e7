"""The confined-bead study of the paper's section 3 as a public API.

One call reproduces the paper's protocol for ``(N_b, R_b, r_sw)``::

    from shapeopt_hydrogel.study import ConfinementParameters, run_confinement
    result = run_confinement(ConfinementParameters(beads=20, bead_radius=0.7), out_dir="results/confine")
    print(result.c, result.table())

Stages, each timed and (optionally) shown as a progress bar on stderr:

1. **mesh**: a tetrahedral ball of radius ``gel_radius`` (``so.meshgen.ball``), the reference
   state, with ``phi0`` chosen so that free swelling multiplies its volume by ``r_sw``;
2. **beads**: ``N_b`` centres on the shell ``|c| = R + R_b`` from a seeded Thomson problem
   (:func:`~shapeopt_hydrogel.place_beads`);
3. **free**: the unconfined equilibrium (the Flory–Rehner gel and its network);
4. **confined**: the equilibrium with the beads as one one-sided constraint
   (:class:`~shapeopt_hydrogel.Beads`: a KD-tree finds each vertex's nearest bead) acting on
   the boundary vertices only, started again from the reference ball, so both equilibria
   share the mesh topology;
5. **analysis**: swelling suppression ``c = (dV_free - dV_conf) / dV_free * 100`` with
   ``dV = V - V_i``; Cauchy–Green strain of the confined state relative to the free one, its
   invariants ``I1 = tr CG`` and ``I3 = det CG``, their angular averages and an x–y slice;
   contact forces (``-dE/dx`` at boundary vertices), pressure profile vs ``d / R_b`` and its
   Hertz fit; the simulated camera image;
6. **output**: the files (``summary.json``, VTU meshes, CSV tables, PNG figures) when
   ``out_dir`` is given.

:func:`run_free` runs stages 1 and 3 alone, :func:`run_sweep` the suppression curve
``c(N_b)`` (the paper's Fig. 3G), or any grid of parameters, with the free equilibrium
computed once per gel and mesh.  ``checkpoint_every`` and ``resume`` of
:func:`run_confinement` save a long run as it goes and continue an interrupted one.

The modules, one concept each: :mod:`.parameters` (``ConfinementParameters``, the one source
of defaults), :mod:`.model` (the gel the parameters describe), :mod:`.free_states` (what
the free equilibrium depends on, and the ones kept for reuse), :mod:`.solver` (one
equilibrium stage), :mod:`.analyze` (the measurements), :mod:`.pipeline` (the ``Case`` and
the one pipeline), :mod:`.checkpoint` (its checkpoints and resume), :mod:`.protocol` (the
runs above), :mod:`.record` (what a run produced, as data: one record type and its JSON),
:mod:`.results` (what the runs return), :mod:`.outputs` and :mod:`.output_dir` (the files
they write), :mod:`.grid` (a sweep's cases), :mod:`.sweep` (running them, on dask),
:mod:`.records` (their records), :mod:`.sweep_result` (the sweep's tables and figures),
:mod:`.cluster` (the dask client), :mod:`.restarts` (an answer pushed and solved again),
:mod:`.convergence` (the case on nested meshes, extrapolated).
"""

import sys
import types
from typing import TYPE_CHECKING

from shapeopt.lazy import lazy_names

if TYPE_CHECKING:  # what the lazy names below are, for type checkers and the API reference
    from .analyze import Analysis, analyze, closest_distance
    from .convergence import ConvergenceResult, Extrapolation, richardson, run_convergence
    from .free_states import clear_free_states
    from .grid import grid_cases
    from .model import gel_functional, network_energies, reference_ball
    from .outputs import FIGURES, OUTPUTS, write_outputs
    from .parameters import DEFAULT_MESH_SIZE, NETWORKS, ConfinementParameters
    from .pipeline import Case, run_case
    from .protocol import confinement_case, run_confinement, run_free
    from .record import RunRecord, StageResult, swelling_suppression
    from .results import ConfinementResult, FreeResult, mesh_statistics, package_versions
    from .solver import SolverSettings, confine, solve_equilibrium
    from .sweep import run_sweep
    from .sweep_result import GridSweepResult

# name -> the module defining it, imported on first use: the command line imports
# ``study.parameters`` (the defaults) to build its parser, which must not cost the whole
# study (numpy, scipy, the solvers)
_LAZY = {
    "Analysis": "analyze",
    "analyze": "analyze",
    "closest_distance": "analyze",
    "ConvergenceResult": "convergence",
    "Extrapolation": "convergence",
    "richardson": "convergence",
    "run_convergence": "convergence",
    "clear_free_states": "free_states",
    "grid_cases": "grid",
    "gel_functional": "model",
    "network_energies": "model",
    "reference_ball": "model",
    "FIGURES": "outputs",
    "OUTPUTS": "outputs",
    "write_outputs": "outputs",
    "DEFAULT_MESH_SIZE": "parameters",
    "NETWORKS": "parameters",
    "ConfinementParameters": "parameters",
    "Case": "pipeline",
    "run_case": "pipeline",
    "confinement_case": "protocol",
    "run_confinement": "protocol",
    "run_free": "protocol",
    "RunRecord": "record",
    "StageResult": "record",
    "swelling_suppression": "record",
    "ConfinementResult": "results",
    "FreeResult": "results",
    "mesh_statistics": "results",
    "package_versions": "results",
    "SolverSettings": "solver",
    "confine": "solver",
    "solve_equilibrium": "solver",
    "run_sweep": "sweep",
    "GridSweepResult": "sweep_result",
}

__all__ = [
    "DEFAULT_MESH_SIZE", "FIGURES", "ConfinementParameters", "StageResult", "RunRecord", "ConfinementResult",
    "FreeResult", "GridSweepResult", "swelling_suppression", "closest_distance", "mesh_statistics",
    "reference_ball", "gel_functional", "solve_equilibrium", "confine", "analyze",
    "write_outputs", "confinement_case", "run_confinement", "run_free", "run_sweep", "grid_cases",
    "clear_free_states", "package_versions", "OUTPUTS", "NETWORKS", "Analysis", "Case", "run_case",
    "SolverSettings", "network_energies", "run_convergence", "richardson", "ConvergenceResult", "Extrapolation",
]


class _StudyPackage(types.ModuleType):
    """The package's module type: ``analyze`` names both a submodule and its function, and
    importing the submodule sets the package's attribute to the module; the package keeps
    the function under that name (as the eager ``from .analyze import analyze`` did)."""

    def __setattr__(self, name, value):
        if name == "analyze" and isinstance(value, types.ModuleType):
            value = value.analyze
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _StudyPackage


__getattr__, __dir__ = lazy_names(globals(), {name: "." + module for name, module in _LAZY.items()})
