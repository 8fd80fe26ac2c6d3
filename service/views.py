"""What the API reports of a job: status views (pydantic, for the OpenAPI document) and the
functions that build them from store rows."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any, Literal

from pydantic import BaseModel, Field, create_model

from ropearm.jobs import registry

from .schemas import ANSWERED, PlanSummary, SimulationSummary, SweepSummary

Status = Literal["queued", "running", "succeeded", "failed", "cancelled"]
PlanStage = Literal["build", "plan", "replay"]


class JobView(BaseModel):
    """A job's status as the API reports it (every key always there; null where it says
    so). Times are Unix seconds (UTC)."""

    model_config = ANSWERED

    id: str = Field(description="random UUID of the job")
    kind: Literal["simulation"] = "simulation"
    status: Status
    progress: float = Field(ge=0.0, le=1.0, description="fraction of the simulated time done")
    sim_time_s: float | None = Field(None, description="simulated time reached (s)")
    t_end_s: float | None = Field(None, description="simulated time requested (s)")
    eta_s: float | None = Field(None, description="estimated wall time left (s), when running")
    error: str | None = Field(None, description="why the job failed or was cancelled")
    created: float = Field(description="submission time (s since the epoch)")
    started: float | None = Field(None, description="start time (s since the epoch)")
    finished: float | None = Field(None, description="end time (s since the epoch)")
    summary: SimulationSummary | None = Field(
        None, description="conservation figures and tension range of a finished run"
    )
    url: str = Field(description="this job's status URL")


class JobList(BaseModel):
    model_config = ANSWERED

    total: int = Field(ge=0, description="jobs matching the filter")
    offset: int = Field(ge=0)
    limit: int = Field(ge=1)
    items: list[JobView]


class SweepView(BaseModel):
    """A sweep job's status (every key always there; null where it says so). Times are
    Unix seconds (UTC)."""

    model_config = ANSWERED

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
    summary: SweepSummary | None = Field(
        None, description="rows by status, tasks run, wall time, executor"
    )
    url: str = Field(description="this sweep's status URL")


class SweepList(BaseModel):
    model_config = ANSWERED

    total: int = Field(ge=0)
    offset: int = Field(ge=0)
    limit: int = Field(ge=1)
    items: list[SweepView]


class PlanView(BaseModel):
    """A plan job's status (every key always there; null where it says so): while it runs,
    its stage and the last IPOPT iteration; once it has finished, its summary. Times are
    Unix seconds (UTC)."""

    model_config = ANSWERED

    id: str = Field(description="random UUID of the plan job")
    kind: Literal["plan"] = "plan"
    status: Status
    progress: float = Field(
        ge=0.0,
        le=1.0,
        description="fraction of the current stage done: of the model build; of max_iter "
        "IPOPT iterations while planning (IPOPT usually converges sooner); of the replayed "
        "time; 1 once the job has succeeded",
    )
    stage: PlanStage | None = Field(
        None,
        description="what the job is doing: build (the model), plan (IPOPT), replay (the "
        "plan and the naive schedule on the elastic model); null before it has reported; "
        "the last stage reached once it has finished",
    )
    iteration: int | None = Field(
        None, ge=0, description="the last IPOPT iteration reported (of the current IPOPT stage)"
    )
    objective: float | None = Field(None, description="IPOPT's objective at that iteration")
    constraint_violation: float | None = Field(
        None, ge=0.0, description="IPOPT's constraint violation at that iteration"
    )
    error: str | None = Field(
        None,
        description="why the job failed ('IPOPT: <status>' when IPOPT did not converge; "
        "'field: reason' for a bad field, e.g. an unreachable goal) or was cancelled",
    )
    created: float
    started: float | None = None
    finished: float | None = None
    summary: PlanSummary | None = Field(
        None,
        description="IPOPT's status and figures, the limit violations and (when replayed) "
        "the figures of both replays; also of a plan whose IPOPT run failed",
    )
    url: str = Field(description="this plan job's status URL")


class PlanList(BaseModel):
    model_config = ANSWERED

    total: int = Field(ge=0)
    offset: int = Field(ge=0)
    limit: int = Field(ge=1)
    items: list[PlanView]


#: the status of a job of a kind without a view of its own (a kind registered by a module of
#: one's own): a :class:`JobView` without the simulated time, of any kind, its summary the
#: kind's figures
KindJobView = create_model(
    "KindJobView",
    __config__=ANSWERED,
    __doc__="The status of a job of a kind without a view of its own (every key always "
    "there; null where it says so). Times are Unix seconds (UTC).",
    **{
        name: (info.annotation, info)
        for name, info in JobView.model_fields.items()
        if name not in ("kind", "sim_time_s", "t_end_s", "summary")
    },
    kind=(str, Field(description="the job's kind")),
    summary=(dict[str, Any] | None, Field(None, description="the job's figures, once done")),
)


class KindJobList(JobList):
    items: list[KindJobView]


def collection_of(kind: str) -> str:
    """The URL segment of a kind's collection (``/v1/<collection>``; ``jobs`` for a kind
    without one)."""
    try:
        return registry.get(kind).collection or "jobs"
    except ValueError:  # a stored job of a kind this server no longer knows
        return "jobs"


def job_url(base_url: str, job: dict) -> str:
    return f"{base_url.rstrip('/')}/v1/{collection_of(job['kind'])}/{job['id']}"


def _eta(job: dict, progress: float) -> float | None:
    if job["status"] == "running" and job["started"] and progress > 0:
        elapsed = time.time() - job["started"]
        return elapsed / progress - elapsed
    return None


def _common(job: dict, base_url: str) -> dict:
    """The keys every job view has."""
    progress = float(job["progress"])
    return {
        "id": job["id"],
        "kind": job["kind"],
        "status": job["status"],
        "progress": progress,
        "eta_s": _eta(job, progress),
        "error": job["error"],
        "created": job["created"],
        "started": job["started"],
        "finished": job["finished"],
        "summary": job["summary"],  # stored JSON-safe
        "url": job_url(base_url, job),
    }


def simulation_view(job: dict, base_url: str) -> dict:
    """The :class:`JobView` of a store row."""
    return {**_common(job, base_url), "sim_time_s": job["sim_time"], "t_end_s": job["t_end"]}


def sweep_view(job: dict, base_url: str) -> dict:
    """The :class:`SweepView` of a store row (``sim_time``: tasks done, ``t_end``: tasks)."""
    return {
        **_common(job, base_url),
        "tasks_done": int(job["sim_time"]),
        "tasks_total": int(job["t_end"]),
    }


def plan_view(job: dict, base_url: str) -> dict:
    """The :class:`PlanView` of a store row (its progress ``detail``: stage, iteration,
    objective, violation; the replay figures null in a summary without a replay)."""
    common = _common(job, base_url)
    del common["eta_s"]  # IPOPT's iterations give no estimate of the time left
    detail = job.get("detail") or {}
    summary = job["summary"]
    if summary is not None:
        summary = {"plan": None, "naive": None, **summary}
    return {
        **common,
        "summary": summary,
        "stage": detail.get("stage"),
        "iteration": detail.get("iteration"),
        "objective": detail.get("objective"),
        "constraint_violation": detail.get("constraint_violation"),
    }


def kind_view(job: dict, base_url: str) -> dict:
    """The :class:`KindJobView` of a store row."""
    return _common(job, base_url)


#: the status view of each kind that has one of its own (the others: :func:`kind_view`)
VIEWS = {"simulation": simulation_view, "sweep": sweep_view, "plan": plan_view}


def view_of(kind: str) -> Callable[[dict, str], dict]:
    """The function that builds the status view of a job of ``kind``."""
    return VIEWS.get(kind, kind_view)
