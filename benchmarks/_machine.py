"""What a benchmark ran on: CPU, cores, Python and the numerical packages' versions."""

import os
import platform

from shapeopt_hydrogel.study import package_versions


def cpu_name():
    """The CPU's model name from /proc/cpuinfo (Linux); elsewhere the platform's processor
    string."""
    if os.path.exists("/proc/cpuinfo"):
        with open("/proc/cpuinfo") as fh:
            names = [line.split(":", 1)[1].strip() for line in fh if line.startswith("model name")]
        if names:
            return names[0]
    return platform.processor() or platform.machine()


def machine_info():
    """``{cpu, cores, python, <package>: version}`` (the packages of ``package_versions``)."""
    return {"cpu": cpu_name(), "cores": os.cpu_count(), **package_versions()}


def machine_report():
    """:func:`machine_info` as one line."""
    return "machine: " + ", ".join(f"{k} {v}" for k, v in machine_info().items())
