"""check_geometry on a ball with beads on its surface: the vectorized check vs a plain loop
over the same (bead, face) pairs, and the cost of finding a fresh mesh's boundary.

    python benchmarks/bench_geometry.py [--h 0.105] [--surface-h 0.1] [--beads 120] [--radius 0.3]

The loop computes the same exact bead-face distances one pair at a time in Python (the
pairs from the same KD-tree query), so the ratio is that of the kernels.  Target: 30k
tetrahedra, 3k boundary faces and 120 beads well under a second.
"""

import argparse
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))

import shapeopt as so  # noqa: E402
from _meshes import best_time  # noqa: E402
from shapeopt_hydrogel import Beads  # noqa: E402
from shapeopt_hydrogel.analysis import check_geometry  # noqa: E402


def closest_on_segment(p, a, b):
    ab = b - a
    t = float(np.dot(p - a, ab) / np.dot(ab, ab)) if np.dot(ab, ab) > 0 else 0.0
    return a + min(max(t, 0.0), 1.0) * ab


def closest_on_triangle(p, a, b, c):
    ab, ac, ap = b - a, c - a, p - a
    d00, d01, d11 = np.dot(ab, ab), np.dot(ab, ac), np.dot(ac, ac)
    d20, d21 = np.dot(ap, ab), np.dot(ap, ac)
    den = d00 * d11 - d01 * d01
    if den > 1e-14 * d00 * d11:
        v, w = (d11 * d20 - d01 * d21) / den, (d00 * d21 - d01 * d20) / den
        if v >= 0 and w >= 0 and v + w <= 1:
            return a + v * ab + w * ac
    return min((closest_on_segment(p, a, b), closest_on_segment(p, b, c), closest_on_segment(p, c, a)),
               key=lambda q: float(np.dot(q - p, q - p)))


def loop_depths(mesh, centers, radius):
    """Reference: the deepest face of each bead, one (bead, face) pair at a time."""
    from scipy.spatial import cKDTree

    F = mesh.cells(2)[mesh.boundary(2)]
    X = mesh.vertices[F]
    centroids = X.mean(axis=1)
    reach = float(np.linalg.norm(X - centroids[:, None], axis=2).max())
    pairs = cKDTree(centers).sparse_distance_matrix(cKDTree(centroids), radius + 2 * reach, output_type="ndarray")
    deepest = np.full(len(centers), -np.inf)
    for b, f in zip(pairs["i"], pairs["j"]):
        q = closest_on_triangle(centers[b], *X[f])
        deepest[b] = max(deepest[b], radius - float(np.linalg.norm(q - centers[b])))
    return deepest, len(pairs)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--h", type=float, default=0.105)
    ap.add_argument("--surface-h", type=float, default=0.1)
    ap.add_argument("--beads", type=int, default=120)
    ap.add_argument("--radius", type=float, default=0.3)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args(argv)

    mesh = so.meshgen.ball(1.0, h=args.h, surface_h=args.surface_h)
    d = np.random.default_rng(0).normal(size=(args.beads, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    centers = d * (1.0 + args.radius - 0.01)  # pressed 0.01 into the sphere
    beads = Beads(centers, args.radius)
    reference = mesh.copy()

    fresh = so.Mesh(mesh.vertices, mesh.cells(3))  # nothing derived from its topology yet
    topology = best_time(lambda: so.Mesh(mesh.vertices, mesh.cells(3)).boundary(2), args.repeat)
    t = time.perf_counter()
    report = check_geometry(fresh, [beads], reference=reference)
    cold = time.perf_counter() - t
    warm = best_time(lambda: check_geometry(mesh, [beads], reference=reference), args.repeat)
    t = time.perf_counter()
    deepest, n_pairs = loop_depths(mesh, centers, args.radius)
    loop = time.perf_counter() - t
    ours = np.array([c.depth for c in report.obstacles], dtype=float)
    assert np.allclose(ours, deepest, rtol=0, atol=1e-12), "the loop and the vectorized check disagree"

    print(f"mesh: {mesh.count(3)} tetrahedra, {report.faces_checked} boundary faces, {args.beads} beads "
          f"of radius {args.radius} ({n_pairs} bead-face pairs)")
    print(f"{'':>34s} {'seconds':>9s}")
    print(f"{'check_geometry, boundary known':>34s} {warm:>9.4f}")
    print(f"{'check_geometry, first call':>34s} {cold:>9.4f}   (fresh mesh: its boundary found too)")
    print(f"{'the boundary of a fresh mesh':>34s} {topology:>9.4f}   (once per topology)")
    print(f"{'plain loop over the pairs':>34s} {loop:>9.4f}   ({loop / warm:.0f}x the check)")


if __name__ == "__main__":
    main()
