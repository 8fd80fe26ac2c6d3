"""Error responses of the API: one JSON shape for a field error, the exception handlers."""

from __future__ import annotations

import logging
import uuid

from fastapi import FastAPI, Request
from fastapi.responses import JSONResponse

from ropearm.model import ModelError

LOG = logging.getLogger("ropearm.service")

#: documented error answers: status -> meaning (every error body is JSON with a ``detail``)
ERROR_TEXTS = {
    400: "unreadable request body",
    401: "missing or wrong bearer token",
    404: "no such job or preset",
    409: "the job is not in a state for this",
    413: "request body too large",
    422: "invalid field (named in detail)",
    429: "job queue full (see Retry-After)",
}


def field_error(status: int, field: str, message: str) -> JSONResponse:
    """``{"detail": [{loc, msg, type}], "field", "message"}`` naming ``field``."""
    return JSONResponse(
        status_code=status,
        content={
            "detail": [{"loc": ["body", *field.split(".")], "msg": message, "type": "value_error"}],
            "field": field,
            "message": message,
        },
    )


def codes(*extra: int) -> dict:
    """The documented error responses of a route: 400, 401, 413, 422 and ``extra``."""
    return {c: {"description": ERROR_TEXTS[c]} for c in (400, 401, 413, 422, *extra)}


def install_handlers(app: FastAPI) -> None:
    """A :class:`ModelError` (a client's bad field, from the job core's checks) is a 422
    naming the field. Anything else that escapes a route is a server bug: 500 with an
    error id, logged with its traceback under that id, never a 4xx."""

    @app.exception_handler(ModelError)
    async def model_error(request: Request, exc: ModelError):
        return field_error(422, exc.field or "body", exc.reason)

    from .middleware import BodyTooLarge

    @app.exception_handler(BodyTooLarge)
    async def body_too_large(request: Request, exc: BodyTooLarge):
        return field_error(413, "body", str(exc))

    @app.exception_handler(Exception)
    async def server_error(request: Request, exc: Exception):
        error_id = uuid.uuid4().hex[:12]
        LOG.error("error %s on %s %s", error_id, request.method, request.url.path, exc_info=exc)
        return JSONResponse(
            status_code=500,
            content={"detail": f"internal server error (id {error_id}, in the server's log)"},
        )
