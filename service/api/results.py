"""A simulation result file served as JSON, CSV or NPZ: the answer of
``GET /v1/simulations/{id}/result`` and of a plan's replays
(``GET /v1/plans/{id}/replay/{which}``), which are simulation results too."""

from __future__ import annotations

import io
import json
import math
import shutil
import tempfile
from pathlib import Path
from typing import Literal

import numpy as np
from fastapi import Request
from fastapi.responses import FileResponse, Response, StreamingResponse
from starlette.background import BackgroundTask

import ropearm

from ..errors import CONTENT_DISPOSITION, ParameterError, codes
from ..result_stream import json_chunks, json_size_estimate
from ..schemas import BINARY_SCHEMA, TEXT_SCHEMA, SimulationResultJSON, ref
from .context import ServiceContext, negotiated

ResultFormat = Literal["json", "csv", "npz"]
#: the media types a result is offered in (the first is the default)
RESULT_MEDIA = {"application/json": "json", "text/csv": "csv", "application/octet-stream": "npz"}


def result_responses(what: str = "the result") -> dict:
    """The documented answers of a result route."""
    return {
        200: {
            "description": f"{what} as JSON, CSV or NPZ (format, or Accept by q-value)",
            "content": {
                "application/json": {"schema": ref(SimulationResultJSON)},
                "text/csv": {"schema": TEXT_SCHEMA},
                "application/octet-stream": {"schema": BINARY_SCHEMA},
            },
            "headers": CONTENT_DISPOSITION,
        },
        **codes(404, 406, 409, 422),
    }


def result_response(
    ctx: ServiceContext,
    path: Path,
    name: str,
    request: Request,
    format: ResultFormat | None,
    decimation: int,
):
    """The result file ``path`` (a :class:`ropearm.SimulationResult`) in ``format`` (None:
    by ``Accept``) at ``decimation``; downloads are named ``name.npz`` / ``name.csv``."""
    if format is None:
        format = negotiated(request, RESULT_MEDIA)
    if format == "npz" and decimation == 1:
        return FileResponse(path, media_type="application/octet-stream", filename=f"{name}.npz")
    res = ropearm.SimulationResult.load(path)
    sel = slice(None, None, decimation)
    if format == "npz":
        buf = io.BytesIO()
        np.savez_compressed(
            buf,
            times=res.times[sel],
            states=res.states[sel],
            outputs=res.outputs[sel],
            metadata=np.array(json.dumps(res.metadata)),
        )
        return Response(
            buf.getvalue(),
            media_type="application/octet-stream",
            headers={"Content-Disposition": f'attachment; filename="{name}.npz"'},
        )
    if format == "csv":
        tmp = Path(tempfile.mkdtemp(prefix=".csv.", dir=ctx.store.results))
        sub = ropearm.SimulationResult(
            res.times[sel], res.states[sel], res.outputs[sel], res.metadata
        )
        csv = sub.to_csv(tmp / f"{name}.csv")
        return FileResponse(
            csv,
            media_type="text/csv",
            filename=f"{name}.csv",
            background=BackgroundTask(shutil.rmtree, tmp, True),
        )
    size = json_size_estimate(res, decimation)
    limit = ctx.settings.max_json_result_bytes
    if size > limit:
        raise ParameterError(
            "decimation",
            f"the JSON result would be about {size / 1e6:.3g} MB, over this server's limit "
            f"of {limit / 1e6:.3g} MB; ask for format=npz, or a decimation of at least "
            f"{math.ceil(decimation * size / limit)}",
        )
    return StreamingResponse(json_chunks(res, decimation), media_type="application/json")
