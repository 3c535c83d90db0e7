"""The tests run against the installed package when there is one, otherwise against ``src/``
(a source checkout, before ``pip install``)."""

import importlib.util
import sys
from pathlib import Path

if importlib.util.find_spec("shapeopt_magnetic") is None:
    sys.path.insert(0, str(Path(__file__).parent / "src"))
