"""Browser viewer (Viser): 3D playback, mode shapes and rope-tension plots.

Public API (Viser is imported only when a viewer or an export is made)::

    from ropearm.web import main, start_viewer
    main(["run.npz", "--port", "8080"])            # `ropearm view run.npz`
    main(["plan_dir", "--port", "8080"])           # `ropearm view PLAN_DIR`: two arms
    handle = start_viewer(source, port=8080)       # for `ropearm serve`; handle.stop()

``source`` is a :class:`JobSource` (``list_jobs()``, ``load(job_id)``), a result path, a
plan directory (or its plan.json) or a :class:`ropearm.SimulationResult`. See
docs/viewer.md.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from .sources import CallableJobSource, FileSource, JobSource, PlanSource, ResultFilesSource

if TYPE_CHECKING:
    from .app import ViewerHandle

__all__ = [
    "CallableJobSource",
    "FileSource",
    "JobSource",
    "PlanSource",
    "ResultFilesSource",
    "main",
    "start_viewer",
]


def main(argv: list[str] | None = None) -> int:
    """``ropearm view RESULT.npz [--host H] [--port P] [--export-html F] [--export-png F]
    [--export-gif F]``; returns the exit status."""
    from .cli import main as cli_main

    return cli_main(argv)


def start_viewer(source: Any, **kwargs: Any) -> ViewerHandle:
    """Start the viewer in background threads; see :func:`ropearm.web.app.start_viewer`."""
    from .app import start_viewer as start

    return start(source, **kwargs)
