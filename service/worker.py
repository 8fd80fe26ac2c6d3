"""Entry point of a job process. The executor lowers the process's priority (nice 10) right
after it starts it, before the process imports numpy, CasADi and ropearm, so that even its
start-up leaves the API responsive. The process leads its own process group, so that
cancelling a job also ends whatever the job started (a sweep's local Dask workers)."""

from __future__ import annotations

import os


def main(job_id: str, kind: str, spec: dict, data_dir: str, limits: dict) -> None:
    os.setsid()
    if kind == "sweep":
        from .sweeps import run_sweep_job

        run_sweep_job(job_id, spec, data_dir, limits)
    else:
        from .jobs import run_simulation

        run_simulation(job_id, spec, data_dir, limits)
