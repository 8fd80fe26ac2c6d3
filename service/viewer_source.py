"""The service's jobs as the browser viewer's job source (``ropearm serve``).

The service adapts its store to the viewer's :class:`~ropearm.web.sources.JobSource`
protocol, so the viewer never reads store rows: it gets ``id``, ``status``, ``progress``,
``sim_time`` (s), ``t_end`` (s) and ``label`` (the job core's label of the job, stored at
submission) of every simulation job, and the paths of its result files.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ropearm.web.sources import ResultFilesSource

from .store import JobStore

LIST_LIMIT = 100


def job_entry(row: dict) -> dict[str, Any]:
    """The viewer's entry of a store row."""
    return {
        "id": row["id"],
        "status": row["status"],
        "progress": float(row.get("progress") or 0.0),
        "sim_time": float(row.get("sim_time") or 0.0),
        "t_end": float(row.get("t_end") or 0.0),
        "label": row.get("label") or "",
    }


def viewer_source(store: JobStore, limit: int = LIST_LIMIT) -> ResultFilesSource:
    """The newest ``limit`` simulation jobs of ``store``; a finished job's result, a running
    one's partial result."""

    def list_jobs() -> list[dict[str, Any]]:
        rows, _total = store.list(None, 0, limit, kind="simulation")
        return [job_entry(r) for r in rows]

    def paths(job_id: str) -> list[Path]:
        return [store.result_path(job_id), store.partial_path(job_id)]

    return ResultFilesSource(list_jobs, paths)
