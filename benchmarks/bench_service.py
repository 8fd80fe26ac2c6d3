"""HTTP service benchmark (issue 6): status latency under load while jobs run.

Run: ``python benchmarks/bench_service.py``. Starts the server on a free loopback port with 2
job processes, queues 8 simulation jobs, then sends rounds of status requests, n in flight at
once on n keep-alive connections (a lean asyncio client on the same machine:
tests/helpers_http_load.py), and prints the latency percentiles and the throughput: counting
the first round on new connections, and on connections already in use (pollers keep theirs).
"""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
from helpers_http_load import concurrent_fresh_gets, concurrent_gets
from helpers_service import server
from machine import print_machine

GOAL_P99_MS = 100.0


def main() -> None:
    print_machine()
    job = {"preset": "small", "t_end": 2.0, "dt": 1e-4, "decimation": 10}
    with tempfile.TemporaryDirectory() as d, server(d, workers=2) as (client, _):
        ids = [client.post("/v1/simulations", json=job).json()["id"] for _ in range(8)]
        time.sleep(1.0)  # let the job processes start
        paths = [f"/v1/simulations/{jid}" for jid in ids]
        for n, rounds in ((1, 200), (20, 20), (50, 10), (200, 10)):
            for warmup in (0, 1):
                t0 = time.perf_counter()
                res = concurrent_gets(str(client.base_url), paths, n, rounds, warmup=warmup)
                wall = time.perf_counter() - t0
                lat = np.array([dt for _, dt in res]) * 1e3
                errors = sum(code != 200 for code, _ in res)
                kind = "kept-alive connections" if warmup else "new connections      "
                print(
                    f"  {n:4d} in flight x {rounds:3d} rounds, {kind}: "
                    f"p50 {np.percentile(lat, 50):6.1f} ms, p99 {np.percentile(lat, 99):6.1f} ms, "
                    f"max {lat.max():6.1f} ms, {(warmup + rounds) * n / wall:6.0f} req/s, "
                    f"errors {errors}"
                )
        print("  a client that opens a new connection for every request (200 at once):")
        for rounds in (5,):
            res = concurrent_fresh_gets(str(client.base_url), paths, 200, rounds)
            lat = np.array([dt for _, dt in res]) * 1e3
            p99 = np.percentile(lat, 99)
            print(
                f"   200 at once x {rounds} rounds, a new connection each: p50 "
                f"{np.percentile(lat, 50):6.1f} ms, p99 {p99:6.1f} ms, max {lat.max():6.1f} ms, "
                f"errors {sum(code != 200 for code, _ in res)}; goal p99 <= {GOAL_P99_MS:g} ms: "
                f"{'met' if p99 <= GOAL_P99_MS else 'NOT met'}"
            )
        independent_client(str(client.base_url), paths[0])
        running = client.get("/v1/simulations", params={"status": "running"}).json()["total"]
        print(f"  jobs running during the bursts: {running} of 2 workers")


def independent_client(base: str, path: str) -> None:
    """The same case from ApacheBench (``ab``, Debian's apache2-utils; a compiled client, a
    new connection for every request): 1000 requests, 200 at once."""
    ab = shutil.which("ab")
    if ab is None:
        print("  ab (apache2-utils) not installed: the independent client's figure NOT measured")
        return
    out = subprocess.run(
        [ab, "-q", "-n", "1000", "-c", "200", base.rstrip("/") + path],
        capture_output=True, text=True, timeout=120,
    ).stdout  # fmt: skip
    pct = dict(re.findall(r"^\s+(\d+)%\s+(\d+)", out, flags=re.M))
    failed = re.search(r"Failed requests:\s+(\d+)", out)
    print(
        f"   ab, 1000 requests, 200 at once, a new connection each: p50 {pct.get('50')} ms, "
        f"p99 {pct.get('99')} ms, failed {failed.group(1) if failed else '?'}"
    )


if __name__ == "__main__":
    main()
