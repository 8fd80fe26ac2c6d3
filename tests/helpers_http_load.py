"""A lean HTTP/1.1 load generator for the service's latency test and benchmark.

Generic HTTP clients spend more CPU per request than the server does, and on a 2-core machine
the load generator shares the cores with the server, so a heavy client measures itself. This
one writes the request bytes on keep-alive connections and reads the response by its
Content-Length, nothing more.
"""

from __future__ import annotations

import asyncio
import time
from urllib.parse import urlsplit


async def _read_response(reader: asyncio.StreamReader) -> tuple[int, bytes]:
    head = await reader.readuntil(b"\r\n\r\n")
    lines = head.decode("latin-1").split("\r\n")
    status = int(lines[0].split(" ", 2)[1])
    length = 0
    for line in lines[1:]:
        name, _, value = line.partition(":")
        if name.strip().lower() == "content-length":
            length = int(value)
    body = await reader.readexactly(length) if length else b""
    return status, body


async def _rounds(
    base: str, paths: list[str], n: int, rounds: int, headers: dict[str, str], warmup: int
) -> list[tuple[int, float]]:
    url = urlsplit(base)
    extra = "".join(f"{k}: {v}\r\n" for k, v in headers.items())
    conns = [await asyncio.open_connection(url.hostname, url.port) for _ in range(n)]
    results: list[tuple[int, float]] = []

    async def one(i: int) -> tuple[int, float]:
        reader, writer = conns[i]
        request = f"GET {paths[i % len(paths)]} HTTP/1.1\r\nHost: {url.netloc}\r\n{extra}\r\n"
        t0 = time.perf_counter()
        writer.write(request.encode())
        status, _ = await _read_response(reader)
        return status, time.perf_counter() - t0

    try:
        for k in range(warmup + rounds):
            got = await asyncio.gather(*(one(i) for i in range(n)))
            if k >= warmup:
                results += got
    finally:
        for _, writer in conns:
            writer.close()
    return results


def concurrent_gets(
    base: str,
    paths: list[str],
    n: int,
    rounds: int = 1,
    headers: dict[str, str] | None = None,
    warmup: int = 0,
) -> list[tuple[int, float]]:
    """``rounds`` times, ``n`` GET requests in flight at once, one per open keep-alive
    connection (paths taken round-robin), after ``warmup`` rounds that are not reported (the
    first request of a new connection costs the server more). Returns (status code, latency
    in s) per request."""
    return asyncio.run(_rounds(base, paths, n, rounds, headers or {}, warmup))


async def _fresh(
    base: str, paths: list[str], n: int, rounds: int, headers: dict[str, str]
) -> list[tuple[int, float]]:
    url = urlsplit(base)
    extra = "".join(f"{k}: {v}\r\n" for k, v in headers.items())

    async def one(i: int) -> tuple[int, float]:
        request = (
            f"GET {paths[i % len(paths)]} HTTP/1.1\r\nHost: {url.netloc}\r\n{extra}"
            "Connection: close\r\n\r\n"
        )
        t0 = time.perf_counter()  # the connection's set-up counts
        reader, writer = await asyncio.open_connection(url.hostname, url.port)
        try:
            writer.write(request.encode())
            status, _ = await _read_response(reader)
        finally:
            writer.close()
        return status, time.perf_counter() - t0

    results: list[tuple[int, float]] = []
    for _ in range(rounds):
        results += await asyncio.gather(*(one(i) for i in range(n)))
    return results


def concurrent_fresh_gets(
    base: str,
    paths: list[str],
    n: int,
    rounds: int = 1,
    headers: dict[str, str] | None = None,
) -> list[tuple[int, float]]:
    """``rounds`` times, ``n`` GET requests at once, each on a new connection of its own
    (as a client without connection reuse makes them; the connection's set-up is part of
    the latency). Returns (status code, latency in s) per request."""
    return asyncio.run(_fresh(base, paths, n, rounds, headers or {}))
