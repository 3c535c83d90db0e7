"""Throughput of the Hydrogel kernels: vectorized vs a per-element Python loop.

    python benchmarks/bench_hydrogel.py [--sizes 1e4 1e5 1e6] [--repeat 3] [--retain-memory]

For each mesh size (jittered cube grids of tetrahedra, mixed orientations) it times
``total``, ``value_and_gradient``, ``hessian`` (the exact Hessian assembled into its sparse
matrix: the packed kernel and the symmetric scatter) and all three, of the paper's gel
(phi0 = 0.3, evaluated at a 1.2x scaled state), and prints tetrahedra per second.  The per-element loop reference
(value + gradient, the formula written out per tetrahedron) runs on the smallest size in the
same run and is checked against the vectorized result.  Targets (issue 4): value+gradient
>= 3 M tetrahedra/s at 10^6 (Morpho's C code: 4.3 M/s gradient, 7.2 M/s total; see
shared/data/README.md); Hessian assembly >= 1 M tetrahedra/s (issue 10).
"""

import argparse
import math
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))

from _meshes import best_time, cube_grid  # noqa: E402

from shapeopt_hydrogel import Hydrogel  # noqa: E402

PARAMS = dict(a=0.0, b=1.0, c=0.499, d=-1.0, phiref=0.0359465, phi0=0.3)


def loop_value_and_gradient(reference, mesh, a, b, c, d, phiref, phi0):
    """Reference: DESIGN.md's energy and P dV/dx, one tetrahedron at a time."""
    V, T = mesh.vertices, mesh.cells(3)
    R = reference.vertices
    grad = np.zeros_like(V)
    total = 0.0
    for tet in T:
        r0, r1, r2, r3 = R[tet]
        V0 = abs(float(np.dot(r1 - r0, np.cross(r2 - r0, r3 - r0)))) / 6.0
        x0, x1, x2, x3 = V[tet]
        e1, e2, e3 = x1 - x0, x2 - x0, x3 - x0
        det = float(np.dot(e1, np.cross(e2, e3)))
        vol = abs(det) / 6.0
        phi = phi0 * V0 / vol
        mix = a * phi * math.log(phi) + b * (1 - phi) * math.log(1 - phi) + c * phi * (1 - phi)
        total += mix * vol + d * (math.log(phiref / phi) / 3 - (phiref / phi) ** (2 / 3) + 1) * V0
        P = (-a * phi + b * (phi + math.log(1 - phi)) + c * phi * phi
             + (d / phi0) * (phi / 3 - (2 / 3) * phiref ** (2 / 3) * phi ** (1 / 3)))
        s = P * math.copysign(1.0, det) / 6.0
        g1, g2, g3 = s * np.cross(e2, e3), s * np.cross(e3, e1), s * np.cross(e1, e2)
        grad[tet[1]] += g1
        grad[tet[2]] += g2
        grad[tet[3]] += g3
        grad[tet[0]] -= g1 + g2 + g3
    return total, grad


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=float, nargs="+", default=[1e4, 1e5, 1e6])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--hessian-max", type=float, default=1e6, help="skip the Hessian above this size")
    parser.add_argument("--retain-memory", action="store_true",
                        help="keep freed memory in the process, as the hydrogel command does "
                             "(shapeopt.optimize.retain_freed_memory)")
    args = parser.parse_args(argv)
    if args.retain_memory:
        from shapeopt.optimize import retain_freed_memory

        retain_freed_memory()
    rows, loop_rate = [], None
    for i, size in enumerate(sorted(args.sizes)):
        ref = cube_grid(int(size), seed=i)
        n = ref.count(3)
        mesh = ref.with_vertices(ref.vertices * 1.2)
        gel = Hydrogel(ref, **PARAMS)
        gel.value_and_gradient(mesh)  # warm the topology caches
        cases = [("total", lambda: gel.total(mesh)), ("value+gradient", lambda: gel.value_and_gradient(mesh))]
        if n <= args.hessian_max:
            cases.append(("Hessian", lambda: gel.hessian(mesh)))
            cases.append(("value+gradient+Hessian", lambda: (gel.value_and_gradient(mesh), gel.hessian(mesh))))
        if i == 0:
            t_loop = best_time(lambda: loop_value_and_gradient(ref, mesh, **PARAMS), 1)
            loop_rate = n / t_loop
            ref_total, ref_grad = loop_value_and_gradient(ref, mesh, **PARAMS)
            total, grad = gel.value_and_gradient(mesh)
            assert abs(total - ref_total) <= 1e-9 * abs(ref_total), (total, ref_total)
            assert np.allclose(grad, ref_grad, rtol=1e-9, atol=1e-12 * np.abs(ref_grad).max())
        for name, fn in cases:
            t = best_time(fn, args.repeat)
            rows.append((name, n, t, n / t))
    print(f"{'method':>24s} {'tetrahedra':>11s} {'seconds':>9s} {'tets/s':>10s} {'vs loop':>9s}")
    for name, n, t, rate in rows:
        ratio = f"{rate / loop_rate:8.0f}x" if name == "value+gradient" else " " * 9
        print(f"{name:>24s} {n:>11d} {t:>9.4f} {rate / 1e6:>8.2f} M {ratio}")
    print(f"(per-element Python loop, value+gradient, on {rows[0][1]} tetrahedra: {loop_rate / 1e3:.1f} k tets/s; "
          "target value+gradient >= 3 M tets/s at 10^6)")


if __name__ == "__main__":
    main()
