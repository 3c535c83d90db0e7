"""Tetrahedral meshers of the unit ball side by side: element quality, speed, size.

    python benchmarks/bench_meshers.py [--h 0.2 0.1]

``so.meshgen.ball`` against gmsh (OpenCASCADE sphere, ``Mesh.Optimize``) and TetGen (its
quality mode, on the surface ``so.meshgen.sphere`` makes), where those wheels are installed
(``pip install gmsh tetgen``; neither is a dependency of shapeopt).  Each mesh is reported by
its tetrahedra, wall time, minimum dihedral angle, minimum and mean normalized radius ratio
and the volume error against 4 pi / 3.
"""

import argparse
import time

import numpy as np

import shapeopt as so
from shapeopt.meshgen.tetrahedralize import orient_positive


def report(label, V, T, seconds):
    mesh = so.Mesh(V, orient_positive(np.asarray(V, float), np.asarray(T, dtype=np.int64)))
    q = so.meshgen.quality(mesh)
    err = so.Volume().total(mesh) / (4 / 3 * np.pi) - 1
    print(f"{label:>22} {mesh.count(3):>8} {seconds:8.2f} {q.min_angle:9.1f} {q.min_radius_ratio:8.3f} "
          f"{q.mean_radius_ratio:8.3f} {err:+10.2e}", flush=True)


def shapeopt_ball(h):
    t = time.perf_counter()
    b = so.meshgen.ball(1.0, h=h)
    return b.vertices, b.cells(3), time.perf_counter() - t


def gmsh_ball(h):
    import gmsh

    gmsh.initialize()
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        t = time.perf_counter()
        gmsh.model.occ.addSphere(0, 0, 0, 1.0)
        gmsh.model.occ.synchronize()
        gmsh.option.setNumber("Mesh.MeshSizeMax", h)
        gmsh.option.setNumber("Mesh.MeshSizeMin", h)
        gmsh.option.setNumber("Mesh.Optimize", 1)
        gmsh.model.mesh.generate(3)
        tags, xyz, _ = gmsh.model.mesh.getNodes()
        _, _, nodes = gmsh.model.mesh.getElements(3)
        seconds = time.perf_counter() - t
    finally:
        gmsh.finalize()
    V = xyz.reshape(-1, 3)
    index = np.full(int(tags.max()) + 1, -1)
    index[tags.astype(int)] = np.arange(tags.size)
    T = index[nodes[0].astype(int)].reshape(-1, 4)
    used = np.unique(T)
    renumber = np.full(V.shape[0], -1)
    renumber[used] = np.arange(used.size)
    return V[used], renumber[T], seconds


def tetgen_ball(h):
    import pyvista as pv
    import tetgen

    s = so.meshgen.sphere(1.0, h=min(h, 0.18))
    surface = pv.PolyData(s.vertices, np.hstack([np.full((s.count(2), 1), 3), s.cells(2)]).ravel())
    t = time.perf_counter()
    V, T = tetgen.TetGen(surface).tetrahedralize(order=1, mindihedral=15, minratio=1.5,
                                                   maxvolume=h ** 3 / (6 * 2 ** 0.5), quality=True)[:2]
    return V, T, time.perf_counter() - t


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--h", type=float, nargs="+", default=[0.2, 0.1])
    args = parser.parse_args(argv)
    print(f"{'mesher':>22} {'tets':>8} {'seconds':>8} {'min dih.':>9} {'min rr':>8} {'mean rr':>8} {'vol err':>10}")
    for h in args.h:
        for name, make in (("shapeopt", shapeopt_ball), ("gmsh", gmsh_ball), ("tetgen", tetgen_ball)):
            try:
                V, T, seconds = make(h)
            except ImportError:
                print(f"{name + f' h={h:g}':>22} not installed")
                continue
            report(f"{name} h={h:g}", V, T, seconds)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
