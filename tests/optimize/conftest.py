import sys
from pathlib import Path

# the proofs live in examples/ as runnable scripts; the tests import and run them
sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "examples"))
