"""The Thomson problem: N unit charges on the unit sphere (a known-answer proof).

Energy: ``PairwisePotential(1/r)`` over all vertex pairs; each vertex is held on the sphere
by a local constraint ``ScalarPotential(|x|^2 - 1) == 0``.  The minimum energies are
tabulated (N=12: 49.165253058, the icosahedron; N=32: 412.261274651).

Run: ``python examples/thomson.py 32``
"""

import sys

import numpy as np

import shapeopt as so

KNOWN_MINIMA = {12: 49.165253058, 32: 412.261274651}


def plugin_potentials():
    """``(pair energy, sphere level set)`` from the hydrogel plugin."""
    from shapeopt_hydrogel.potentials import PairwisePotential, ScalarPotential

    pair = PairwisePotential(lambda r: 1.0 / r, lambda r: -1.0 / r**2)
    shell = ScalarPotential(lambda x: np.sum(x * x, axis=1) - 1.0, lambda x: 2.0 * x)
    return pair, shell


def random_start(n, seed=0):
    """``n`` random points on the unit sphere as a point-cloud mesh."""
    x = np.random.default_rng(seed).normal(size=(n, 3))
    return so.Mesh(x / np.linalg.norm(x, axis=1, keepdims=True))


def thomson(n=12, seed=0, method="newton", iterations=500, potentials=None, gtol=1e-9):
    """Minimize the Thomson energy of ``n`` charges from a seeded random start.

    Returns ``(energy, result, mesh)``.
    """
    pair, shell = plugin_potentials() if potentials is None else potentials
    mesh = random_start(n, seed)
    prob = so.OptimizationProblem(mesh)
    prob.add_energy(pair)
    prob.add_local_constraint(shell)
    opt = so.ShapeOptimizer(prob, mesh)
    opt.quiet = True
    opt.etol = 0.0  # no stop on the energy: the run ends when the force test (gtol) holds
    opt.gtol = gtol
    # a few fixed steps first (as the paper does) take the random start off its worst overlaps
    opt.stepsize = 0.01 / np.sqrt(n)
    opt.relax(5)
    result = opt.minimize(method, iterations)
    return result.energy, result, mesh


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    n = int(argv[0]) if argv else 12
    energy, result, _ = thomson(n)
    known = KNOWN_MINIMA.get(n)
    print(f"N={n}: energy {energy:.9f}" + (f" (known minimum {known:.9f})" if known else ""))
    print(result)


if __name__ == "__main__":
    main()
