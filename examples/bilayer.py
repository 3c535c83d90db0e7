"""A swelling bilayer bends towards its less swollen layer.

A 2D strip of gel in two layers: the top one starts with more polymer (``phi0`` a Field by
layer), so it swells more; the Hydrogel energy alone has no shear stiffness, so
``LinearElasticity`` (on the strip uniformly swollen by the mean layer's ratio) supplies it.
Newton finds the bent equilibrium; its curvature is measured on the interface.  At small
mismatch it is Timoshenko's bimetal curvature (the proof in tests/hydrogel/test_proofs.py,
to 1-2 %); here the mismatch is large enough to see.

Run: ``python examples/bilayer.py`` (``--out DIR`` also writes ``DIR/bilayer.png``)
"""

import argparse
from pathlib import Path

import numpy as np

import shapeopt as so
from shapeopt_hydrogel import Hydrogel
from shapeopt_hydrogel.thermodynamics import swelling_ratio

PAPER = dict(a=0.0, b=1.0, c=0.499, d=-1.0, phiref=0.0359465)


def bend(mismatch=0.3, h=0.125, length=8.0, thickness=1.0, modulus=0.1, nu=0.3, phi_bottom=0.3):
    """``(reference, mesh, top, curvature, result)`` of the strip whose top layer starts with
    ``(1 + mismatch)`` times the bottom's polymer fraction."""
    t = thickness / 2
    reference = so.meshgen.box([-length / 2, -t], [length / 2, t], h)
    top = reference.vertices[reference.cells(2)].mean(axis=1)[:, 1] > 0
    phi_top = phi_bottom * (1 + mismatch)
    gel = Hydrogel(reference, phi0=so.Field(reference, np.where(top, phi_top, phi_bottom), grade=2), **PAPER)
    stretch = np.sqrt(swelling_ratio(0.5 * (phi_bottom + phi_top)))
    elastic_reference = reference.with_vertices(reference.vertices * stretch)
    mesh = elastic_reference.copy()
    problem = so.OptimizationProblem(mesh)
    problem.add_energy(gel)
    problem.add_energy(so.LinearElasticity(elastic_reference, nu), prefactor=modulus)
    optimizer = so.ShapeOptimizer(problem, mesh)
    optimizer.quiet = True
    optimizer.etol = 0.0
    result = optimizer.newton(200)
    # the interface (reference y = 0) over the central half: an algebraic circle fit
    V0 = reference.vertices
    X = mesh.vertices[(np.abs(V0[:, 1]) < 1e-12) & (np.abs(V0[:, 0]) < length / 4)]
    cx, cy, k = np.linalg.lstsq(np.c_[2 * X, np.ones(len(X))], (X**2).sum(axis=1), rcond=None)[0]
    curvature = np.sign(X[:, 1].mean() - cy) / np.sqrt(k + cx**2 + cy**2)  # > 0: the top is convex
    return reference, mesh, top, float(curvature), result


def plot(reference, mesh, top, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import PolyCollection

    fig, ax = plt.subplots(figsize=(6.4, 3.2), constrained_layout=True)
    colors = np.where(top, "#c0392b", "#2e86c1")
    ax.add_collection(PolyCollection(reference.vertices[reference.cells(2)], facecolors="none", edgecolors="0.6",
                                     linewidths=0.3))  # the unswollen strip, outlined
    ax.add_collection(PolyCollection(mesh.vertices[mesh.cells(2)], facecolors=colors, edgecolors="none"))
    ax.autoscale()
    ax.set_aspect("equal")
    ax.set_title("A swelling bilayer (red: the layer that swells more; grey: before)")
    ax.set_axis_off()
    fig.savefig(path, dpi=150)
    plt.close(fig)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mismatch", type=float, default=0.3, help="top layer's extra polymer fraction (0.3)")
    parser.add_argument("--out", type=Path, help="write bilayer.png into this directory")
    args = parser.parse_args(argv)
    reference, mesh, top, curvature, result = bend(args.mismatch)
    status = "converged" if result.converged else "NOT CONVERGED"
    print(f"mismatch {args.mismatch:g}: interface curvature {curvature:.4f} ({status}, {result.iterations} iterations)")
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        plot(reference, mesh, top, args.out / "bilayer.png")
    return curvature, result


if __name__ == "__main__":
    main()
