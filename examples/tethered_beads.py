"""Swelling suppression against the stiffness of the beads' tethers (a finite confinement).

The study's case (20 beads of radius 0.7 on the gel, r_sw = 3, the neo-Hookean network),
first with fixed beads, then with every bead tethered to its place by ``K/2 |c - c0|^2`` for
a range of ``K``, each solve started from the fixed beads' equilibrium.  Stiff tethers give
the fixed beads' ``c``; soft ones let the gel push the beads out and swell more.  Printed per
``K``: ``c``, the mean bead displacement, and the mean confinement pressure on the beads (the
tether force over the gel's contact area, in units of ``k_B T / nu_s``).

Run: ``python examples/tethered_beads.py`` (``--out DIR`` also writes ``DIR/tethered_beads.png``;
``--quality default`` for the study's default mesh, slower)
"""

import argparse
from pathlib import Path

import numpy as np

import shapeopt as so
from shapeopt_hydrogel.beads import place_beads
from shapeopt_hydrogel.movable_beads import TetheredBeads
from shapeopt_hydrogel.obstacles import Beads
from shapeopt_hydrogel.study.model import gel_functional, network_energies, reference_ball
from shapeopt_hydrogel.study.parameters import ConfinementParameters

STIFFNESSES = (1e3, 10.0, 1.0, 0.3, 0.1, 0.03)


def suppression(V, V_i, V_free):
    """The paper's ``c = (dV_free - dV) / dV_free`` in percent."""
    return 100.0 * (V_free - V) / (V_free - V_i)


def solve(problem, mesh, iterations=500):
    optimizer = so.ShapeOptimizer(problem, mesh)
    optimizer.quiet = True
    optimizer.etol = 0.0
    return optimizer.newton(iterations)


def confined_problem(reference, gel, extra, start):
    mesh = reference.with_vertices(start)
    problem = so.OptimizationProblem(mesh)
    problem.add_energy(gel)
    for functional, prefactor in extra:
        problem.add_energy(functional, prefactor=prefactor)
    return mesh, problem, so.Selection(mesh, boundary=True)


def run(quality="draft", stiffnesses=STIFFNESSES, beads=20, bead_radius=0.7, seed=0):
    """``(rows, c_fixed)``: per stiffness ``(K, c, mean |displacement|, mean pressure,
    converged)``, and the fixed beads' ``c``."""
    params = ConfinementParameters.preset(quality, beads=beads, bead_radius=bead_radius, seed=seed)
    centers = place_beads(params.beads, params.bead_radius, params.gel_radius, seed=params.seed)
    reference = reference_ball(params, bead_centers=centers)
    gel = gel_functional(reference, params)
    extra = network_energies(gel, params)
    V_i = reference.measures().sum()
    V_free = V_i * params.swelling_ratio  # free swelling reaches V_i r_sw exactly

    mesh, problem, boundary = confined_problem(reference, gel, extra, reference.vertices)
    problem.add_constraint(Beads(centers, params.bead_radius).constraint(boundary))
    fixed = solve(problem, mesh)
    c_fixed = suppression(mesh.measures().sum(), V_i, V_free)
    rows = []
    for K in stiffnesses:
        tethered_mesh, problem, boundary = confined_problem(reference, gel, extra, mesh.vertices)
        tethered = TetheredBeads(centers, params.bead_radius, K)
        tethered.add_to(problem, boundary)
        result = solve(problem, tethered_mesh)
        c = suppression(tethered_mesh.measures().sum(), V_i, V_free)
        moved = float(np.linalg.norm(tethered.displacements(), axis=1).mean())
        pressure = float(np.nanmean(tethered.pressures(tethered_mesh, boundary)))
        rows.append((K, c, moved, pressure, result.converged))
    return rows, c_fixed, fixed.converged


def plot(rows, c_fixed, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    K = np.array([r[0] for r in rows])
    c = np.array([r[1] for r in rows])
    fig, ax = plt.subplots(figsize=(5.2, 3.6), constrained_layout=True)
    ax.semilogx(K, c, "o-", label="tethered beads")
    ax.axhline(c_fixed, color="grey", ls="--", label=f"fixed beads ({c_fixed:.1f} %)")
    ax.set_xlabel("tether stiffness $K$ (energy / length$^2$, the gel's units)")
    ax.set_ylabel("swelling suppression $c$ (%)")
    ax.set_title("Finite confinement: 20 beads, $R_b$ = 0.7, $r_{sw}$ = 3")
    ax.legend(frameon=False)
    fig.savefig(path, dpi=150)
    plt.close(fig)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quality", default="draft", choices=("draft", "default", "publication"))
    parser.add_argument("--stiffness", type=float, nargs="+", default=list(STIFFNESSES), metavar="K")
    parser.add_argument("--out", type=Path, help="write tethered_beads.png into this directory")
    args = parser.parse_args(argv)
    rows, c_fixed, converged = run(args.quality, args.stiffness)
    print(f"fixed beads: c = {c_fixed:.2f} %{'' if converged else ' (NOT CONVERGED)'}")
    print(f"{'K':>8} {'c (%)':>8} {'|c - c0| mean':>14} {'pressure':>10}")
    for K, c, moved, pressure, ok in rows:
        print(f"{K:>8g} {c:>8.2f} {moved:>14.3g} {pressure:>10.3g}{'' if ok else '  NOT CONVERGED'}")
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        plot(rows, c_fixed, args.out / "tethered_beads.png")
    return rows, c_fixed


if __name__ == "__main__":
    main()
