"""What every route needs: the settings, the job store and the executor of this app, and the
job operations the resources share (submit, look up, list, cancel, wait)."""

from __future__ import annotations

import asyncio
import json
import uuid
from dataclasses import dataclass

from fastapi import HTTPException, Request
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import JSONResponse

from ropearm import jobs
from ropearm.model import ModelError

from ..executor import Executor
from ..negotiation import preferred
from ..problems import field_error, problem
from ..settings import Settings
from ..store import JobStore
from ..views import collection_of, view_of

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


def status_answer(ctx: ServiceContext, kind: str, job_id: str, base: str) -> tuple[int, bytes]:
    """The polled status of a job of ``kind``: (200, its view as JSON bytes) or (404, the
    error) (the route and ``middleware.StatusFastPath`` answer with it)."""
    try:
        job = get_job(ctx, job_id, kind)
    except HTTPException as exc:
        path = f"/v1/{collection_of(kind)}/{job_id}"
        return exc.status_code, problem(exc.status_code, str(exc.detail), path).body
    return 200, json.dumps(view_of(kind)(job, base)).encode()


def queue_full() -> HTTPException:
    return HTTPException(429, "the job queue is full, retry later", {"Retry-After": "5"})


def submit(ctx: ServiceContext, job: jobs.Job, key: str | None) -> tuple[dict, bool]:
    """Check ``job`` with the job core (ModelError -> 422 naming the field) and queue it:
    (row, new); 429 (HTTPException) when the queue is full. An Idempotency-Key that names
    a job answers that job (whatever the queue), if it is the same job: another body under
    the same key is 422."""
    checked = jobs.check(job, ctx.limits)
    kind = jobs.kind_of(job)
    if key:
        existing = ctx.store.by_key(key)
        if existing is not None:
            return same_job(existing, kind, checked.spec), False
    if ctx.store.count("queued") >= ctx.settings.max_queue:
        raise queue_full()
    row, new = ctx.store.create(kind, checked.spec, checked.size, key, label=jobs.label(job))
    if not new:  # the same key submitted concurrently
        return same_job(ctx.store.by_key(key), kind, checked.spec), False
    ctx.executor.notify()
    return row, new


def same_job(existing: dict, kind: str, spec: dict) -> dict:
    """``existing`` (the job an Idempotency-Key names) if it is this job; 409 for another
    kind, 422 naming the key for another body."""
    if existing["kind"] != kind:
        raise HTTPException(409, f"Idempotency-Key already names a {existing['kind']} job")
    if existing["spec"] != spec:
        raise ModelError(
            "Idempotency-Key",
            "already names a job with another body; use a new key for another job",
        )
    return existing


def submitted_answer(row: dict, new: bool, request: Request) -> JSONResponse:
    """202 with the job's view and Location (200 for an existing Idempotency-Key)."""
    view = view_of(row["kind"])(row, base_url(request))
    return JSONResponse(
        status_code=202 if new else 200, content=view, headers={"Location": view["url"]}
    )


def listing(ctx: ServiceContext, kind: str, status, offset: int, limit: int, request: Request):
    rows, total = ctx.store.list(status, offset, limit, kind=kind)
    items = [view_of(kind)(r, base_url(request)) for r in rows]
    return {"total": total, "offset": offset, "limit": limit, "items": items}


def cancel_or_delete(ctx: ServiceContext, kind: str, job_id: str, request: Request) -> dict:
    """Cancel a queued or running job of ``kind``; delete a finished one (its row and its
    files). The job's view after the cancel, or as it was before the deletion."""
    job = get_job(ctx, job_id, kind)
    if job["status"] in FINISHED:
        view = view_of(kind)(job, base_url(request))
        if not ctx.store.delete(job_id):
            raise HTTPException(409, f"{kind} changed while being deleted; try again")
        return view
    ctx.executor.cancel(job_id)
    return view_of(kind)(get_job(ctx, job_id, kind), base_url(request))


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


def client_gone(request: Request) -> JSONResponse:
    """The answer to a client that closed the request (nginx's 499; nobody reads it)."""
    return problem(499, "client closed the request", request.url.path)


def negotiated(request: Request, media: dict[str, str]) -> str:
    """The format (``media``: media type -> format; the first is the default) that the
    ``Accept`` header prefers (q-values honoured); 406 when it accepts none of them."""
    header = request.headers.get("accept", "")
    choice = preferred(header, list(media))
    if choice is None:
        raise HTTPException(406, f"cannot answer with {header!r}; offered: {list(media)}")
    return media[choice]


async def run_waited(ctx: ServiceContext, job: jobs.Job, request: Request):
    """Queue ``job`` (an analysis or a step job), wait for it, answer its summary dict, or a
    response: 429, 422 naming a field the job's run found bad, 499 if the client left."""
    row, _ = await run_in_threadpool(submit, ctx, job, None)
    done = await wait_finished(ctx, row["id"], request)
    if done is None:  # the client has gone; nobody reads this
        return client_gone(request)
    if done["status"] == "succeeded":
        kind = jobs.registry.get(row["kind"])
        body = kind.result.read(ctx.store.result_location(kind, row["id"]))
        summary = body["summary"]
        if not body["ok"]:
            summary["message"] = body["message"]
        return summary
    error = done["error"] or done["status"]
    name, _, reason = error.partition(": ")
    if done["status"] == "failed" and reason and " " not in name and "Error" not in name:
        # a field the submission checks could not see
        return field_error(422, name, reason, request.url.path)
    raise HTTPException(500, f"{row['kind']} job {row['id']} {done['status']}: {error}")


async def resolve_auto_step(ctx: ServiceContext, job: jobs.Job, request: Request):
    """A job with ``dt = "auto"`` (a simulation) gets its step now (a step job in a job
    process), so that the step limit is checked before the job is accepted; other jobs as
    they are. A response instead when the step job did not give a step."""
    if getattr(job, "dt", None) != "auto":
        return job
    await run_in_threadpool(jobs.check, job, ctx.limits)  # the rest first (422 naming it)
    got = await run_waited(ctx, jobs.step_job(job), request)
    if isinstance(got, JSONResponse):
        return got
    resolved = job.model_copy(update={"dt": float(got["dt_s"])})
    try:
        await run_in_threadpool(jobs.check, resolved, ctx.limits)
    except ModelError as exc:
        raise ModelError(exc.field, f"{exc.reason} (dt = 'auto' is {got['dt_s']:.4g} s)") from None
    return resolved
