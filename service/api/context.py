"""What every route needs: the settings, the job store and the executor of this app, and the
job operations the resources share (submit, look up, list, cancel, wait)."""

from __future__ import annotations

import asyncio
import uuid
from dataclasses import dataclass

from fastapi import HTTPException, Request
from fastapi.responses import JSONResponse

from ropearm import jobs

from ..executor import Executor
from ..settings import Settings
from ..store import JobStore
from ..views import VIEWS

FINISHED = ("succeeded", "failed", "cancelled")
WAIT_POLL_S = 0.05


@dataclass
class ServiceContext:
    settings: Settings
    store: JobStore
    executor: Executor

    @property
    def limits(self) -> jobs.JobLimits:
        return self.settings.job_limits()


def context(request: Request) -> ServiceContext:
    return request.app.state.ctx


def base_url(request: Request) -> str:
    return str(request.base_url)


def get_job(ctx: ServiceContext, job_id: str, kind: str, with_spec: bool = False) -> dict:
    """A job of ``kind`` by id (404 otherwise)."""
    try:
        uuid.UUID(job_id)
    except ValueError:
        raise HTTPException(404, f"no such {kind} job") from None
    job = ctx.store.get(job_id, with_spec=with_spec)
    if job is None or job["kind"] != kind:
        raise HTTPException(404, f"no such {kind} job")
    return job


def queue_full() -> JSONResponse:
    return JSONResponse(
        status_code=429,
        headers={"Retry-After": "5"},
        content={"detail": "the job queue is full, retry later"},
    )


def submit(ctx: ServiceContext, job: jobs.Job, key: str | None) -> tuple[dict, bool] | JSONResponse:
    """Check ``job`` with the job core (ModelError -> 422 naming the field) and queue it;
    (row, new) or a 429 answer."""
    checked = jobs.check(job, ctx.limits)
    if ctx.store.count("queued") >= ctx.settings.max_queue:
        return queue_full()
    kind = jobs.kind_of(job)
    row, new = ctx.store.create(kind, checked.spec, checked.size, key, label=jobs.label(job))
    if row["kind"] != kind:
        raise HTTPException(409, f"Idempotency-Key already names a {row['kind']} job")
    ctx.executor.notify()
    return row, new


def submitted_answer(row: dict, new: bool, request: Request) -> JSONResponse:
    """202 with the job's view and Location (200 for an existing Idempotency-Key)."""
    view = VIEWS[row["kind"]](row, base_url(request))
    return JSONResponse(
        status_code=202 if new else 200, content=view, headers={"Location": view["url"]}
    )


def listing(ctx: ServiceContext, kind: str, status, offset: int, limit: int, request: Request):
    rows, total = ctx.store.list(status, offset, limit, kind=kind)
    items = [VIEWS[kind](r, base_url(request)) for r in rows]
    return {"total": total, "offset": offset, "limit": limit, "items": items}


def cancel(ctx: ServiceContext, kind: str, job_id: str, request: Request) -> dict:
    """Cancel a queued or running job of ``kind`` (409 otherwise); its view after."""
    job = get_job(ctx, job_id, kind)
    if job["status"] not in ("queued", "running"):
        raise HTTPException(409, f"{kind} is {job['status']}, nothing to cancel")
    ctx.executor.cancel(job_id)
    return VIEWS[kind](get_job(ctx, job_id, kind), base_url(request))


async def wait_finished(
    ctx: ServiceContext, job_id: str, request: Request, cancel_on_disconnect: bool = True
) -> dict | None:
    """Wait (without blocking the event loop) until a job has finished; its row, or None
    when the client went away first (the job is then cancelled, unless others share it)."""
    while True:
        row = ctx.store.get(job_id)
        if row is not None and row["status"] in FINISHED:
            return row
        if await request.is_disconnected():
            if cancel_on_disconnect:
                ctx.executor.cancel(job_id)
            return None
        await asyncio.sleep(WAIT_POLL_S)


def negotiated(request: Request, media: dict[str, str]) -> str:
    """The result format named by the first of ``media`` (media type -> format) that the
    ``Accept`` header mentions; JSON otherwise."""
    accept = request.headers.get("accept", "")
    return next((fmt for kind, fmt in media.items() if kind in accept), "json")
