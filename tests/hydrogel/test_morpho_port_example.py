"""examples/morpho_port.py (the paper's Morpho script ported line by line), run small: a
coarse ball, a few beads and a few loops of fixed steps, written into a temporary directory."""

import sys
from pathlib import Path

import numpy as np

import shapeopt as so

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "examples"))


def test_the_port_runs_and_writes_its_outputs(tmp_path):
    import morpho_port

    ball = so.meshgen.ball(1.0, h=0.6, surface_h=0.4)
    mesh, centers, rows = morpho_port.run(ball, beads=6, bead_radius=0.6, loops=3, out_dir=tmp_path,
                                          export_every=2, render=False, progress=False)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["beads.vtu", "frame_00002.vtu", "frame_00003.vtu",
                                                         "volumes.txt"]
    # the beads sit on the shell |x| = 1 + R_b, spread apart
    assert np.allclose(np.linalg.norm(centers, axis=1), 1.6, atol=1e-6)
    # relax(10) then three loops of relax(20); the gel swells and no boundary vertex is inside a bead
    steps, volumes, ratios = np.loadtxt(tmp_path / "volumes.txt", unpack=True)
    assert list(steps) == [0, 10, 30, 50, 70] and [r[0] for r in rows] == list(steps)
    assert ratios[0] == 1.0 and np.all(np.diff(ratios) > 0)
    boundary = mesh.vertices[mesh.boundary(0)]
    gaps = np.linalg.norm(boundary[:, None, :] - centers[None], axis=2) / 0.6 - 1.0
    assert gaps.min() >= -1e-8
    frame, _, cell_data = so.read(str(tmp_path / "frame_00003.vtu"), return_data=True)
    assert frame.count(3) == ball.count(3) and np.all((0 < cell_data["phi"]) & (cell_data["phi"] < 0.6))

    import meshio

    beads = meshio.read(tmp_path / "beads.vtu")  # vertex cells with radii: it reads back
    np.testing.assert_allclose(beads.points, centers)
    np.testing.assert_allclose(beads.point_data["radius"], 0.6)
