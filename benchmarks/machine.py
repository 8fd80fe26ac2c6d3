"""The machine a benchmark ran on (printed with every benchmark's figures), and the small
JSON file of a benchmark's figures (``--json PATH``, read by ``benchmarks/figures.py``)."""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import statistics
import subprocess
import time
from pathlib import Path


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


def json_argument(ap: argparse.ArgumentParser) -> None:
    ap.add_argument(
        "--json",
        metavar="PATH",
        type=Path,
        help="also write the figures and the machine to this JSON file",
    )


def write_json(path: Path | None, benchmark: str, figures: dict, notes: list[str] = ()) -> None:
    """Write ``{"benchmark", "date", "machine", "figures", "notes"}`` to ``path`` (if given).
    ``figures`` maps a name to a number, a string or None (a figure that was not measured;
    ``notes`` say why)."""
    if path is None:
        return
    doc = {
        "benchmark": benchmark,
        "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "machine": machine_info(),
        "figures": figures,
        "notes": list(notes),
    }
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(doc, indent=2) + "\n")
    os.replace(tmp, path)
    print(f"figures written to {path}")


def _times(fn, repeats: int) -> list[float]:
    """The wall times (s) of ``repeats`` calls of ``fn``."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return times


def median_time(fn, repeats: int) -> float:
    """The median wall time (s) of ``repeats`` calls of ``fn``."""
    return statistics.median(_times(fn, repeats))


def min_time(fn, repeats: int) -> float:
    """The least wall time (s) of ``repeats`` calls of ``fn``: on a shared machine the
    noise only ever adds time, so the minimum is the figure of the code, not of the load."""
    return min(_times(fn, repeats))


def paired_times(fn_a, fn_b, rounds: int) -> tuple[float, float, float]:
    """``fn_a`` and ``fn_b`` timed in turn, ``rounds`` times: the median wall time (s) of
    each and the median of the per-round ratios a / b. Timed in turn, the two see the same
    machine, so the ratio holds when the machine's speed drifts between rounds."""
    a, b = [], []
    for _ in range(rounds):
        a += _times(fn_a, 1)
        b += _times(fn_b, 1)
    ratios = [x / y for x, y in zip(a, b, strict=True)]
    return statistics.median(a), statistics.median(b), statistics.median(ratios)
