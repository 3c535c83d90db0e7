"""Keeping freed memory in the process: large temporaries without page faults.

A Newton step on a large mesh allocates and frees arrays of 10-100 MB over and over (element
Hessian blocks: 144 doubles per tetrahedron).  glibc serves such requests with ``mmap`` and
hands them back to the kernel on ``free``, so every new temporary faults its pages in again,
and a large solve spends a good part of its time in the system doing so.
:func:`retain_freed_memory` makes glibc serve them from its heap and keep what is freed, so
the next temporary reuses the pages.  It changes how this whole process allocates (the peak
resident memory grows), so the library never calls it by itself: the ``hydrogel`` command
and the benchmarks do, and a script may (the measurements: docs/speed-accuracy.md).
"""

from __future__ import annotations

import ctypes
import ctypes.util
import sys

__all__ = ["retain_freed_memory"]

_M_TRIM_THRESHOLD = -1  # glibc's mallopt parameters (malloc.h)
_M_MMAP_MAX = -4


def retain_freed_memory() -> bool:
    """Ask glibc to allocate large arrays from its heap and not to return freed memory to the
    system (``mallopt(M_MMAP_MAX, 0)``, ``mallopt(M_TRIM_THRESHOLD, 2**31 - 1)``).  Returns
    whether it took effect: False on other platforms or C libraries, where it does nothing."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):  # not glibc (musl has no mallopt)
        return False
    mallopt.argtypes = (ctypes.c_int, ctypes.c_int)
    mallopt.restype = ctypes.c_int
    return bool(mallopt(_M_MMAP_MAX, 0)) and bool(mallopt(_M_TRIM_THRESHOLD, 2**31 - 1))
