"""The viewer behind the same door as the API (ropearm.web.guard): the token, the Host and
the Origin checked on the page and on the WebSocket, as an attacker would try them."""

from __future__ import annotations

import http.client

import pytest
import viser
from ropearm.web import start_viewer
from websockets.exceptions import InvalidStatus
from websockets.sync.client import connect

import ropearm

TOKEN = "s3cret-token"


@pytest.fixture(scope="module")
def result(small_model) -> ropearm.SimulationResult:
    return ropearm.simulate(small_model, t_end=0.01, dt=1e-4, decimation=10)


def get(port: int, path: str, headers: dict | None = None) -> http.client.HTTPResponse:
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
    conn.request("GET", path, headers=headers or {})
    resp = conn.getresponse()
    resp.read()
    conn.close()
    return resp


def websocket(port: int, headers: dict) -> None:
    """Open and close Viser's WebSocket with these handshake headers (raises if refused)."""
    with connect(
        f"ws://127.0.0.1:{port}/",
        additional_headers=headers,
        subprotocols=[f"viser-v{viser.__version__}"],
        open_timeout=10,
        origin=None,
    ) as ws:
        ws.close()


def refused_status(port: int, headers: dict) -> int:
    with pytest.raises(InvalidStatus) as err:
        websocket(port, headers)
    return err.value.response.status_code


def test_viewer_with_a_token_refuses_everyone_without_it(result):
    with start_viewer(result, port=0, token=TOKEN) as handle:
        port = handle.port
        assert handle.url.endswith(f"?token={TOKEN}")
        assert get(port, "/").status == 401
        assert get(port, "/?token=wrong").status == 401
        signed = get(port, f"/?token={TOKEN}")
        assert signed.status == 303 and signed.getheader("Location") == "/"
        cookie = signed.getheader("Set-Cookie").split(";")[0]
        assert TOKEN not in cookie and "HttpOnly" in signed.getheader("Set-Cookie")
        assert get(port, "/", {"Cookie": cookie}).status == 200
        origin = {"Origin": f"http://127.0.0.1:{port}"}
        websocket(port, {**origin, "Cookie": cookie})  # the viewer's own page: accepted
        assert refused_status(port, origin) == 401  # no session cookie
        assert refused_status(port, {**origin, "Cookie": "ropearm_viewer=forged"}) == 401
        foreign = {"Origin": "http://evil.example", "Cookie": cookie}
        assert refused_status(port, foreign) == 403  # a cross-site WebSocket


def test_host_and_origin_are_checked_without_a_token_too(result):
    """DNS rebinding (a foreign Host) and cross-site WebSockets (a foreign Origin) are
    refused even on a viewer that needs no token."""
    with start_viewer(result, port=0) as handle:
        port = handle.port
        assert get(port, "/").status == 200
        assert get(port, "/", {"Host": f"localhost:{port}"}).status == 200
        assert get(port, "/", {"Host": f"rebound.example:{port}"}).status == 421
        websocket(port, {"Origin": f"http://127.0.0.1:{port}"})
        assert refused_status(port, {"Origin": "http://evil.example"}) == 403


def test_a_viewer_on_another_address_needs_a_token(result):
    with pytest.raises(ValueError, match=r"^host: refusing"):
        start_viewer(result, host="0.0.0.0", port=0)
