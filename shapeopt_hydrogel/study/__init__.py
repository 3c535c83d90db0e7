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
``c(N_b)`` (the paper's Fig. 3G) with the free equilibrium computed once.

The modules, one concept each: :mod:`.parameters` (``ConfinementParameters``, the one source
of defaults), :mod:`.model` (the gel the parameters describe), :mod:`.solver` (one
equilibrium stage), :mod:`.analyze` (the measurements), :mod:`.pipeline` (the ``Case`` and
the one pipeline), :mod:`.protocol` (the runs above), :mod:`.results` (what they return),
:mod:`.outputs` (the files they write), :mod:`.execution` (the sweep's process pool),
:mod:`.convergence` (the case on nested meshes, extrapolated).
"""

from .analyze import analyze, closest_distance, swelling_suppression
from .convergence import ConvergenceResult, Extrapolation, richardson, run_convergence
from .model import gel_functional, network_energies, reference_ball
from .outputs import FIGURES, OUTPUTS, plot_sweep, write_outputs
from .parameters import DEFAULT_MESH_SIZE, NETWORKS, ConfinementParameters
from .pipeline import Case, run_case
from .protocol import confinement_case, run_confinement, run_free, run_sweep
from .results import (
    Analysis,
    ConfinementResult,
    FreeResult,
    StageResult,
    SweepResult,
    mesh_statistics,
    package_versions,
)
from .solver import SolverSettings, confine, solve_equilibrium

__all__ = [
    "DEFAULT_MESH_SIZE", "FIGURES", "ConfinementParameters", "StageResult", "ConfinementResult",
    "FreeResult", "SweepResult", "swelling_suppression", "closest_distance", "mesh_statistics",
    "reference_ball", "gel_functional", "solve_equilibrium", "confine", "analyze",
    "write_outputs", "confinement_case", "run_confinement", "run_free", "run_sweep", "package_versions",
    "OUTPUTS", "NETWORKS", "Analysis", "Case", "run_case", "SolverSettings", "network_energies", "plot_sweep",
    "run_convergence", "richardson", "ConvergenceResult", "Extrapolation",
]
