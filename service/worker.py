"""Entry point of a job process. The executor lowers the process's priority (nice 10) right
after it starts it, before the process imports numpy, CasADi and ropearm, so that even its
start-up leaves the API responsive. The process caps its address space (and its
compiler's) at ``ROPEARM_MAX_JOB_MEMORY_BYTES`` first thing. It leads its own process
group, so that cancelling a job also ends whatever the job started (its compiler, a sweep's
local Dask workers), and it asks the kernel to kill it when the server dies (Linux), so
that a job is never left running after a crash while the next start re-queues or fails it
(Dask's worker processes end with their parent by themselves)."""

from __future__ import annotations

import os
import signal

PR_SET_PDEATHSIG = 1


def _die_with_parent(parent: int) -> None:
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    except (OSError, AttributeError):
        return  # not Linux: a job may outlive a crashed server
    if os.getppid() != parent:  # the server died before the call
        os._exit(1)


def limit_memory(max_bytes: int | None) -> None:
    """Cap the address space of this process and of everything it starts (the C compiler
    included) at ``max_bytes``: an allocation beyond it fails (MemoryError in Python, the
    compiler stops) instead of the kernel's out-of-memory killer choosing a victim."""
    if max_bytes:
        import resource

        resource.setrlimit(resource.RLIMIT_AS, (max_bytes, max_bytes))


def main(job_id: str, kind: str, spec: dict, data_dir: str, limits: dict, parent: int) -> None:
    os.setsid()
    _die_with_parent(parent)
    limit_memory(limits.get("max_job_memory_bytes"))
    from .runner import run_job

    run_job(job_id, kind, spec, data_dir, limits)
