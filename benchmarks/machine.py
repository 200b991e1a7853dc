"""The machine the figures were measured on."""

from __future__ import annotations

import os
import platform
import sys
from importlib import metadata

__all__ = ["machine_info", "format_machine"]

_PACKAGES = ("numpy", "scipy", "jsbsim", "mcap", "rerun-sdk")


def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _version(name: str) -> str:
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return "absent"


def machine_info() -> dict:
    """CPU, cores, load, Python and package versions, ``OPENBLAS_CORETYPE`` if set.

    The load average matters here: other processes on a 2-core machine change the figures.
    """
    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        usable = os.cpu_count() or 0
    try:
        load = [round(v, 2) for v in os.getloadavg()]
    except OSError:
        load = []
    info = {
        "cpu": _cpu_model(),
        "cores": os.cpu_count() or 0,
        "cores_usable": usable,
        "load_avg_1_5_15": load,
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        **{name: _version(name) for name in _PACKAGES},
    }
    if "OPENBLAS_CORETYPE" in os.environ:
        info["OPENBLAS_CORETYPE"] = os.environ["OPENBLAS_CORETYPE"]
    return info


def format_machine(info: dict) -> str:
    """A few lines for people."""
    pk = ", ".join(f"{n} {info[n]}" for n in _PACKAGES)
    lines = [
        f"machine: {info['cpu']}, {info['cores']} cores ({info['cores_usable']} usable), "
        f"load average {info['load_avg_1_5_15']}",
        f"         Python {info['python']} on {info['platform']}",
        f"         {pk}",
    ]
    if "OPENBLAS_CORETYPE" in info:
        lines.append(f"         OPENBLAS_CORETYPE={info['OPENBLAS_CORETYPE']}")
    if "load_avg_after" in info:
        lines.append(f"         load average after the run {info['load_avg_after']}")
    return "\n".join(lines)
