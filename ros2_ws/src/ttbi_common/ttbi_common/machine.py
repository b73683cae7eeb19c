"""Facts about the machine for benchmark reports (no ROS import)."""

from __future__ import annotations

import os
import platform
from pathlib import Path


def cpu_model(default: str = "unknown CPU") -> str:
    """The CPU's model name from /proc/cpuinfo (``default`` where it cannot be read)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or default


def describe_machine() -> str:
    """The host, its CPUs and Python, for a report's run line: "node (N CPUs, model, Python x.y.z)"."""
    return f"{platform.node()} ({os.cpu_count()} CPUs, {cpu_model()}, Python {platform.python_version()})"


def load_average() -> str:
    """The 1, 5 and 15 minute load averages, "a / b / c", for a report's run line."""
    return " / ".join(f"{x:.2f}" for x in os.getloadavg())
