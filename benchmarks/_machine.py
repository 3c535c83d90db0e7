"""What a benchmark ran on: CPU, cores, Python and the numerical packages' versions."""

import os
import platform
from importlib import metadata

PACKAGES = ("shapeopt", "numpy", "scipy", "mkl", "meshio", "pyvista")


def cpu_name():
    """The CPU's model name (Linux), else the platform's processor string."""
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def machine_info():
    """``{cpu, cores, python, <package>: version}``."""
    info = {"cpu": cpu_name(), "cores": os.cpu_count(), "python": platform.python_version()}
    for name in PACKAGES:
        try:
            info[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            info[name] = None
    return info


def machine_report():
    """:func:`machine_info` as one line."""
    return "machine: " + ", ".join(f"{k} {v}" for k, v in machine_info().items())
