"""A soap film between two coaxial rings relaxes to the catenoid (a known-answer proof).

Rings of radius ``R`` at ``z = -h`` and ``z = +h`` are fixed vertices; the film's area is
minimized from the cylinder.  The stable catenoid ``r(z) = a cosh(z / a)`` has
``a cosh(h / a) = R`` (the larger root) and area ``pi a (2 h + a sinh(2 h / a))``.

Run: ``python examples/catenoid.py``
"""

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


def main():
    exact, a = catenoid_area()
    for n_theta, n_z in ((24, 8), (48, 16), (96, 32)):
        area, result, _ = soap_film(n_theta=n_theta, n_z=n_z)
        print(f"{n_theta}x{n_z}: area {area:.6f} vs catenoid {exact:.6f} (neck a={a:.4f}); "
              f"relative difference {area / exact - 1:+.2e}, {result.iterations} Newton iterations")


if __name__ == "__main__":
    main()
