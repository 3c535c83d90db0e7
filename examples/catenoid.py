"""A soap film between two coaxial rings relaxes to the catenoid (a known-answer proof).

Rings of radius ``R`` at ``z = -h`` and ``z = +h`` are fixed vertices; the film's area is
minimized from the cylinder.  The stable catenoid ``r(z) = a cosh(z / a)`` has
``a cosh(h / a) = R`` (the larger root) and area ``pi a (2 h + a sinh(2 h / a))``.

Run: ``python examples/catenoid.py`` (``--out DIR`` also writes ``DIR/catenoid.png``)
"""

import argparse
from pathlib import Path

import numpy as np
from scipy.optimize import brentq

import shapeopt as so


def cylinder(radius=1.0, half_height=0.5, n_theta=24, n_z=8):
    """Triangulated open cylinder; returns the mesh and the ids of the two ring vertices."""
    theta = np.linspace(0.0, 2 * np.pi, n_theta, endpoint=False)
    z = np.linspace(-half_height, half_height, n_z + 1)
    T, Z = np.meshgrid(theta, z, indexing="ij")
    V = np.c_[radius * np.cos(T.ravel()), radius * np.sin(T.ravel()), Z.ravel()]
    idx = np.arange(n_theta * (n_z + 1)).reshape(n_theta, n_z + 1)
    nxt = np.roll(idx, -1, axis=0)
    a, b, c, d = idx[:, :-1].ravel(), nxt[:, :-1].ravel(), nxt[:, 1:].ravel(), idx[:, 1:].ravel()
    tri = np.r_[np.c_[a, b, c], np.c_[a, c, d]]
    rings = np.r_[idx[:, 0], idx[:, -1]]
    return so.Mesh(V, tri), rings


def catenoid_area(radius=1.0, half_height=0.5):
    """Area of the stable catenoid spanning the two rings."""
    # a cosh(h/a) is convex in a with its minimum below h / 1.2; the stable root is above it
    f = lambda a: a * np.cosh(half_height / a) - radius
    a = brentq(f, half_height / 1.1997, radius)
    return np.pi * a * (2 * half_height + a * np.sinh(2 * half_height / a)), a


def soap_film(radius=1.0, half_height=0.5, n_theta=24, n_z=8, method="newton", iterations=200):
    """Relax the film; returns ``(area, result, mesh)``."""
    mesh, rings = cylinder(radius, half_height, n_theta, n_z)
    prob = so.OptimizationProblem(mesh)
    prob.add_energy(so.Area())
    prob.fix(rings)
    opt = so.ShapeOptimizer(prob, mesh)
    opt.quiet = True
    opt.etol = 0.0  # no stop on the energy: the run ends when the force test (gtol) holds
    opt.gtol = 1e-9
    result = opt.minimize(method, iterations)
    return so.Area().total(mesh), result, mesh


def plot(mesh, path, radius=1.0, half_height=0.5):
    """Draw the relaxed film ``mesh`` (left) and its vertices' radii against height beside the
    exact catenoid ``a cosh(z / a)`` (right); save the PNG ``path`` and return it."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    exact, a = catenoid_area(radius, half_height)
    x = mesh.vertices
    fig = plt.figure(figsize=(8, 3.8))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    ax.plot_trisurf(x[:, 0], x[:, 1], x[:, 2], triangles=mesh.cells(2), color="#9ecae1", edgecolor="#2b5d8a",
                    linewidth=0.3)
    ax.set_box_aspect((1, 1, half_height / radius), zoom=1.2)
    ax.set_axis_off()
    ax.set_title(f"soap film, {mesh.count(2)} triangles", fontsize=10)
    profile = fig.add_subplot(1, 2, 2)
    z = np.linspace(-half_height, half_height, 200)
    profile.plot(a * np.cosh(z / a), z, color="0.3", label=f"catenoid a cosh(z/a), a = {a:.4f}")
    profile.plot(np.hypot(x[:, 0], x[:, 1]), x[:, 2], ".", color="#b2182b", ms=3, label="film vertices")
    profile.set_xlabel("r")
    profile.set_ylabel("z")
    profile.set_title(f"area {so.Area().total(mesh):.5f}, catenoid {exact:.5f}", fontsize=10)
    profile.legend(fontsize=8)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def main(argv=None):
    parser = argparse.ArgumentParser(description="A soap film between two rings relaxes to the catenoid.")
    parser.add_argument("--out", metavar="DIR", help="also write DIR/catenoid.png (the 48x16 film)")
    args = parser.parse_args(argv)
    exact, a = catenoid_area()
    films = {}
    for n_theta, n_z in ((24, 8), (48, 16), (96, 32)):
        area, result, films[n_theta, n_z] = soap_film(n_theta=n_theta, n_z=n_z)
        print(f"{n_theta}x{n_z}: area {area:.6f} vs catenoid {exact:.6f} (neck a={a:.4f}); "
              f"relative difference {area / exact - 1:+.2e}, {result.iterations} Newton iterations")
    if args.out:
        print("wrote", plot(films[48, 16], Path(args.out) / "catenoid.png"))


if __name__ == "__main__":
    main()
