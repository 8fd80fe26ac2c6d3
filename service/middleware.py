"""Pure ASGI middleware (Starlette's ``BaseHTTPMiddleware`` costs a task per request, which
showed in the status latency under load): the request body limit and the bearer token."""

from __future__ import annotations

import hmac
import re

from ropearm.jobs import registry

from .negotiation import preferred
from .problems import MEDIA_TYPE, problem


class BodyTooLarge(Exception):
    """A streamed request body went over the limit (answered like a declared one)."""

    def __init__(self, max_bytes: int) -> None:
        super().__init__(f"request body over {max_bytes} bytes")
        self.max_bytes = max_bytes


class BodyLimit:
    """413 for a declared body over ``max_bytes``, and for a streamed one as soon as it
    exceeds it."""

    def __init__(self, app, max_bytes: int) -> None:
        self.app, self.max_bytes = app, max_bytes

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        for name, value in scope["headers"]:
            if name == b"content-length":
                if not value.isdigit() or int(value) > self.max_bytes:
                    return await self._reject(scope, receive, send)
                break
        seen = 0

        async def limited_receive():
            nonlocal seen
            message = await receive()
            seen += len(message.get("body", b""))
            if seen > self.max_bytes:
                raise BodyTooLarge(self.max_bytes)
            return message

        return await self.app(scope, limited_receive, send)

    async def _reject(self, scope, receive, send):
        response = problem(413, f"request body over {self.max_bytes} bytes", scope["path"])
        await response(scope, receive, send)


class BearerAuth:
    """Every path but ``open_paths`` needs ``Authorization: Bearer <token>`` (the scheme
    name in any case, RFC 7235; the token compared in constant time); 401 with
    ``WWW-Authenticate`` otherwise."""

    def __init__(self, app, token: str, open_paths: tuple[str, ...]) -> None:
        self.app, self.open_paths = app, open_paths
        self.expected = token.encode()

    def authorized(self, header: bytes) -> bool:
        scheme, _, given = header.strip().partition(b" ")
        return scheme.lower() == b"bearer" and hmac.compare_digest(given.strip(), self.expected)

    async def __call__(self, scope, receive, send):
        if scope["type"] == "http" and scope["path"] not in self.open_paths:
            given = next((v for k, v in scope["headers"] if k == b"authorization"), b"")
            if not self.authorized(given):
                response = problem(
                    401,
                    "missing or wrong bearer token",
                    scope["path"],
                    headers={"WWW-Authenticate": "Bearer"},
                )
                return await response(scope, receive, send)
        return await self.app(scope, receive, send)


LOOPBACK_NAMES = ("127.0.0.1", "localhost", "::1")


def host_name(header: bytes) -> str:
    """The host name of a ``Host`` header (port and IPv6 brackets removed), lower case."""
    text = header.decode("latin-1").strip().lower()
    if text.startswith("["):
        return text[1 : text.find("]")] if "]" in text else text
    return text.rsplit(":", 1)[0] if text.count(":") == 1 else text


class HostCheck:
    """421 for a request whose ``Host`` is not one of this server's names (loopback names
    and ``allowed``; ``*`` allows any): a page of another site that rebinds its DNS name to
    this machine cannot use the API, and no forged Host reaches a ``Location`` or a URL."""

    def __init__(self, app, allowed: tuple[str, ...] = ()) -> None:
        self.app = app
        self.allowed = {*LOOPBACK_NAMES, *(a.lower().strip("[]") for a in allowed)}

    async def __call__(self, scope, receive, send):
        if scope["type"] in ("http", "websocket"):
            host = next((v for k, v in scope["headers"] if k == b"host"), b"")
            if "*" not in self.allowed and host_name(host) not in self.allowed:
                response = problem(421, "this server does not serve that host name", scope["path"])
                return await response(scope, receive, send)
        return await self.app(scope, receive, send)


#: paths whose routes negotiate their own media types (results, a plan's replays and FMU
#: input file, FMUs) or serve HTML
NEGOTIATED_PATHS = re.compile(
    r"^(/v1/(simulations|sweeps)/[^/]+/result|/v1/plans/[^/]+/(replay/[^/]+|fmu_inputs\.csv)"
    r"|/v1/fmus|/docs.*|/redoc)$"
)
JSON_MEDIA = ["application/json", MEDIA_TYPE]


class AcceptCheck:
    """406 for a request to a JSON route whose ``Accept`` header (q-values honoured)
    accepts neither JSON nor problem documents; the routes in :data:`NEGOTIATED_PATHS`
    negotiate for themselves."""

    def __init__(self, app) -> None:
        self.app = app

    async def __call__(self, scope, receive, send):
        if scope["type"] == "http" and not NEGOTIATED_PATHS.match(scope["path"]):
            header = next((v for k, v in scope["headers"] if k == b"accept"), b"")
            text = header.decode("latin-1")
            if preferred(text, JSON_MEDIA) is None:
                response = problem(
                    406, f"cannot answer with {text!r}; offered: {JSON_MEDIA}", scope["path"]
                )
                return await response(scope, receive, send)
        return await self.app(scope, receive, send)


class StatusFastPath:
    """``GET /v1/<collection>/<id>`` of every kind with a collection (simulations, sweeps,
    plans, ...), the routes pollers call most, answered in pure ASGI (behind the Host, token
    and body checks, before Starlette's routing and FastAPI's request handling): the same
    bytes as the routes themselves (``status_answer``), at less cost per request, which
    shows for clients that open a new connection for every poll."""

    def __init__(self, app, answer) -> None:
        self.app, self.answer = app, answer
        # every registered kind's collection: /v1/<collection>/<uuid> -> the kind
        self.kinds = {k.collection: k.name for k in registry.kinds() if k.collection}

    async def __call__(self, scope, receive, send):
        if scope["type"] == "http" and scope["method"] == "GET":
            found = STATUS_PATH.match(scope["path"])
            if found is not None and found.group(1) in self.kinds:
                kind = self.kinds[found.group(1)]
                host = next((v for k, v in scope["headers"] if k == b"host"), b"").decode()
                base = f"{scope.get('scheme', 'http')}://{host}{scope.get('root_path', '')}/"
                status, body = self.answer(kind, found.group(2), base)
                media = b"application/json" if status == 200 else MEDIA_TYPE.encode()
                await send(
                    {
                        "type": "http.response.start",
                        "status": status,
                        "headers": [
                            (b"content-type", media),
                            (b"content-length", str(len(body)).encode()),
                        ],
                    }
                )
                return await send({"type": "http.response.body", "body": body})
        return await self.app(scope, receive, send)


STATUS_PATH = re.compile(r"^/v1/([a-z0-9-]+)/([0-9a-fA-F-]{36})$")
