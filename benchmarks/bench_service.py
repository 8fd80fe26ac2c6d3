"""HTTP service benchmark (issue 6): status latency under load while jobs run.

Run: ``python benchmarks/bench_service.py``. Starts the server on a free loopback port with 2
job processes, queues 8 simulation jobs, then sends bursts of status requests (all in flight
at once, from one asyncio client on the same machine) and prints the latency percentiles.
"""

from __future__ import annotations

import asyncio
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
from machine import print_machine
from test_service import _status_burst, server


def main() -> None:
    print_machine()
    job = {"preset": "small", "t_end": 2.0, "dt": 1e-4, "decimation": 10}
    with tempfile.TemporaryDirectory() as d, server(d, workers=2) as (client, _):
        ids = [client.post("/v1/simulations", json=job).json()["id"] for _ in range(8)]
        time.sleep(1.0)  # let the job processes start
        for n in (1, 20, 50, 200):
            res = asyncio.run(_status_burst(str(client.base_url), ids, n))
            lat = np.array([dt for _, dt in res]) * 1e3
            errors = sum(code != 200 for code, _ in res)
            print(
                f"  {n:4d} concurrent status requests: p50 {np.percentile(lat, 50):7.1f} ms, "
                f"p99 {np.percentile(lat, 99):7.1f} ms, errors {errors}"
            )
        running = client.get("/v1/simulations", params={"status": "running"}).json()["total"]
        print(f"  jobs running during the bursts: {running} of 2 workers")


if __name__ == "__main__":
    main()
