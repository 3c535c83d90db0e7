"""The proof examples draw their figures (``--out DIR``; docs/gallery.md shows them), run
small here, into a temporary directory."""

import bilayer
import catenoid
import cube_to_sphere
import droplet2d
import thomson


def _is_png(path):
    return path.exists() and path.stat().st_size > 5_000 and path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_thomson_main_writes_its_figure(tmp_path, capsys):
    thomson.main(["12", "--out", str(tmp_path)])
    assert "49.165253058" in capsys.readouterr().out
    assert _is_png(tmp_path / "thomson.png")


def test_catenoid_figure(tmp_path):
    _, result, mesh = catenoid.soap_film(n_theta=12, n_z=4)
    assert result.converged
    assert _is_png(catenoid.plot(mesh, tmp_path / "catenoid.png"))


def test_cube_to_sphere_figure(tmp_path):
    mesh = cube_to_sphere.cube_surface(2)
    cube_to_sphere.relax_cube(2, mesh=mesh)
    assert _is_png(cube_to_sphere.plot(cube_to_sphere.cube_surface(2), mesh, tmp_path / "cube_to_sphere.png"))


def test_droplet_figure(tmp_path):
    free, _ = droplet2d.droplet(iterations=50)
    sessile, _ = droplet2d.droplet(aspect=1.0, gravity=2.0, floor=-0.9, iterations=10)
    assert _is_png(droplet2d.plot(free, sessile, tmp_path / "droplet.png"))


def test_bilayer_bends_towards_the_less_swollen_layer_and_draws_it(tmp_path):
    curvature, result = bilayer.main(["--out", str(tmp_path)])
    assert result.converged and curvature > 0  # the more swollen top layer ends convex
    flipped = bilayer.bend(mismatch=-0.2)[3]
    assert flipped < 0
    assert _is_png(tmp_path / "bilayer.png")
