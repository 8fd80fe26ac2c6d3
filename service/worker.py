"""Entry point of a job process. Light on purpose: the process lowers its priority before it
imports numpy, CasADi and ropearm, so that even its start-up leaves the API responsive."""

from __future__ import annotations

import os


def main(job_id: str, spec: dict, data_dir: str, limits: dict) -> None:
    os.nice(10)
    from .jobs import run_simulation

    run_simulation(job_id, spec, data_dir, limits)
