"""``/v1/plans``: planned manoeuvres (``ropearm.plan``, docs/planning.md), queued and run in a
job process like simulations: submit, list, poll (the IPOPT iteration, objective and
constraint violation while it plans; the summary once done), cancel or delete, and the
plan's files: the plan document, the replays of the plan and of the naive schedule, and
the FMU input table."""

from __future__ import annotations

from typing import Literal

from fastapi import HTTPException, Query, Request
from fastapi.responses import FileResponse

from ropearm.jobs import PlanJob
from ropearm.plan.files import FMU_INPUTS_FILE, PLAN_FILE, REPLAY_FILES

from ...errors import ATTACHMENT, codes
from ...runner import plan_dir
from ...schemas import TEXT_SCHEMA, PlanDocument, ref
from ...views import PlanList, PlanView
from ..collection import job_routes
from ..context import context, get_job, negotiated
from ..results import ResultFormat, result_response, result_responses

router = job_routes(
    "plan",
    "/v1/plans",
    PlanJob,
    PlanView,
    PlanList,
    submit_doc="A planned manoeuvre from the straight arm at rest to a goal (a tip position "
    "or the bending of every group), optimized by IPOPT and, unless replay is false, "
    "replayed with the naive schedule on the elastic model. Checked before it is queued "
    "(422 naming the field); a goal the arm cannot reach fails the job naming "
    "goal.tip_position_m and the nearest reachable point.",
    cancel_doc="Cancels a queued or running plan job (its job process is killed at once); "
    "deletes a finished one with its files.",
)


def plan_file(request: Request, job_id: str, name: str, what: str):
    """The path of a finished plan job's file ``name``; 409 when the job has none."""
    ctx = context(request)
    job = get_job(ctx, job_id, "plan")
    path = plan_dir(ctx.settings.data_dir, job_id) / name
    if job["status"] not in ("succeeded", "failed"):
        raise HTTPException(409, f"plan job is {job['status']}; no {what}")
    if not path.is_file():
        if job["status"] == "failed":
            why = f"plan job failed: {job['error']}" if job["error"] else "plan job failed"
        else:  # succeeded without this file: a replay of a job with replay false
            why = "plan job was not replayed (replay: false)"
        raise HTTPException(409, f"{why}; no {what}")
    return ctx, job, path


@router.get(
    "/{job_id}/plan.json",
    response_class=FileResponse,
    responses={
        200: {
            "description": "the plan document (its inputs are a simulation job's inputs); "
            "also of a plan whose IPOPT run failed (ipopt.status says why)",
            "content": {"application/json": {"schema": ref(PlanDocument)}},
            "headers": ATTACHMENT,
        },
        **codes(404, 409),
    },
)
def plan_document(job_id: str, request: Request):
    _ctx, _job, path = plan_file(request, job_id, PLAN_FILE, "plan document")
    return FileResponse(path, media_type="application/json", filename=f"{job_id}-plan.json")


@router.get(
    "/{job_id}/replay/{which}",
    responses=result_responses(
        "the replay on the elastic model of the plan or of the naive schedule: a simulation result,"
    ),
)
def plan_replay(
    job_id: str,
    which: Literal["plan", "naive"],
    request: Request,
    format: ResultFormat | None = None,
    decimation: int = Query(1, ge=1, le=10**6),
):
    ctx, _job, path = plan_file(request, job_id, REPLAY_FILES[which], "replay")
    name = f"{job_id}-replay-{which}"
    return result_response(ctx, path, name, request, format, decimation)


@router.get(
    "/{job_id}/fmu_inputs.csv",
    response_class=FileResponse,
    responses={
        200: {
            "description": "the schedule as an FMU input file: a time column and one "
            "rope[r].l_drive column (m) per motor (fmpy simulate --input-file)",
            "content": {"text/csv": {"schema": TEXT_SCHEMA}},
            "headers": ATTACHMENT,
        },
        **codes(404, 406, 409),
    },
)
def fmu_inputs(job_id: str, request: Request):
    _ctx, _job, path = plan_file(request, job_id, FMU_INPUTS_FILE, "FMU input file")
    negotiated(request, {"text/csv": "csv"})
    return FileResponse(path, media_type="text/csv", filename=f"{job_id}-fmu_inputs.csv")
