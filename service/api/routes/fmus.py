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

from ...errors import codes
from ...strict_json import StrictJSONRoute
from ..context import ServiceContext, context, submit, wait_finished

router = APIRouter(tags=["fmus"], route_class=StrictJSONRoute)


def fmu_job_key(job: FmuJob) -> str:
    """The Idempotency-Key shared by every request for this FMU."""
    text = json.dumps(job.model_dump(), sort_keys=True)
    return "fmu:" + hashlib.sha256(text.encode()).hexdigest()[:32]


async def built_fmu(ctx: ServiceContext, job: FmuJob, request: Request) -> dict | JSONResponse:
    """The finished build job of ``job``'s FMU (an earlier one, or a new one); a failed or
    cancelled earlier build is forgotten and tried again."""
    key = fmu_job_key(job)
    for _attempt in range(2):
        answer = submit(ctx, job, key)
        if isinstance(answer, JSONResponse):
            return answer
        row, _ = answer
        done = await wait_finished(ctx, row["id"], request, cancel_on_disconnect=False)
        if done is None:
            return JSONResponse(status_code=499, content={"detail": "client closed the request"})
        if done["status"] == "succeeded":
            return done
        ctx.store.release_key(key)
    raise HTTPException(500, f"the FMU build failed: {done['error'] or done['status']}")


@router.get(
    "/v1/fmus",
    responses={
        200: {"description": "the FMU (zip)", "content": {"application/octet-stream": {}}},
        **codes(429),
    },
)
async def fmu(
    request: Request,
    preset_name: str = Query("paper", alias="preset"),
    variant: Literal["elastic", "rigid-connecting", "rigid"] = "elastic",
    fmi: Literal["2", "3"] = "2",
):
    ctx = context(request)
    job = jobs.parse("fmu", {"preset": preset_name, "variant": variant, "fmi": int(fmi)})
    done = await built_fmu(ctx, job, request)
    if isinstance(done, JSONResponse):
        return done
    path = ctx.store.output_path(done["id"], ".fmu")
    name = f"{preset_name}-{variant}-fmi{fmi}.fmu"
    return FileResponse(path, media_type="application/octet-stream", filename=name)
