"""Memory the machine has, and the check a large computation makes before it allocates.

A computation whose arrays grow faster than its input (all pairs of N points, a dense
block per pair) estimates its peak need first and calls :func:`require_memory`, so a size
the machine cannot hold is refused with the estimate and what to change
(:class:`~shapeopt.errors.InsufficientMemoryError`, a ``MemoryError`` too) instead of
failing half-way with NumPy's own ``MemoryError``.
"""

from __future__ import annotations

import os

from .errors import InsufficientMemoryError

__all__ = ["available_memory", "require_memory", "format_bytes"]


#: a need below this many bytes is taken to fit without asking the system (``require_memory``)
ASSUMED_AVAILABLE = 256 * 10**6


def available_memory() -> int | None:
    """Bytes this process could still allocate: ``MemAvailable`` of ``/proc/meminfo`` (Linux),
    else the physical memory; ``None`` where neither is known."""
    reported = _meminfo_available()
    if reported is not None:
        return reported
    try:
        return int(os.sysconf("SC_PHYS_PAGES")) * int(os.sysconf("SC_PAGE_SIZE"))
    except (AttributeError, ValueError, OSError):  # not a POSIX system that reports it
        return None


def _meminfo_available() -> int | None:
    """``MemAvailable`` of ``/proc/meminfo`` in bytes; ``None`` where there is no such file
    (not Linux) or it has no such line (kernels before 3.14)."""
    try:
        with open("/proc/meminfo") as f:
            lines = f.readlines()
    except OSError:
        return None
    for line in lines:
        if line.startswith("MemAvailable:"):
            return int(line.split()[1]) * 1024
    return None


def format_bytes(n: float) -> str:
    """``1.5 GB``-style text of a byte count (powers of 1000)."""
    for unit in ("B", "kB", "MB", "GB", "TB", "PB"):
        if abs(n) < 1000 or unit == "PB":
            return f"{n:.3g} {unit}"
        n /= 1000.0
    return f"{n:.3g} PB"  # pragma: no cover


def require_memory(needed: float, what: str, advice: str, available: int | None = None) -> None:
    """Raise :class:`~shapeopt.errors.InsufficientMemoryError` if ``needed`` bytes (an
    estimate of the peak) exceed the memory available (:func:`available_memory`, or
    ``available``); the message says ``what`` needs it and the ``advice``."""
    if available is None and needed < ASSUMED_AVAILABLE:
        return  # too small to matter: no file read on the hot paths that check every iteration
    have = available_memory() if available is None else available
    if have is not None and needed > have:
        raise InsufficientMemoryError(f"{what} needs about {format_bytes(needed)} of memory, this machine has "
                                      f"{format_bytes(have)} available: {advice}")
