"""2D droplets: line tension at fixed area makes a circle; gravity presses one onto a wall.

The droplet is a triangulated disk (built here with Delaunay).  Its energy is the length of
the boundary (line tension); its area is held fixed.  From an ellipse it relaxes to the
regular polygon of the same area, whose perimeter is ``2 sqrt(N tan(pi / N) A)`` for ``N``
boundary edges.  With gravity and a one-sided constraint ``y >= floor`` on the vertices
(a ``Floor`` level set written below: a functional is a few lines) it becomes a sessile drop
that never crosses the floor.

Run: ``python examples/droplet2d.py`` (``--out DIR`` also writes ``DIR/droplet.png``)
"""

import argparse
from pathlib import Path

import numpy as np
from scipy.spatial import Delaunay

import shapeopt as so


def disk_mesh(radius=1.0, n_rings=4, n_boundary=24):
    """Triangulated disk: concentric rings of points, Delaunay-triangulated, counter-clockwise.

    The two outermost rings have the same number of points, so no triangle has all three
    vertices on the boundary (such a triangle would flatten when the drop meets a wall).
    """
    points = [np.zeros((1, 2))]
    for k in range(1, n_rings + 1):
        count = max(6, int(round(n_boundary * min(k, n_rings - 1) / max(n_rings - 1, 1))))
        t = 2 * np.pi * (np.arange(count) + 0.5 * (k % 2)) / count
        points.append(radius * k / n_rings * np.c_[np.cos(t), np.sin(t)])
    V = np.concatenate(points)
    tri = Delaunay(V).simplices
    X = V[tri]
    e1, e2 = X[:, 1] - X[:, 0], X[:, 2] - X[:, 0]
    signed = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    tri[signed < 0] = tri[signed < 0][:, ::-1]
    return so.Mesh(V, tri)


class Floor(so.Functional):
    """Grade-0 level set ``y - height`` (one value per vertex): ``>= 0`` keeps vertices above."""

    grade = 0

    def __init__(self, height=0.0):
        super().__init__()
        self.height = float(height)

    def element_gradients(self, el):
        grad = np.zeros_like(el.X)
        grad[:, 0, -1] = 1.0
        return el.X[:, 0, -1] - self.height, grad

    def element_hessians(self, el):
        return np.zeros(el.X.shape + el.X.shape[1:])


def polygon_perimeter(n_edges, area):
    """Perimeter of the regular ``n_edges``-gon of the given area."""
    return 2.0 * np.sqrt(n_edges * np.tan(np.pi / n_edges) * area)


def droplet(aspect=1.3, method="newton", iterations=300, gravity=0.0, floor=None, callback=None,
            n_rings=4, n_boundary=24, regularize=0.0, contact="barrier"):
    """Relax a droplet from an ellipse of the given aspect ratio.

    Returns ``(mesh, result)``.  ``floor``: a height for the one-sided wall ``y >= floor``.
    """
    mesh = disk_mesh(n_rings=n_rings, n_boundary=n_boundary)
    mesh.vertices = mesh.vertices * np.array([np.sqrt(aspect), 1 / np.sqrt(aspect)])
    boundary = so.Selection(mesh, boundary=True)
    prob = so.OptimizationProblem(mesh)
    prob.add_energy(so.Length(), boundary)
    if regularize:
        # keeps interior triangles well shaped when the boundary moves far (no Hessian: no newton)
        prob.add_energy(so.EquiElement(), prefactor=regularize)
    if gravity:
        # a liquid: its triangles are not material, so its density is per current area
        prob.add_energy(so.Gravity(density=1.0, g=gravity, per="current"))
    prob.add_constraint(so.Area())
    if floor is not None:
        prob.add_local_constraint(Floor(floor), onesided=True)
    opt = so.ShapeOptimizer(prob, mesh)
    opt.quiet = True
    opt.etol = 0.0  # no stop on the energy: the run ends when the force test (gtol) holds
    opt.gtol = 1e-9
    options = {"contact": contact} if method == "newton" else {}  # how Newton treats the floor
    result = opt.minimize(method, iterations, callback=callback, **options)
    return mesh, result


def plot(free, sessile, path, aspect=1.3, floor=-0.9):
    """Draw the drop relaxed from an ellipse of the given ``aspect`` (its start dashed) and
    the sessile drop on the floor ``y = floor``; save the PNG ``path`` and return it."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    start = disk_mesh().vertices * np.array([np.sqrt(aspect), 1 / np.sqrt(aspect)])

    def loop(mesh, V):  # the boundary vertices in order round the centroid (the drops are star-shaped)
        ids = mesh.boundary(0)
        c = V[ids] - V[ids].mean(axis=0)
        ids = ids[np.argsort(np.arctan2(c[:, 1], c[:, 0]))]
        return V[np.r_[ids, ids[:1]]]

    fig, axes = plt.subplots(1, 2, figsize=(8, 3.6))
    for ax, mesh, title in ((axes[0], free, "line tension at fixed area"),
                            (axes[1], sessile, "with gravity, on the floor y >= -0.9")):
        ax.triplot(mesh.vertices[:, 0], mesh.vertices[:, 1], mesh.cells(2), color="#2b5d8a", lw=0.6)
        ax.fill(*loop(mesh, mesh.vertices).T, color="#9ecae1", alpha=0.5, lw=0)
        ax.set_aspect("equal")
        ax.set_title(title, fontsize=10)
        ax.set_axis_off()
    axes[0].plot(*loop(free, start).T, "--", color="0.4", lw=1, label=f"start: ellipse, aspect {aspect:g}")
    axes[0].legend(fontsize=8, loc="lower center", bbox_to_anchor=(0.5, -0.15))
    x = sessile.vertices[:, 0]
    axes[1].plot([x.min() - 0.3, x.max() + 0.3], [floor, floor], color="0.2", lw=2)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path


def main(argv=None):
    parser = argparse.ArgumentParser(description="2D droplets: line tension, gravity and a floor.")
    parser.add_argument("--out", metavar="DIR", help="also write DIR/droplet.png")
    args = parser.parse_args(argv)
    free, result = droplet()
    boundary = so.Selection(free, boundary=True)
    n = boundary.count(1)
    perimeter = so.Length().total(free, boundary)
    print(f"circle: perimeter {perimeter:.6f}, regular {n}-gon {polygon_perimeter(n, so.Area().total(free)):.6f}")
    sessile, result = droplet(aspect=1.0, gravity=2.0, floor=-0.9)
    print(f"sessile drop: lowest y {sessile.vertices[:, 1].min():.3e} above the floor -0.9, {result}")
    if args.out:
        print("wrote", plot(free, sessile, Path(args.out) / "droplet.png"))


if __name__ == "__main__":
    main()
