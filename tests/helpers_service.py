"""A real ``ropearm serve`` process on a free loopback port, for the service's tests.

By default (``validate=None``) each response of the yielded client is checked against the
server's own OpenAPI document (``helpers_contract.ResponseValidator``, as ``client.contract``)
and the test fails at the end of the ``with`` block if one broke it; ``validate=False``, or
``ROPEARM_TEST_VALIDATE=0`` in the environment for every ``server(...)`` that does not say,
turns that off. Requests made with plain ``httpx`` (not the yielded client) are not checked.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from contextlib import contextmanager

import httpx

#: 0, false or no: do not validate the responses of a server(...) that does not say
VALIDATE_ENV = "ROPEARM_TEST_VALIDATE"


def free_port(avoid: tuple[int | None, ...] = ()) -> int:
    """A loopback port free now and not one of ``avoid`` (the kernel may hand out the port it
    just gave for another server of the same test: a viewer port picked a moment before)."""
    while True:
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            port = s.getsockname()[1]
        if port not in avoid:
            return port


@contextmanager
def server(data_dir, token=None, workers=2, extra_env=None, viewer_port=None, validate=None):
    port = free_port(avoid=(viewer_port,))
    viewer = ["--viewer-port", str(viewer_port)] if viewer_port else ["--no-viewer"]
    env = dict(
        os.environ,
        ROPEARM_DATA_DIR=str(data_dir),
        ROPEARM_WORKERS=str(workers),
        **(extra_env or {}),
    )
    env.pop("ROPEARM_API_TOKEN", None)
    if token:
        env["ROPEARM_API_TOKEN"] = token
    proc = subprocess.Popen(
        [sys.executable, "-m", "ropearm.service", "--port", str(port), *viewer],
        env=env,
        start_new_session=True,
        stderr=subprocess.PIPE,
    )
    base = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 60
    while True:
        try:
            if httpx.get(f"{base}/healthz", timeout=1.0).status_code == 200:
                break
        except httpx.TransportError:
            pass
        if proc.poll() is not None or time.monotonic() > deadline:
            raise RuntimeError(f"server did not start: {proc.stderr.read().decode()[-2000:]}")
        time.sleep(0.1)
    headers = {"Authorization": f"Bearer {token}"} if token else {}
    client = httpx.Client(base_url=base, headers=headers, timeout=30.0)
    if validate is None:
        validate = os.environ.get(VALIDATE_ENV, "").strip().lower() not in ("0", "false", "no")
    client.contract = None
    try:
        if validate:
            from helpers_contract import ResponseValidator

            client.contract = ResponseValidator.fetch(client)
            client.contract.attach(client)
        yield client, proc
        if client.contract is not None:
            client.contract.assert_clean()
    finally:
        client.close()
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGTERM)
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)


def wait_for(
    client,
    job_id,
    states=("succeeded", "failed", "cancelled"),
    timeout=120.0,
    collection="simulations",
):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        job = client.get(f"/v1/{collection}/{job_id}").json()
        if job["status"] in states:
            return job
        time.sleep(0.05)
    raise AssertionError(f"job {job_id} still {job['status']} after {timeout} s")
