"""``/v1/fmus``: FMI co-simulation units of a preset, built in a job process.

Requests for the same FMU share one build job (its Idempotency-Key is the FMU's spec), and
the FMU file a finished build leaves is never rewritten, so any number of concurrent
downloads read the same complete file.
"""

from __future__ import annotations

import hashlib
import json
from typing import Literal

from fastapi import APIRouter, HTTPException, Query, Request
from fastapi.responses import FileResponse, JSONResponse

from ropearm import jobs
from ropearm.jobs import FmuJob
from ropearm.model import ModelError

from ...errors import ATTACHMENT, ParameterError, codes
from ...schemas import BINARY_SCHEMA
from ...strict_json import StrictJSONRoute
from ..context import ServiceContext, client_gone, context, submit, wait_finished

router = APIRouter(tags=["fmus"], route_class=StrictJSONRoute)
QUERY_PARAMETERS = ("preset", "variant", "fmi")
BINARY = "application/octet-stream"


def fmu_job_key(job: FmuJob) -> str:
    """The Idempotency-Key shared by every request for this FMU."""
    text = json.dumps(job.model_dump(), sort_keys=True)
    return "fmu:" + hashlib.sha256(text.encode()).hexdigest()[:32]


async def built_fmu(ctx: ServiceContext, job: FmuJob, request: Request) -> dict | JSONResponse:
    """The finished build job of ``job``'s FMU (an earlier one, or a new one); a failed or
    cancelled earlier build is forgotten and tried again."""
    key = fmu_job_key(job)
    for _attempt in range(2):
        row, _ = submit(ctx, job, key)
        done = await wait_finished(ctx, row["id"], request, cancel_on_disconnect=False)
        if done is None:
            return client_gone(request)
        if done["status"] == "succeeded":
            return done
        ctx.store.release_key(key)
    raise HTTPException(500, f"the FMU build failed: {done['error'] or done['status']}")


@router.get(
    "/v1/fmus",
    response_class=FileResponse,
    responses={
        200: {
            "description": "the FMU (zip)",
            "content": {BINARY: {"schema": BINARY_SCHEMA}},
            "headers": ATTACHMENT,
        },
        **codes(422, 429),
    },
)
async def fmu(
    request: Request,
    preset_name: str = Query("paper", alias="preset"),
    variant: Literal["elastic", "rigid-connecting", "rigid"] = "elastic",
    fmi: Literal["2", "3"] = "2",
):
    ctx = context(request)
    try:  # every field of this job is a query parameter: a bad one is named there
        job = jobs.parse("fmu", {"preset": preset_name, "variant": variant, "fmi": int(fmi)})
        jobs.check(job, ctx.limits)
    except ModelError as exc:
        if exc.field in QUERY_PARAMETERS:
            raise ParameterError(exc.field, exc.reason, "query") from None
        raise
    done = await built_fmu(ctx, job, request)
    if isinstance(done, JSONResponse):
        return done
    path = ctx.store.result_location(jobs.registry.get("fmu"), done["id"])
    name = f"{preset_name}-{variant}-fmi{fmi}.fmu"
    return FileResponse(path, media_type=BINARY, filename=name)
