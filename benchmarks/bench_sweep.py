"""Sweep throughput benchmark (issue 8): modal tasks on 1 and 2 local Dask workers.

Run: ``python benchmarks/bench_sweep.py [--tasks 320] [--repeat 3]``. A sweep of modal analyses
of the paper preset, each task with its own driving-rope Young's modulus and K_cv scale (so
every task validates a new model description, makes a new model on the cached library and
solves the eigenproblem), runs on a ``LocalCluster`` of 1 and of 2 worker processes (one
thread each). Reported: the cold run (cluster start, the first model load in each worker, the
sweep), the warm throughput (both clusters warmed up, then ``--repeat`` sweeps on each,
alternating so that load from elsewhere on the machine hits both alike) and the speed-up of
2 workers over 1 (target >= 1.7 on a 2-core machine). The serial in-process rate is the
reference of what a task costs without Dask (NumPy may use both cores there).
"""

from __future__ import annotations

import argparse
import logging
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import print_machine


def spec(n_tasks: int, name: str = "bench", shift: int = 0) -> dict:
    """n modal tasks, each with its own model (zip: E_d and K_cv change together); ``shift``
    moves the moduli a little, so that no sweep finds another's models in the workers' cache
    of recent task models."""
    e0 = 1e11 * (1.0 + 1e-3 * shift)
    return {
        "name": name,
        "job": {"kind": "modal", "preset": "paper"},
        "mode": "zip",
        "parameters": [
            {"path": "kc_scale", "linspace": [0.5, 4.0, n_tasks]},
            {"path": "driving_ropes[*].youngs_modulus_pa", "geomspace": [e0, 4 * e0, n_tasks]},
        ],
        "figures": ["f_max_hz", "f_min_nonzero_hz"],
    }


def timed(client, tmp: Path, n_tasks: int, tag: str, shift: int) -> tuple[float, float]:
    """tasks/s of one sweep on a warm cluster, and the mean task time in the workers (s)."""
    from ropearm.sweep import load_spec, run_sweep

    s = load_spec(spec(n_tasks, f"bench-{tag}", shift))
    t0 = time.perf_counter()
    res = run_sweep(s, tmp / tag, client=client)
    wall = time.perf_counter() - t0
    assert res.counts["succeeded"] == s.n_tasks, res.counts
    return s.n_tasks / wall, statistics.mean(r["wall_s"] for r in res.rows())


def cluster(workers: int):
    from distributed import LocalCluster

    return LocalCluster(
        n_workers=workers,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address=None,
        scheduler_kwargs={"dashboard": False, "dashboard_address": "127.0.0.1:0"},
        silence_logs=logging.ERROR,
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--tasks", type=int, default=320)  # amortises the per-sweep files
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()

    import dask
    from distributed import Client

    from ropearm.sweep import load_spec, run_sweep
    from ropearm.sweep.runner import LOCAL_CLUSTER_CONFIG

    print_machine()
    with tempfile.TemporaryDirectory() as tmpdir:
        tmp = Path(tmpdir)
        s = load_spec(spec(args.tasks))
        n = s.n_tasks
        run_sweep(load_spec(spec(4)), tmp / "serial0", scheduler="serial")  # build, warm
        serial = run_sweep(s, tmp / "serial", scheduler="serial")
        task_s = statistics.mean(r["wall_s"] for r in serial.rows())
        print(
            f"  {n} modal tasks of the paper preset (each its own E_d, K_cv); serial in this "
            f"process: {n / serial.wall_s:.1f} tasks/s (one task {task_s * 1e3:.1f} ms)"
        )
        cold = {}
        for workers in (1, 2):
            t0 = time.perf_counter()
            res = run_sweep(load_spec(spec(n, shift=-workers)), tmp / f"cold-{workers}",
                            workers=workers)  # fmt: skip
            cold[workers] = n / (time.perf_counter() - t0)
            assert res.counts["succeeded"] == n
        config = {
            "distributed.scheduler.allowed-failures": 3,
            "logging.distributed": "error",
            "distributed.scheduler.http.routes": [],
            "distributed.worker.http.routes": [],
            **LOCAL_CLUSTER_CONFIG,  # what run_sweep's own local cluster uses
        }
        with (
            dask.config.set(config),
            cluster(1) as c1,
            cluster(2) as c2,
            Client(c1, set_as_default=False) as one,
            Client(c2, set_as_default=False) as two,
        ):
            clients = {1: one, 2: two}
            for w, c in clients.items():  # warm-up: each worker imports ropearm, loads the model
                run_sweep(load_spec(spec(4 * w, f"warm{w}")), tmp / f"warm-{w}", client=c,
                          batch_size=1)  # fmt: skip
            rates: dict[int, list[float]] = {1: [], 2: []}
            means: dict[int, list[float]] = {1: [], 2: []}
            for k in range(args.repeat):  # alternate, so that load from elsewhere hits both
                for w, c in clients.items():
                    rate, mean = timed(c, tmp, args.tasks, f"{w}-{k}", shift=1 + k)
                    rates[w].append(rate)
                    means[w].append(mean)
        for w in (1, 2):
            print(
                f"  {w} worker(s): cold (cluster start + sweep) {cold[w]:6.1f} tasks/s; warm "
                f"{max(rates[w]):6.1f} tasks/s best, {statistics.median(rates[w]):6.1f} median "
                f"of {args.repeat} (one task {statistics.median(means[w]) * 1e3:.1f} ms in the "
                "workers)"
            )
        for w in (1, 2):
            print(f"    {w} worker(s), every run: " + ", ".join(f"{r:.1f}" for r in rates[w]))
        pairs = [b / a for a, b in zip(rates[1], rates[2], strict=True)]
        print(
            f"  speed-up 2 workers / 1 worker, warm: best {max(rates[2]) / max(rates[1]):.2f}, "
            f"median of pairs {statistics.median(pairs):.2f} (target >= 1.7); "
            f"cold {cold[2] / cold[1]:.2f}"
        )


if __name__ == "__main__":
    main()
