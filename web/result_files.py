"""The viewer's reader of result files: check that a file is a ropearm result, and load it,
with errors that name the argument (no Viser here).

The lowest of the viewer's file readers: :mod:`.plan_files` (a plan's three files) and
:mod:`.sources` (the runs the viewer lists) read their result files through it.
"""

from __future__ import annotations

import os
import zipfile
from pathlib import Path

from ropearm.sim.result import SimulationResult


def check_result_file(path: str | Path, what: str = "RESULT") -> Path:
    """``path`` if it is a readable ropearm result (``.npz`` with metadata), else a
    :class:`ValueError` naming ``what``."""
    p = Path(path)
    if not p.exists():
        raise ValueError(f"{what}: no such file: {str(p)!r}")
    if not p.is_file():
        raise ValueError(f"{what}: not a file: {str(p)!r}")
    if not os.access(p, os.R_OK):
        raise ValueError(f"{what}: cannot read {str(p)!r} (permission denied)")
    if not zipfile.is_zipfile(p):
        raise ValueError(
            f"{what}: {str(p)!r} is not a ropearm result (.npz file written by "
            "`ropearm simulate --out` or SimulationResult.save)"
        )
    try:
        with zipfile.ZipFile(p) as z:
            names = set(z.namelist())
    except (OSError, zipfile.BadZipFile) as exc:
        raise ValueError(f"{what}: cannot read {str(p)!r}: {exc}") from exc
    missing = {"times.npy", "states.npy", "outputs.npy", "metadata.npy"} - names
    if missing:
        raise ValueError(
            f"{what}: {str(p)!r} is an .npz file but not a ropearm result "
            f"(missing {sorted(m[:-4] for m in missing)})"
        )
    return p


def load_result(path: str | Path, what: str = "RESULT") -> SimulationResult:
    """Load a result file with errors that name ``what``."""
    p = check_result_file(path, what)
    try:
        res = SimulationResult.load(p)
        res.layouts()
        res.model_description()
    except Exception as exc:
        raise ValueError(f"{what}: {str(p)!r} is not a valid ropearm result: {exc}") from exc
    return res
