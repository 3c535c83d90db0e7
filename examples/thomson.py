"""The Thomson problem: N unit charges on the unit sphere (a known-answer proof).

Energy: ``PairwisePotential(1/r)`` over all vertex pairs; each vertex is held on the sphere
by a local constraint ``ScalarPotential(|x|^2 - 1) == 0``.  The minimum energies are
tabulated (N=12: 49.165253058, the icosahedron; N=32: 412.261274651).

Run: ``python examples/thomson.py 32`` (``--out DIR`` also writes ``DIR/thomson.png``)
"""

import argparse
from pathlib import Path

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


def plot(mesh, path, energy=None):
    """Draw the charges of ``mesh`` on the unit sphere with their convex hull (the
    polyhedron whose vertices they are) and save the PNG ``path``; returns the path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from scipy.spatial import ConvexHull

    x = mesh.vertices
    hull = ConvexHull(x)
    fig = plt.figure(figsize=(4.5, 4.5))
    ax = fig.add_subplot(projection="3d")
    ax.plot_trisurf(x[:, 0], x[:, 1], x[:, 2], triangles=hull.simplices, color="#9ecae1", edgecolor="#2b5d8a",
                    linewidth=0.6)
    elev, azim = np.radians(ax.elev), np.radians(ax.azim)
    front = x @ [np.cos(elev) * np.cos(azim), np.cos(elev) * np.sin(azim), np.sin(elev)] > 0  # the charges in view
    ax.scatter(*x[front].T, color="#b2182b", s=18, depthshade=False)
    ax.set_box_aspect((1, 1, 1), zoom=1.3)
    ax.set_axis_off()
    title = f"Thomson problem, N = {len(x)}"
    ax.set_title(title if energy is None else f"{title}: E = {energy:.6f}", fontsize=10)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path


def main(argv=None):
    parser = argparse.ArgumentParser(description="The Thomson problem: N unit charges on the unit sphere.")
    parser.add_argument("n", nargs="?", type=int, default=12, help="number of charges (default 12)")
    parser.add_argument("--out", metavar="DIR", help="also write DIR/thomson.png")
    args = parser.parse_args(argv)
    energy, result, mesh = thomson(args.n)
    known = KNOWN_MINIMA.get(args.n)
    print(f"N={args.n}: energy {energy:.9f}" + (f" (known minimum {known:.9f})" if known else ""))
    print(result)
    if args.out:
        print("wrote", plot(mesh, Path(args.out) / "thomson.png", energy))


if __name__ == "__main__":
    main()
