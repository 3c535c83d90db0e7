"""Throughput of Volume and Area value+gradient: vectorized kernels vs a per-element loop.

    python benchmarks/bench_functionals.py [--sizes 1e4 1e5 1e6]

Prints elements per second for each size and the ratio to a plain Python loop over elements
(measured on the smallest size only, since it is slow).  Target (issue 2): >= 5 M tetrahedra
per second for Volume value+gradient at 10^6 on one core.
"""

import argparse
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))

import shapeopt as so  # noqa: E402
from _meshes import best_time, cube_grid  # noqa: E402


def loop_volume_gradient(mesh):
    """Reference: the same volume and gradient, one element at a time in Python."""
    V, T = mesh.vertices, mesh.cells(3)
    grad = np.zeros_like(V)
    total = 0.0
    for tet in T:
        x0, x1, x2, x3 = V[tet]
        e1, e2, e3 = x1 - x0, x2 - x0, x3 - x0
        det = float(np.dot(e1, np.cross(e2, e3)))
        s = np.sign(det) / 6.0
        total += abs(det) / 6.0
        g1, g2, g3 = s * np.cross(e2, e3), s * np.cross(e3, e1), s * np.cross(e1, e2)
        grad[tet[1]] += g1
        grad[tet[2]] += g2
        grad[tet[3]] += g3
        grad[tet[0]] -= g1 + g2 + g3
    return total, grad


def loop_area_gradient(mesh):
    V, F = mesh.vertices, mesh.cells(2)
    grad = np.zeros_like(V)
    total = 0.0
    for tri in F:
        x0, x1, x2 = V[tri]
        c = np.cross(x1 - x0, x2 - x0)
        norm = float(np.linalg.norm(c))
        total += 0.5 * norm
        n = c / norm
        grad[tri[0]] += 0.5 * np.cross(n, x2 - x1)
        grad[tri[1]] += 0.5 * np.cross(n, x0 - x2)
        grad[tri[2]] += 0.5 * np.cross(n, x1 - x0)
    return total, grad


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=float, nargs="+", default=[1e4, 1e5, 1e6])
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args(argv)
    rows = []
    loop_rates = {}
    for i, size in enumerate(sorted(args.sizes)):
        mesh = cube_grid(int(size))
        mesh.add_grade(2)
        cases = [("Volume", so.Volume(), 3, loop_volume_gradient), ("Area", so.Area(), 2, loop_area_gradient)]
        for name, f, grade, loop in cases:
            n = mesh.count(grade)
            f.value_and_gradient(mesh)  # warm the topology caches
            t = best_time(lambda: f.value_and_gradient(mesh), args.repeat)
            rate = n / t
            if i == 0:
                t_loop = best_time(lambda: loop(mesh), 1)
                loop_rates[name] = n / t_loop
                ref_total, ref_grad = loop(mesh)
                total, grad = f.value_and_gradient(mesh)
                assert abs(total - ref_total) <= 1e-9 * abs(ref_total) and np.allclose(grad, ref_grad)
            rows.append((name, n, t, rate, rate / loop_rates[name]))
    print(f"{'functional':>10s} {'elements':>10s} {'seconds':>10s} {'elements/s':>12s} {'vs loop':>9s}")
    for name, n, t, rate, ratio in rows:
        print(f"{name:>10s} {n:>10d} {t:>10.4f} {rate / 1e6:>10.2f} M {ratio:>8.0f}x")
    print(f"(loop reference measured on the smallest size: Volume {loop_rates['Volume'] / 1e3:.1f} k/s, "
          f"Area {loop_rates['Area'] / 1e3:.1f} k/s)")


if __name__ == "__main__":
    main()
