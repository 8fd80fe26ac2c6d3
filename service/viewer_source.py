"""The service's jobs as the browser viewer's job source (``ropearm serve``).

The service adapts its store to the viewer's :class:`~ropearm.web.sources.JobSource`
protocol, so the viewer never reads store rows: it gets ``id``, ``status``, ``progress``,
``sim_time`` (s), ``t_end`` (s) and ``label`` (the job core's label of the job, stored at
submission) of every simulation and plan job, the paths of a simulation's result files and
the folder of a plan job's files (:func:`~ropearm.service.runner.plan_dir`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ropearm.web.sources import ResultFilesSource

from .runner import plan_dir
from .store import JobStore

LIST_LIMIT = 100
#: the kinds the viewer shows: simulations (one arm) and plans (the plan and the naive arm)
VIEWED_KINDS = ("simulation", "plan")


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
    """The newest ``limit`` simulation and plan jobs of ``store``; a finished simulation's
    result, a running one's partial result; a plan job's replays once they are written."""

    def list_jobs() -> list[dict[str, Any]]:
        rows, _total = store.list(None, 0, limit, kind=VIEWED_KINDS)
        return [job_entry(r) for r in rows]

    def paths(job_id: str) -> list[Path]:
        return [store.result_path(job_id), store.partial_path(job_id)]

    def plans(job_id: str) -> Path:
        # only a plan job has this folder: for any other job the viewer finds none there
        return plan_dir(store.data_dir, job_id)

    return ResultFilesSource(list_jobs, paths, plan_dir=plans)
