"""The example plugin distribution (``examples/plugin``, shapeopt-magnetic) installed for real.

It is built and installed with pip into a temporary directory, offline, and used from a fresh
interpreter that has that directory on its path: the functional is found by name through the
entry points, composed with the Hydrogel in one problem, and solved; the installed package
then passes its own tests.  (``tests/functionals/test_registry.py`` keeps its hand-written
dist-info plugin: it also covers a plugin that fails to load.)
"""

import importlib.metadata
import json
import os
import re
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

import shapeopt

PLUGIN_SOURCE = Path(__file__).resolve().parents[1] / "examples" / "plugin"
SHAPEOPT_PARENT = Path(shapeopt.__file__).resolve().parents[1]


def _version(distribution):
    """``(major, minor)`` of an installed distribution, or None."""
    try:
        return tuple(int(part) for part in re.findall(r"\d+", importlib.metadata.version(distribution))[:2])
    except importlib.metadata.PackageNotFoundError:
        return None


def _setuptools_builds_wheels():
    """Whether this interpreter can build a wheel without build isolation: setuptools 70.1
    and later have ``bdist_wheel`` themselves, older ones take it from ``wheel`` before 0.46."""
    setuptools, wheel = _version("setuptools"), _version("wheel")
    return setuptools is not None and (setuptools >= (70, 1) or (wheel is not None and wheel < (0, 46)))


@pytest.fixture(scope="module")
def installed_plugin(tmp_path_factory):
    """``(source copy, install target)``: the plugin built from a copy of its source (so no
    build/ or *.egg-info is left in the repository) and installed with ``pip --target``."""
    if not _setuptools_builds_wheels():
        pytest.fail("building the plugin offline needs setuptools>=70.1, part of the test extra: pip install '.[test]'")
    root = tmp_path_factory.mktemp("plugin")
    source, target = root / "shapeopt-magnetic", root / "site-packages"
    shutil.copytree(PLUGIN_SOURCE, source, ignore=shutil.ignore_patterns("build", "*.egg-info", "__pycache__"))
    command = [sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--no-build-isolation", "--no-index",
               "--no-cache-dir", "--disable-pip-version-check", "--target", str(target), str(source)]
    done = subprocess.run(command, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, f"pip install of the plugin failed:\n{done.stdout}\n{done.stderr}"
    return source, target


def run_with_plugin(target, args, cwd):
    """Run ``python args`` with the installed plugin and this shapeopt on the path."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(target), str(SHAPEOPT_PARENT)]),
               PYVISTA_OFF_SCREEN="true", MPLBACKEND="Agg")
    done = subprocess.run([sys.executable, *args], capture_output=True, text=True, cwd=cwd, env=env, timeout=300)
    assert done.returncode == 0, f"python {' '.join(args[:2])} failed:\n{done.stdout}\n{done.stderr}"
    return done.stdout


def test_pip_installs_the_entry_point(installed_plugin):
    _, target = installed_plugin
    (info,) = target.glob("shapeopt_magnetic-*.dist-info")
    entry_points = (info / "entry_points.txt").read_text()
    assert "[shapeopt.functionals]" in entry_points
    assert "MagneticEnergy = shapeopt_magnetic.energy:MagneticEnergy" in entry_points
    assert (target / "shapeopt_magnetic" / "energy.py").is_file()


LEVITATION = textwrap.dedent('''
    """A diamagnetic gel swells in a magnet's field gradient and floats where the magnetic
    push balances its weight: every functional is found by name."""
    import json
    import numpy as np
    import shapeopt as so
    from shapeopt.mesh import measure
    from shapeopt_hydrogel import phi0_for_swelling_ratio

    MagneticEnergy = so.functionals.get("MagneticEnergy")
    Hydrogel, NetworkShear, Gravity = (so.functionals.get(name) for name in ("Hydrogel", "NetworkShear", "Gravity"))

    gel = so.meshgen.box([-1.0, -0.7, -0.5], [1.0, 0.7, 0.5], h=0.4)
    reference = gel.copy()
    network = Hydrogel.flory_rehner(reference, chi=0.499, phi_initial=phi0_for_swelling_ratio(3.0), phi_ref=0.0359465)
    weight_density, susceptibility, gradient = 0.01, -0.02, 1.0   # reduced units, mu0 = 1
    magnet = MagneticEnergy(susceptibility, field=[0.0, 0.0, 0.0],
                            field_gradient=gradient * np.diag([-0.5, -0.5, 1.0]), mu0=1.0)
    problem = so.OptimizationProblem(gel)
    problem.add_energy(network)
    problem.add_energy(NetworkShear.for_gel(network))
    problem.add_energy(Gravity(density=weight_density, g=1.0, reference=reference))
    problem.add_energy(magnet)
    result = so.ShapeOptimizer(problem, gel).newton(40, quiet=True, etol=0.0, gtol=1e-9)

    X = gel.vertices[gel.cells(3)]
    sizes = measure.measure(X)
    centroid = (sizes[:, None] * X.mean(axis=1)).sum(axis=0) / sizes.sum()
    print(json.dumps({
        "module": MagneticEnergy.__module__,
        "file": __import__(MagneticEnergy.__module__).__file__,
        "converged": bool(result.converged),
        "iterations": int(result.iterations),
        "centroid": centroid.tolist(),
        # the force density is affine, so its integral is V f(centroid): the weight, fixed by the
        # reference volume, must balance it
        "levitation_height": weight_density * so.Volume().total(reference) / (susceptibility * gradient**2 * sizes.sum()),
        "swelling": float(sizes.sum() / so.Volume().total(reference)),
        "free_swelling": float(network.free_swelling_ratio()),
        "net_magnetic_force": (sizes.sum() * magnet.force_density(centroid)).tolist(),
        "weight": float(weight_density * so.Volume().total(reference)),
    }))
''')


def test_the_installed_functional_is_found_by_name_and_levitates_a_gel(installed_plugin, tmp_path):
    _, target = installed_plugin
    out = json.loads(run_with_plugin(target, ["-c", LEVITATION], cwd=tmp_path).strip().splitlines()[-1])
    assert out["module"] == "shapeopt_magnetic.energy"
    assert Path(out["file"]).resolve().is_relative_to(target.resolve())  # the installed copy, not the source
    assert out["converged"], out
    # the gel's centroid sits where the diamagnetic push up balances its weight
    x, y, z = out["centroid"]
    assert abs(x) < 1e-8 and abs(y) < 1e-8
    assert out["levitation_height"] == pytest.approx(-0.5 / out["swelling"])
    assert z == pytest.approx(out["levitation_height"], abs=1e-8)
    assert out["net_magnetic_force"][2] == pytest.approx(out["weight"], rel=1e-7)
    # the trap squeezes the gel a little: it swells less than the free gel's threefold
    assert out["free_swelling"] == pytest.approx(3.0)
    assert 2.5 < out["swelling"] < out["free_swelling"] - 0.05


def test_the_installed_package_passes_its_own_tests(installed_plugin):
    source, target = installed_plugin
    tests = source / "tests"
    out = run_with_plugin(target, ["-m", "pytest", "-q", "-p", "no:cacheprovider", "-rs", "--rootdir", str(source),
                                   "-c", str(source / "pyproject.toml"), str(tests)], cwd=source)
    assert " passed" in out and "failed" not in out and "skipped" not in out, out
