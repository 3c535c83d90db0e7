"""Ionic gels: free swelling against the bath's salt, with the ideal Donnan term.

A gel carrying ``f`` fixed charges per monomer swells further than a neutral one: its
counterions cannot leave (electroneutrality) and add an osmotic pressure
``Pi_ion = sqrt((f phi)^2 + (2 c_s)^2) - 2 c_s`` — ``f phi`` without salt, screened to
``(f phi)^2 / (4 c_s)`` in excess salt, where the neutral gel is recovered.  The curves are
the exact free-swelling equilibria (:func:`shapeopt_hydrogel.swelling_ratio`); one point per
network stiffness is checked against a mesh swelling freely under Newton.

Run: ``python examples/ionic_swelling.py`` (``--out DIR`` also writes ``DIR/ionic_swelling.png``)
"""

import argparse
from pathlib import Path

import numpy as np

import shapeopt as so
from shapeopt_hydrogel import Hydrogel
from shapeopt_hydrogel.thermodynamics import swelling_ratio

CHI, PHI_REF, PHI_INITIAL = 0.499, 0.0359465, 0.3


def ratio_curves(salts, charge_fractions=(0.0, 0.02, 0.05, 0.1), elastic=0.1):
    """``{f: swelling ratios over salts}`` of a homogeneous gel (exact equilibria)."""
    return {f: np.array([swelling_ratio(PHI_INITIAL, CHI, PHI_REF, elastic, charge_fraction=f, salt=s)
                         for s in salts]) for f in charge_fractions}


def mesh_swelling_ratio(charge_fraction, salt, elastic=0.1, h=0.5):
    """``V_f / V_i`` of a generated ball swelling freely under Newton (the independent check)."""
    reference = so.meshgen.ball(radius=1.0, h=h)
    gel = Hydrogel.flory_rehner(reference, chi=CHI, phi_initial=PHI_INITIAL, phi_ref=PHI_REF, elastic=elastic,
                                charge_fraction=charge_fraction, salt=salt)
    mesh = reference.copy()
    problem = so.OptimizationProblem(mesh)
    problem.add_energy(gel)
    optimizer = so.ShapeOptimizer(problem, mesh)
    optimizer.quiet = True
    optimizer.etol = 0.0
    result = optimizer.newton(200)
    return mesh.measures().sum() / reference.measures().sum(), result


def plot(salts, curves, path, elastic):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.2, 3.6), constrained_layout=True)
    for f, ratios in curves.items():
        ax.semilogx(salts, ratios, label="neutral" if f == 0 else f"f = {f:g}")
    ax.set_xlabel("bath salt concentration $c_s$ (per lattice site)")
    ax.set_ylabel("free swelling ratio $V_f / V_i$")
    ax.set_title(f"Ionic gel, Donnan term ($\\chi$ = {CHI}, elastic = {elastic:g}, $\\phi_i$ = {PHI_INITIAL})")
    ax.legend(frameon=False)
    fig.savefig(path, dpi=150)
    plt.close(fig)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--elastic", type=float, default=0.1, help="relative network stiffness (default 0.1)")
    parser.add_argument("--out", type=Path, help="write ionic_swelling.png into this directory")
    args = parser.parse_args(argv)
    salts = np.logspace(-6, 0, 25)
    curves = ratio_curves(salts, elastic=args.elastic)
    for f, ratios in curves.items():
        print(f"f = {f:<5g} r_sw at c_s = 1e-6: {ratios[0]:.4f}, at c_s = 1: {ratios[-1]:.4f}")
    f, salt = 0.05, 1e-3
    exact = swelling_ratio(PHI_INITIAL, CHI, PHI_REF, args.elastic, charge_fraction=f, salt=salt)
    meshed, result = mesh_swelling_ratio(f, salt, args.elastic)
    print(f"mesh check (f = {f}, c_s = {salt}): V_f/V_i = {meshed:.10f}, exact {exact:.10f}, "
          f"{'converged' if result.converged else 'NOT CONVERGED'} in {result.iterations} iterations")
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        plot(salts, curves, args.out / "ionic_swelling.png", args.elastic)
    return curves, meshed, exact


if __name__ == "__main__":
    main()
