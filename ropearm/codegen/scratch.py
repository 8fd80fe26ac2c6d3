"""Build folders that never outlive their builder.

A build (a model library, an FMU) works in a scratch folder beside the cache entry it makes
and renames the result into place. A builder killed midway (a cancelled job, a memory limit,
a crash) leaves its scratch folder behind; its name carries the builder's process id, so
:func:`clean_abandoned` can tell an abandoned folder from one in use and remove it.
"""

from __future__ import annotations

import os
import re
import shutil
import tempfile
from pathlib import Path

_NAME = re.compile(r"^\.scratch\.(\d+)\.")


def scratch_dir(parent: Path, tag: str) -> Path:
    """A new scratch folder in ``parent`` for this process (``tag``: what it builds)."""
    parent.mkdir(parents=True, exist_ok=True)
    safe = re.sub(r"[^A-Za-z0-9_-]", "_", tag)[:64]
    return Path(tempfile.mkdtemp(prefix=f".scratch.{os.getpid()}.{safe}.", dir=parent))


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        return True
    return True


def clean_abandoned(parent: Path) -> int:
    """Remove the scratch folders in ``parent`` whose builder has gone; how many."""
    removed = 0
    try:
        entries = list(parent.iterdir())
    except FileNotFoundError:
        return 0
    for entry in entries:
        m = _NAME.match(entry.name)
        if m and entry.is_dir() and not _alive(int(m.group(1))):
            shutil.rmtree(entry, ignore_errors=True)
            removed += 1
    return removed
