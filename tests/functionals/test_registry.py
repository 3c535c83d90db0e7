"""Plugin discovery through the ``shapeopt.functionals`` entry-point group."""

import sys
import textwrap

import numpy as np
import pytest

import shapeopt as so
from shapeopt.errors import PluginError
from shapeopt.functionals import registry

BUILTINS = [
    "Area", "AreaEnclosed", "AreaIntegral", "EquiElement", "GradSq", "Gravity", "Length",
    "LineCurvatureSq", "LineIntegral", "LinearElasticity", "MeanCurvatureSq", "NormSq",
    "SurfaceTension", "Volume", "VolumeEnclosed", "VolumeIntegral",
]


def test_builtins_are_found_through_entry_points():
    names = so.functionals.available()
    for name in BUILTINS:
        assert name in names
    assert so.functionals.get("Volume") is so.Volume
    assert so.functionals.Area is so.Area


def test_unknown_name_lists_what_is_available():
    with pytest.raises(PluginError, match="no functional named 'Volumme'.*available: .*Volume"):
        so.functionals.get("Volumme")
    with pytest.raises(AttributeError, match="Volumme"):
        so.functionals.Volumme


@pytest.fixture
def third_party_plugin(tmp_path, monkeypatch):
    """A distribution outside this repository: a module plus a *.dist-info on sys.path."""
    (tmp_path / "springs_plugin.py").write_text(textwrap.dedent('''
        import numpy as np
        import shapeopt as so
        from shapeopt.mesh import measure

        class Springs(so.Functional):
            """Sum of squared edge lengths times k/2."""
            grade = 1

            def __init__(self, k=1.0):
                super().__init__()
                self.k = k

            def element_gradients(self, el):
                E = el.X[:, 1] - el.X[:, 0]
                value = 0.5 * self.k * np.einsum("ni,ni->n", E, E)
                g = self.k * E
                return value, np.stack([-g, g], axis=1)
    '''))
    info = tmp_path / "springs_plugin-1.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: springs-plugin\nVersion: 1.0\n")
    (info / "entry_points.txt").write_text("[shapeopt.functionals]\nSprings = springs_plugin:Springs\nBroken = springs_plugin:Missing\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    registry.refresh()
    yield
    sys.modules.pop("springs_plugin", None)
    registry.refresh()


def test_third_party_plugin_is_discovered(third_party_plugin):
    assert "Springs" in so.functionals.available()
    Springs = so.functionals.get("Springs")
    m = so.Mesh([[0, 0], [3, 4]], [[0, 1]])
    assert Springs(k=2.0).total(m) == pytest.approx(25.0)
    rng = np.random.default_rng(0)
    m = so.Mesh(rng.random((5, 3)), [[0, 1], [1, 2], [2, 3], [3, 4]])
    assert so.check_gradient(Springs(), m) < 1e-7
    assert so.functionals.Springs is Springs


def test_broken_plugin_warns_and_raises(third_party_plugin):
    with pytest.warns(so.ShapeOptWarning, match="Broken"):
        with pytest.raises(PluginError, match="failed to load"):
            so.functionals.get("Broken")
    # the others still work
    assert so.functionals.get("Volume") is so.Volume
