"""``/v1/simulations``: submit, list, poll, cancel, and download results."""

from __future__ import annotations

from fastapi import HTTPException, Query, Request

from ropearm.jobs import SimulationJob

from ...views import JobList, JobView
from ..collection import job_routes
from ..context import context, get_job
from ..results import ResultFormat, result_response, result_responses

router = job_routes(
    "simulation",
    "/v1/simulations",
    SimulationJob,
    JobView,
    JobList,
    submit_doc="A simulation: checked in full before it is queued (422 naming the field).",
    cancel_doc="Cancels a queued or running simulation (its job process is killed at "
    "once); deletes a finished one with its result files.",
)


@router.get("/{job_id}/result", responses=result_responses())
def result(
    job_id: str,
    request: Request,
    format: ResultFormat | None = None,
    decimation: int = Query(1, ge=1, le=10**6),
):
    ctx = context(request)
    job = get_job(ctx, job_id, "simulation")
    path = ctx.store.result_path(job_id)
    if job["status"] not in ("succeeded", "failed") or not path.is_file():
        raise HTTPException(409, f"job is {job['status']}; no result")
    return result_response(ctx, path, job_id, request, format, decimation)
