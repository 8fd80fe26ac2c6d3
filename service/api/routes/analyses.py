"""``/v1/modal`` and ``/v1/stability``: vibration and step-size analyses.

An analysis is a job like a simulation: checked, queued and run in a job process under the
executor's limits (never in the API process), and the request waits for it without
blocking the server; a client that goes away cancels its analysis.
"""

from __future__ import annotations

import json

from fastapi import APIRouter, HTTPException, Request
from fastapi.responses import JSONResponse

from ropearm.jobs import Job, ModalJob, StabilityJob

from ...errors import codes, field_error
from ...strict_json import StrictJSONRoute
from ..context import ServiceContext, context, submit, wait_finished

router = APIRouter(tags=["analyses"], route_class=StrictJSONRoute)


async def run_analysis(ctx: ServiceContext, job: Job, request: Request):
    """Queue ``job``, wait for it, answer its summary (or the error that ended it)."""
    answer = submit(ctx, job, None)
    if isinstance(answer, JSONResponse):
        return answer
    row, _ = answer
    done = await wait_finished(ctx, row["id"], request)
    if done is None:  # the client has gone; nobody reads this
        return JSONResponse(status_code=499, content={"detail": "client closed the request"})
    if done["status"] == "succeeded":
        body = json.loads(ctx.store.output_path(row["id"], ".json").read_text())
        summary = body["summary"]
        if not body["ok"]:
            summary["message"] = body["message"]
        return summary
    error = done["error"] or done["status"]
    name, _, reason = error.partition(": ")
    if done["status"] == "failed" and reason and " " not in name and "Error" not in name:
        return field_error(422, name, reason)  # a field the submission checks could not see
    raise HTTPException(500, f"analysis {row['id']} {done['status']}: {error}")


@router.post("/v1/modal", responses=codes(429))
async def modal(spec: ModalJob, request: Request):
    """Natural frequencies and mode shapes (paper Sec. 3)."""
    return await run_analysis(context(request), spec, request)


@router.post("/v1/stability", responses=codes(429))
async def stability(spec: StabilityJob, request: Request):
    """The explicit Runge-Kutta step bound (paper Sec. 4); with ``measure`` also measured
    by bisection on simulations (which can take a while)."""
    return await run_analysis(context(request), spec, request)
