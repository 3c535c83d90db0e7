"""Runs every Python code block of README.md and docs/*.md as a test (via sybil)."""

import os

os.environ.setdefault("PYVISTA_OFF_SCREEN", "true")
os.environ.setdefault("MPLBACKEND", "Agg")

from sybil import Sybil  # noqa: E402
from sybil.parsers.markdown import PythonCodeBlockParser, SkipParser  # noqa: E402

pytest_collect_file = Sybil(
    parsers=[PythonCodeBlockParser(), SkipParser()],
    patterns=["README.md", "docs/*.md"],
).pytest()


def pytest_collection_modifyitems(config, items):
    """Slow studies (``@pytest.mark.benchmark``) run only when a ``-m`` expression asks for
    them (``-m benchmark``, or ``-m "benchmark or not benchmark"`` for everything)."""
    import pytest

    if config.getoption("-m"):
        return
    skip = pytest.mark.skip(reason="slow study: run with -m benchmark")
    for item in items:
        if item.get_closest_marker("benchmark") is not None:
            item.add_marker(skip)
