"""The paper's confined-hydrogel script (Morpho, repository morpho-paper, folder Hydrogels/)
ported to shapeopt line by line.

Each step below quotes the Morpho line it replaces.  The workflow is the paper's: read the
unit ball ``sphereweighted.mesh`` and add its edges and faces; spread ``N_b`` bead centres on
the shell ``|x| = 1 + R_b`` by the Thomson problem (``PairwisePotential(1/r)`` with a
``ScalarPotential`` shell constraint, ``relax(5)`` then ``conjugategradient(1000)`` at stepsize
``0.01 / sqrt(N_b)``); make every bead a one-sided constraint ``sum(((x - x0) / r)^2) - 1 >= 0``
on the boundary vertices; add the Flory–Rehner ``Hydrogel`` energy (and optionally surface
tension, ``Area`` on the boundary with prefactor 0.01); then ``relax(10)`` and loops of
``relax(20)`` at stepsize 0.1, exporting VTK frames and the volume per step, and render the
final state (the paper used POV-Ray).  One difference, on purpose: the beads' random start
is seeded (the paper's was not, so its beads are not reproducible).

The defaults are the paper script's case ``N_b = 10``, ``R_b = 0.9``, ``phi0 = 0.6`` and its
100,000 fixed steps (5,000 loops), which take a long time; ``--loops 10`` shows the start.
Fixed steps are the paper's protocol, not an equilibrium (docs/paper-protocol.md);
``hydrogel confine`` solves the same kind of case to convergence.

    python examples/morpho_port.py [--beads N] [--bead-radius R] [--loops N] [--tension 0.01]
                                   [--mesh FILE] [--out DIR] [--export-every N] [--no-render]
"""

import argparse
from pathlib import Path

import numpy as np

import shapeopt as so
from shapeopt_hydrogel import Hydrogel, PairwisePotential, ScalarPotential, swelling_ratio
from shapeopt_hydrogel.study.outputs import write_beads

PAPER_MESH = Path(__file__).resolve().parent / "data" / "sphereweighted.mesh"
DEFAULT_OUT = Path("results") / "morpho_port"


def thomson_beads(n_beads, bead_radius, seed=0):
    """Bead centres on the shell ``|x| = 1 + bead_radius``, spread as the paper's script
    spreads them.  Returns an array ``(n_beads, 3)``."""
    shell = 1.0 + bead_radius
    # var mb = PointCloud(random points on the shell)            (Morpho: unseeded)
    x = np.random.default_rng(seed).normal(size=(n_beads, 3))
    mb = so.Mesh(shell * x / np.linalg.norm(x, axis=1, keepdims=True))
    # var lp = OptimizationProblem(mb)
    lp = so.OptimizationProblem(mb)
    # lp.addenergy(PairwisePotential(fn (r) 1/r, fn (r) -1/r^2))
    lp.add_energy(PairwisePotential(lambda r: 1 / r, lambda r: -1 / r**2))
    # lp.addlocalconstraint(ScalarPotential(fn (x,y,z) x^2+y^2+z^2-shell^2, fn (x,y,z) Matrix([2*x,2*y,2*z])))
    lp.add_local_constraint(ScalarPotential(lambda x, y, z: x**2 + y**2 + z**2 - shell**2,
                                            lambda x, y, z: [2 * x, 2 * y, 2 * z]))
    # var lopt = ShapeOptimizer(lp, mb)
    lopt = so.ShapeOptimizer(lp, mb)
    lopt.quiet = True
    # lopt.stepsize = 0.01/sqrt(Nb)
    lopt.stepsize = 0.01 / np.sqrt(n_beads)
    # lopt.relax(5)
    lopt.relax(5)
    # lopt.conjugategradient(1000)
    lopt.conjugate_gradient(1000)
    return mb.vertices.copy()


def bead_constraint(x0, r):
    """Morpho's bead: ``ScalarPotential(fn (x,y,z) ((x-x0)/r)^2 + ((y-y0)/r)^2 + ((z-z0)/r)^2 - 1,
    its gradient)``, which is >= 0 outside the bead."""
    a, b, c = (float(v) for v in x0)
    return ScalarPotential(lambda x, y, z: ((x - a) / r) ** 2 + ((y - b) / r) ** 2 + ((z - c) / r) ** 2 - 1,
                           lambda x, y, z: [2 * (x - a) / r**2, 2 * (y - b) / r**2, 2 * (z - c) / r**2])


def run(mesh=None, beads=10, bead_radius=0.9, phi0=0.6, loops=5000, steps_per_loop=20, tension=0.0,
        out_dir=DEFAULT_OUT, export_every=100, render=True, seed=0, progress=True):
    """The whole script.  ``mesh``: the reference gel (default: the paper's
    ``sphereweighted.mesh``).  Writes ``volumes.txt`` (step, volume, V / V_i), VTK frames
    ``frame_LOOP.vtu`` every ``export_every`` loops and the last one, ``beads.vtu`` and, with
    ``render``, ``final.png`` into ``out_dir``.  Returns ``(mesh, bead centres, rows of
    volumes.txt)``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)

    # var m = Mesh("sphereweighted.mesh")
    m = so.read(str(PAPER_MESH)) if mesh is None else mesh.copy()
    # m.addgrade(1); m.addgrade(2)
    m.add_grade(1)
    m.add_grade(2)
    # var mref = m.clone()
    mref = m.copy()
    # var bnd = Selection(m, boundary=true)
    bnd = so.Selection(m, boundary=True)

    # the beads, by the Thomson problem
    centers = thomson_beads(beads, bead_radius, seed)

    # var problem = OptimizationProblem(m)
    problem = so.OptimizationProblem(m)
    # var hydrogel = Hydrogel(mref, a=0, b=1, c=0.499, d=-1, phiref=0.0359465, phi0=0.6)
    hydrogel = Hydrogel(mref, a=0, b=1, c=0.499, d=-1, phiref=0.0359465, phi0=phi0)
    # problem.addenergy(hydrogel)
    problem.add_energy(hydrogel)
    # for (x0 in beads) problem.addlocalconstraint(ScalarPotential(...), selection=bnd, onesided=true)
    for x0 in centers:
        problem.add_local_constraint(bead_constraint(x0, bead_radius), selection=bnd, onesided=True)
    if tension:
        # problem.addenergy(Area(), selection=bnd, prefactor=0.01)
        problem.add_energy(so.Area(), selection=bnd, prefactor=tension)

    # var opt = ShapeOptimizer(problem, m)
    opt = so.ShapeOptimizer(problem, m)
    opt.quiet = True
    # opt.stepsize = 0.1
    opt.stepsize = 0.1
    # a fixed-step protocol: no stop on the energy (Morpho's relax has none either)
    opt.etol = 0.0
    volume = so.Volume()
    V_i = volume.total(mref)
    rows = [(0, V_i, 1.0)]
    # opt.relax(10)
    opt.relax(10)
    step = 10
    rows.append((step, volume.total(m), volume.total(m) / V_i))
    # var vtk = VTKExporter(m); vtk.export("frame.vtk")
    write_beads(out / "beads.vtu", centers, bead_radius)  # vertex cells with a radius: reads back, glyphs in ParaView
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=loops, desc="relax loops", unit="loop")
    # for (i in 1..5000) { opt.relax(20); ... }
    for i in range(1, loops + 1):
        opt.relax(steps_per_loop)
        step += steps_per_loop
        V = volume.total(m)
        rows.append((step, V, V / V_i))
        if i % export_every == 0 or i == loops:
            so.write(str(out / f"frame_{i:05d}.vtu"), m, cell_data={"phi": hydrogel.element_phi(m)}, grades=[3])
        if bar is not None:
            bar.update()
    if bar is not None:
        bar.close()
    np.savetxt(out / "volumes.txt", np.array(rows), fmt=["%d", "%.10g", "%.10g"], header="step volume V/V_i")
    if render:
        # povray: the final state with the beads
        from shapeopt_hydrogel.analysis import render_gel

        render_gel(m, out / "final.png", bead_centers=centers, bead_radius=bead_radius)
    return m, centers, rows


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--beads", type=int, default=10, help="number of beads N_b (default 10)")
    parser.add_argument("--bead-radius", type=float, default=0.9, help="bead radius R_b (default 0.9)")
    parser.add_argument("--phi0", type=float, default=0.6, help="initial polymer fraction (default 0.6)")
    parser.add_argument("--loops", type=int, default=5000, help="loops of relax(20) after relax(10) (default 5000)")
    parser.add_argument("--tension", type=float, default=0.0,
                        help="prefactor of Area on the boundary (default 0: off; the paper's option: 0.01)")
    parser.add_argument("--mesh", default=str(PAPER_MESH), help="reference mesh file (default the paper's)")
    parser.add_argument("--out", default=str(DEFAULT_OUT), help=f"output directory (default {DEFAULT_OUT})")
    parser.add_argument("--export-every", type=int, default=100, help="loops between VTK frames (default 100)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the beads' random start (default 0)")
    parser.add_argument("--no-render", action="store_true", help="skip final.png")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)
    # a loop of short relax steps allocates and frees sub-megabyte arrays; glibc would hand
    # them back to the system and fault them in again every step (1.8x slower steps)
    so.optimize.retain_freed_memory()
    m, centers, rows = run(so.read(args.mesh), args.beads, args.bead_radius, args.phi0, args.loops,
                           tension=args.tension, out_dir=args.out, export_every=args.export_every,
                           render=not args.no_render, seed=args.seed, progress=not args.quiet)
    step, V, ratio = rows[-1]
    print(f"{step} fixed steps: V / V_i = {ratio:.4f} (free swelling reaches {swelling_ratio(args.phi0):.4f}); "
          f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
