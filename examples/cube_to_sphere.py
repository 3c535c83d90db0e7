"""A cube's surface with fixed enclosed volume relaxes to a sphere (a known-answer proof).

Minimizing the area of a closed surface at fixed enclosed volume ``V`` gives the sphere,
whose area is ``(36 pi V^2)^(1/3)``; the discrete optimum approaches it as the mesh is refined.

Run: ``python examples/cube_to_sphere.py``
"""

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


def relax_cube(n=4, method="newton", iterations=500, gtol=1e-9, stepsize=None):
    """Minimize area at fixed enclosed volume from the cube; returns ``(area, volume, result)``."""
    mesh = cube_surface(n)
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


def main():
    for n in (2, 4, 8):
        area, volume, result = relax_cube(n)
        print(
            f"n={n}: {result.iterations:3d} Newton iterations, area {area:.6f}, sphere {sphere_area(volume):.6f}, "
            f"excess {area / sphere_area(volume) - 1:.2e}"
        )


if __name__ == "__main__":
    main()
