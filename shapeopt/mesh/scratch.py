"""Scratch arrays a kernel reuses from one call to the next, for temporaries it finishes with.

A kernel's largest temporaries on a mesh of 10^4 tetrahedra (the gathered coordinates, 12
doubles per element; the edge vectors, 9) are about 1 MB each.  glibc serves an array that
size with ``mmap`` or from the top of its heap, and on ``free`` hands such memory back to the
system, so the next call faults every page in again, a large share of a kernel's time on
meshes of that size (the measurements: docs/speed-accuracy.md).
Reusing one array per purpose keeps those pages mapped without changing how the process
allocates (:func:`shapeopt.optimize.retain_freed_memory` does that for the whole process).

Rules for a kernel that uses one: the array is valid until the next :func:`scratch` call with
the same ``name`` in the same thread, so it must be a temporary the kernel is done with before
it returns (never part of a result), and a kernel must not call another kernel that uses the
same name while it still needs its own.  Arrays are per thread (concurrent evaluations in
threads do not share them) and one per name: the memory they keep is bounded by the largest
batch a kernel computes whole (:data:`~shapeopt.mesh.mesh.WHOLE_BATCH` elements) or its chunk.
"""

from __future__ import annotations

import threading

import numpy as np

from .._typing import FloatArray

__all__ = ["scratch"]

_local = threading.local()


def scratch(name: str, shape: tuple[int, ...]) -> FloatArray:
    """An uninitialised float array of ``shape`` that this thread reuses under ``name``
    (reallocated when the shape changes).  See the module for the rules."""
    buffers = getattr(_local, "buffers", None)
    if buffers is None:
        buffers = _local.buffers = {}
    array = buffers.get(name)
    if array is None or array.shape != shape:
        array = buffers[name] = np.empty(shape)
    return array
