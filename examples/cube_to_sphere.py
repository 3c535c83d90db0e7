"""A cube's surface with fixed enclosed volume relaxes to a sphere (a known-answer proof).

Minimizing the area of a closed surface at fixed enclosed volume ``V`` gives the sphere,
whose area is ``(36 pi V^2)^(1/3)``; the discrete optimum approaches it as the mesh is refined.

Run: ``python examples/cube_to_sphere.py`` (``--out DIR`` also writes ``DIR/cube_to_sphere.png``)
"""

import argparse
from pathlib import Path

import numpy as np

import shapeopt as so


def cube_surface(n=4):
    """Triangulated surface of the cube [-1, 1]^3, ``n`` x ``n`` squares per face, outward
    oriented, duplicate edge and corner vertices merged."""
    u = np.linspace(-1.0, 1.0, n + 1)
    U, W = np.meshgrid(u, u, indexing="ij")
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    quads = np.r_[np.c_[a, b, c], np.c_[a, c, d]]
    points, triangles = [], []
    for axis in range(3):
        e1, e2 = (axis + 1) % 3, (axis + 2) % 3
        for sign in (1.0, -1.0):
            P = np.zeros(((n + 1) ** 2, 3))
            P[:, axis] = sign
            P[:, e1], P[:, e2] = U.ravel(), W.ravel()
            tri = quads if sign > 0 else quads[:, ::-1]  # e1 x e2 = e_axis: flip on the far side
            triangles.append(tri + sum(len(p) for p in points))
            points.append(P)
    points = np.concatenate(points)
    unique, inverse = np.unique(np.round(points, 12), axis=0, return_inverse=True)
    return so.Mesh(unique, inverse.ravel()[np.concatenate(triangles)])


def sphere_area(volume):
    """Area of the sphere enclosing ``volume``."""
    return (36.0 * np.pi * volume**2) ** (1.0 / 3.0)


def relax_cube(n=4, method="newton", iterations=500, gtol=1e-9, stepsize=None, mesh=None):
    """Minimize area at fixed enclosed volume from the cube (or from ``mesh``, which is
    moved); returns ``(area, volume, result)``."""
    mesh = cube_surface(n) if mesh is None else mesh
    prob = so.OptimizationProblem(mesh)
    prob.add_energy(so.Area())
    prob.add_constraint(so.VolumeEnclosed())
    opt = so.ShapeOptimizer(prob, mesh)
    opt.quiet = True
    opt.etol = 0.0  # no stop on the energy: the run ends when the force test (gtol) holds
    opt.gtol = gtol
    if stepsize is not None:
        opt.stepsize = stepsize
    result = opt.minimize(method, iterations)
    return so.Area().total(mesh), so.VolumeEnclosed().total(mesh), result


def plot(cube, sphere, path):
    """Draw the cube's surface and the surface it relaxed to side by side; save the PNG
    ``path`` and return it."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(8, 4))
    for i, (mesh, title) in enumerate(((cube, f"cube, area {so.Area().total(cube):.4f}"),
                                       (sphere, f"relaxed, area {so.Area().total(sphere):.4f} "
                                                f"(sphere {sphere_area(so.VolumeEnclosed().total(sphere)):.4f})"))):
        ax = fig.add_subplot(1, 2, i + 1, projection="3d")
        x = mesh.vertices
        ax.plot_trisurf(x[:, 0], x[:, 1], x[:, 2], triangles=mesh.cells(2), color="#9ecae1", edgecolor="#2b5d8a",
                        linewidth=0.4)
        ax.set_box_aspect((1, 1, 1), zoom=1.2)
        ax.set_axis_off()
        ax.set_title(title, fontsize=10)
    fig.suptitle(f"area at fixed enclosed volume {so.VolumeEnclosed().total(sphere):.4f}", fontsize=10)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def main(argv=None):
    parser = argparse.ArgumentParser(description="A cube's surface at fixed enclosed volume relaxes to a sphere.")
    parser.add_argument("--out", metavar="DIR", help="also write DIR/cube_to_sphere.png (the n=8 cube)")
    args = parser.parse_args(argv)
    for n in (2, 4, 8):
        mesh = cube_surface(n)
        area, volume, result = relax_cube(n, mesh=mesh)
        print(
            f"n={n}: {result.iterations:3d} Newton iterations, area {area:.6f}, sphere {sphere_area(volume):.6f}, "
            f"excess {area / sphere_area(volume) - 1:.2e}"
        )
    if args.out:
        print("wrote", plot(cube_surface(8), mesh, Path(args.out) / "cube_to_sphere.png"))


if __name__ == "__main__":
    main()
