"""Type aliases used in the annotations of shapeopt's public API.

``FloatArray`` and friends are ``numpy.typing.NDArray`` of one dtype; inputs that accept
anything numpy can convert are annotated ``ArrayLike``.  Sparse matrices are ``scipy.sparse``
``csr_matrix`` / ``spmatrix`` (scipy ships no type information, so a checker sees them as
``Any``).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["ArrayLike", "BoolArray", "FloatArray", "IntArray"]

FloatArray = NDArray[np.float64]
"""A float64 array."""
IntArray = NDArray[np.int64]
"""An int64 array (vertex or element ids)."""
BoolArray = NDArray[np.bool_]
"""A boolean mask."""
