"""Entry point of a job process. The executor lowers the process's priority (nice 10) right
after it starts it, before the process imports numpy, CasADi and ropearm, so that even its
start-up leaves the API responsive."""

from __future__ import annotations


def main(job_id: str, spec: dict, data_dir: str, limits: dict) -> None:
    from .jobs import run_simulation

    run_simulation(job_id, spec, data_dir, limits)
