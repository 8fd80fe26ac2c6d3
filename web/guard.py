"""The viewer behind the same door as the API: token, Host and Origin checks on every
request to the Viser server (its page, its files and its WebSocket).

Viser serves its page and WebSocket with the ``websockets`` library and has no hook for
authentication, so :func:`guarded_viser` wraps the ``serve`` call Viser makes while the
server starts (a short, locked window) and puts :class:`ViewerGuard` in front of Viser's own
request handler. What the guard enforces:

* **Host** must name this viewer (``127.0.0.1``, ``localhost`` or ``[::1]`` with its port, or
  the address it is bound to): a page of another site that rebinds its DNS name to this
  machine gets 421.
* **Origin**, on the WebSocket handshake, must be this viewer's own ``http://<Host>``: a
  cross-site WebSocket from a page the user has open elsewhere gets 403.
* **Token**: when the API has one (``ROPEARM_API_TOKEN``), the first visit carries it as
  ``?token=...`` (the URL ``ropearm serve`` prints); the viewer answers with a redirect that
  sets an HttpOnly, SameSite=Strict session cookie (an HMAC of the token, never the token
  itself), and every later request, the WebSocket included, must carry that cookie: 401
  otherwise.
"""

from __future__ import annotations

import contextlib
import hashlib
import hmac
import http
import threading
from collections.abc import Callable, Iterator
from http.cookies import SimpleCookie
from typing import Any
from urllib.parse import parse_qs, urlsplit

COOKIE = "ropearm_viewer"
LOOPBACK_NAMES = ("127.0.0.1", "localhost", "[::1]")
_PATCH_LOCK = threading.Lock()


class ViewerGuard:
    """The checks of one viewer (the ``host`` it is bound to, the API's ``token``; the port
    is the one each connection came in on)."""

    def __init__(self, host: str, token: str | None) -> None:
        self.host, self.token = host, token
        self.session = (
            hmac.new(token.encode(), b"ropearm viewer session", hashlib.sha256).hexdigest()
            if token
            else None
        )

    def allowed_hosts(self, port: int) -> set[str]:
        names = set(LOOPBACK_NAMES)
        names.add(f"[{self.host}]" if ":" in self.host else self.host)
        return {f"{n}:{port}" for n in names}

    def check(self, path: str, headers: Any, port: int) -> tuple[int, str, dict[str, str]] | None:
        """None if the request may go on to Viser; else (status, text, extra headers)."""
        host = headers.get("Host", "")
        if host not in self.allowed_hosts(port):
            return 421, f"this viewer does not serve host {host!r}", {}
        if headers.get("Upgrade", "").lower() == "websocket":
            origin = headers.get("Origin")
            if origin is not None and origin != f"http://{host}":
                return 403, f"WebSocket from a foreign origin {origin!r}", {}
        if self.session is None:
            return None
        if self._has_session(headers):
            return None
        given = parse_qs(urlsplit(path).query).get("token", [""])[0]
        if given and hmac.compare_digest(given.encode(), self.token.encode()):
            target = urlsplit(path).path or "/"
            cookie = f"{COOKIE}={self.session}; HttpOnly; SameSite=Strict; Path=/"
            return 303, "signed in", {"Location": target, "Set-Cookie": cookie}
        return 401, "this viewer needs the API token: open the URL `ropearm serve` printed", {}

    def _has_session(self, headers: Any) -> bool:
        jar = SimpleCookie()
        for value in headers.get_all("Cookie") if hasattr(headers, "get_all") else []:
            with contextlib.suppress(Exception):
                jar.load(value)
        got = jar.get(COOKIE)
        return got is not None and hmac.compare_digest(got.value.encode(), self.session.encode())

    def process_request(self, inner: Callable | None) -> Callable:
        """A ``websockets`` ``process_request`` hook: the checks, then ``inner`` (Viser's)."""
        from websockets.datastructures import Headers
        from websockets.http11 import Response

        def hook(connection: Any, request: Any):
            port = int(connection.local_address[1])
            refused = self.check(request.path, request.headers, port)
            if refused is not None:
                status, text, extra = refused
                body = text.encode()
                headers = Headers(
                    {"Content-Type": "text/plain; charset=utf-8", "Content-Length": str(len(body))}
                )
                for k, v in extra.items():
                    headers[k] = v
                return Response(status, http.HTTPStatus(status).phrase, headers, body)
            return inner(connection, request) if inner is not None else None

        return hook


@contextlib.contextmanager
def guarded_viser(guard: ViewerGuard) -> Iterator[None]:
    """While the block runs (a Viser server starting), every ``websockets`` server started
    gets ``guard`` in front of its request handler."""
    import websockets.asyncio.server as ws_server

    with _PATCH_LOCK:
        real = ws_server.serve

        def serve(handler: Any, *args: Any, process_request: Any = None, **kwargs: Any):
            return real(
                handler, *args, process_request=guard.process_request(process_request), **kwargs
            )

        ws_server.serve = serve
        try:
            yield
        finally:
            ws_server.serve = real
