"""The machine a benchmark ran on (printed with every benchmark's figures)."""

from __future__ import annotations

import os
import platform
import subprocess


def machine_info() -> dict:
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    try:
        cc = subprocess.run(
            [os.environ.get("CC", "cc"), "--version"], capture_output=True, text=True
        ).stdout.splitlines()[0]
    except (OSError, IndexError):
        cc = "none"
    versions = {}
    for mod in ("numpy", "scipy", "casadi", "pinocchio", "ropearm"):
        try:
            versions[mod] = __import__(mod).__version__
        except ImportError:
            versions[mod] = None
    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "machine": platform.machine(),
        "python": platform.python_version(),
        "os": platform.platform(),
        "cc": cc,
        **versions,
    }


def print_machine() -> None:
    info = machine_info()
    print("machine:", ", ".join(f"{k}={v}" for k, v in info.items()))
