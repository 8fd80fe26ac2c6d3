"""``/v1/<collection>``: the job routes of a registered kind that has a collection but no
resource file of its own (a kind of one's own, ``ROPEARM_JOB_KINDS``): submit, list, poll,
cancel (:func:`~..collection.job_routes`), and ``GET /v1/<collection>/{job_id}/result``,
the result its kind reads back (JSON, or its file)."""

from __future__ import annotations

from pathlib import Path

from fastapi import APIRouter, HTTPException, Request
from fastapi.responses import FileResponse

from ropearm.jobs import registry
from ropearm.sim.result import json_safe

from ...errors import codes
from ...schemas import BINARY_SCHEMA
from ...views import KindJobList, KindJobView
from ..collection import job_routes
from ..context import context, get_job

BINARY = "application/octet-stream"
RESULT_RESPONSES = {
    200: {
        "description": "the result as its kind reads it back: a JSON object (a kind whose "
        "figures are its result: ok, summary, message), or the result file",
        "content": {
            "application/json": {"schema": {"type": "object", "additionalProperties": True}},
            BINARY: {"schema": BINARY_SCHEMA},
        },
    },
    **codes(404, 409),
}


def kind_router(kind: registry.JobKind) -> APIRouter:
    """The routes of ``kind``'s collection."""
    router = job_routes(
        kind.name,
        f"/v1/{kind.collection}",
        kind.spec,
        KindJobView,
        KindJobList,
        submit_doc=f"A {kind.name} job: checked in full before it is queued (422 naming the "
        "field).",
        cancel_doc=f"Cancels a queued or running {kind.name} job; deletes a finished one with "
        "its result.",
    )

    @router.get("/{job_id}/result", responses=RESULT_RESPONSES, name=f"result_{kind.name}")
    def result(job_id: str, request: Request):
        ctx = context(request)
        job = get_job(ctx, job_id, kind.name)
        where = ctx.store.result_location(kind, job_id)
        if job["status"] not in ("succeeded", "failed") or not where.exists():
            raise HTTPException(409, f"job is {job['status']}; no result")
        if kind.result.read is None:
            raise HTTPException(409, f"a {kind.name} job's result is not served")
        value = kind.result.read(where)
        if isinstance(value, Path) and value.is_file():
            return FileResponse(value, media_type=BINARY, filename=value.name)
        if not isinstance(value, dict):
            raise HTTPException(409, f"a {kind.name} job's result is not served as a document")
        return json_safe(value)

    return router


def kind_routers(served_paths: set[str]) -> list[APIRouter]:
    """A router for every registered kind with a collection whose path (``/v1/<collection>``)
    is not among ``served_paths`` (the resource files' routes)."""
    return [
        kind_router(kind)
        for kind in registry.kinds()
        if kind.collection is not None and f"/v1/{kind.collection}" not in served_paths
    ]
