"""Sweep jobs of the service: the same spec as ``ropearm sweep`` (docs/sweeps.md), run in a
job process on the same executor choice as the CLI: a local Dask cluster by default, or the
Dask scheduler at ``ROPEARM_DASK_SCHEDULER`` (``tcp://host:port``).

A sweep's files live in ``ROPEARM_DATA_DIR/sweeps/<id>/`` (spec, journal, table.csv,
table.parquet). In the store, a sweep's ``sim_time`` column counts the tasks done and
``t_end`` the tasks in all. A sweep that was running when the server stopped is queued
again and resumes from its journal, so the tasks it finished are not run twice.
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

from .jobs import Status


class SweepBody(BaseModel):
    """A sweep: a base job, the parameters to vary and the figures to collect."""

    model_config = ConfigDict(extra="forbid")

    format: Literal["ropearm.sweep/1"] = "ropearm.sweep/1"
    name: str = Field("sweep", description="1-100 characters of A-Z a-z 0-9 _ . + -")
    description: str = ""
    job: dict[str, Any] = Field(
        description="the base job: kind (simulation, modal, stability) and its fields, as "
        "for POST /v1/simulations, /v1/modal or /v1/stability",
        examples=[{"kind": "modal", "preset": "small"}],
    )
    parameters: list[dict[str, Any]] = Field(
        description="each: path (a job field such as kc_scale, or a model-description path "
        "such as driving_ropes[*].youngs_modulus_pa, or a list of them), optional name, "
        "apply (set or scale) and values, linspace [a, b, n] or geomspace [a, b, n] "
        "(uniform / loguniform [a, b] in random mode)",
        examples=[[{"path": "kc_scale", "values": [1, 10]}]],
    )
    figures: list[str] | None = Field(
        None, description="figures to collect (default: the job kind's usual figures)"
    )
    mode: Literal["grid", "zip", "random"] = "grid"
    samples: int | None = Field(None, ge=1, description="random mode: number of tasks")
    seed: int | None = Field(None, ge=0, description="random mode: seed")
    retries: int = Field(2, ge=0, le=10, description="attempts after a task's first failure")
    batch_size: int | None = Field(None, ge=1, le=10_000, description="tasks per Dask task")
    plot: Literal["generic", "fmax-vs-stiffness", "step-bound-vs-modulus"] = "generic"


class SweepView(BaseModel):
    """A sweep job's status. Times are Unix seconds (UTC)."""

    id: str = Field(description="random UUID of the sweep")
    kind: Literal["sweep"] = "sweep"
    status: Status
    progress: float = Field(ge=0.0, le=1.0, description="fraction of the tasks done")
    tasks_done: int = Field(ge=0, description="tasks with a row in the table")
    tasks_total: int = Field(ge=0, description="tasks of the sweep")
    eta_s: float | None = Field(None, description="estimated wall time left (s), when running")
    error: str | None = Field(None, description="why the sweep failed or was cancelled")
    created: float
    started: float | None = None
    finished: float | None = None
    summary: dict[str, Any] | None = Field(
        None, description="rows by status, tasks run, wall time, executor"
    )
    url: str = Field(description="this sweep's status URL")


class SweepList(BaseModel):
    total: int = Field(ge=0)
    offset: int = Field(ge=0)
    limit: int = Field(ge=1)
    items: list[SweepView]


def check_sweep(body: SweepBody, max_steps: int, max_tasks: int) -> tuple[dict, int]:
    """Validate the spec before anything runs (ModelError naming the field); the spec as
    given and its number of tasks."""
    from ropearm.sweep import load_spec

    data = body.model_dump(exclude_none=True)
    spec = load_spec(data, task_limit=max_tasks, max_steps=max_steps)
    return data, len(spec.tasks)


def sweep_dir(data_dir: str | Path, job_id: str) -> Path:
    return Path(data_dir) / "sweeps" / job_id


def scheduler_address() -> str | None:
    """The Dask scheduler sweeps run on (``ROPEARM_DASK_SCHEDULER``), or None: local."""
    return os.environ.get("ROPEARM_DASK_SCHEDULER") or None


def run_sweep_job(job_id: str, spec: dict, data_dir: str, limits: dict) -> None:
    """Entry point of a sweep's job process: run (or resume) it, record how it ended."""
    from ropearm.sweep import run_sweep

    from .jobs import record_failure
    from .store import JobStore

    store = JobStore(data_dir)
    out = sweep_dir(data_dir, job_id)
    last = [0.0]

    def progress(done: int, total: int) -> None:
        now = time.monotonic()
        if now - last[0] > 0.2 or done >= total:
            last[0] = now
            store.set_progress(job_id, done / max(total, 1), float(done))

    try:
        scheduler = scheduler_address()
        result = run_sweep(
            spec,
            out,
            scheduler=scheduler,
            workers=None if scheduler else limits.get("sweep_workers"),
            resume=True,  # a sweep queued again after a restart continues from its journal
            progress=progress,
        )
        summary = {
            "counts": result.counts,
            "executed": result.executed,
            "resumed": result.resumed,
            "wall_s": result.wall_s,
            "executor": result.executor,
        }
        store.set_status(job_id, "succeeded", only_if=("running",), summary=summary)
    except Exception as exc:
        record_failure(store, job_id, exc)
