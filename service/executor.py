"""Job execution: a dispatcher thread starts one worker process per running job.

At most ``workers`` jobs run at once (default: the CPU count); the rest wait in the queue,
whose length is bounded (the API answers 429 when it is full). A job process can be killed at
any moment, which makes cancellation and the wall-time limit immediate and frees the worker
slot; the store then records why the job ended.
"""

from __future__ import annotations

import contextlib
import math
import multiprocessing as mp
import os
import signal
import threading
import time

from ropearm.jobs import registry

from . import worker
from .store import JobStore

JOB_NICENESS = 10  # job processes yield the CPU to the API process
PURGE_EVERY_S = 60.0  # how often finished jobs past ROPEARM_MAX_AGE_S are deleted


def _kill_group(proc) -> None:
    """SIGKILL a job process and its process group (it calls setsid first thing; before
    that, the group is not its own yet and only the process is killed)."""
    try:
        if os.getpgid(proc.pid) == proc.pid:
            os.killpg(proc.pid, signal.SIGKILL)
            return
    except (ProcessLookupError, PermissionError):
        pass
    proc.kill()


def _rss_bytes(pid: int) -> int:
    """Resident memory of a process (bytes; 0 if it has gone or /proc is not there)."""
    try:
        with open(f"/proc/{pid}/statm") as fh:
            return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError):
        return 0


class Executor:
    def __init__(self, store: JobStore, workers: int, limits: dict) -> None:
        self.store = store
        self.workers = max(1, workers)
        self.limits = limits
        self._ctx = mp.get_context("spawn")
        self._procs: dict[str, tuple[mp.Process, float]] = {}
        self._lock = threading.Lock()
        # held while a job goes from queued to a registered process, and while cancelling
        self._transition = threading.Lock()
        self._stop = threading.Event()
        self._wake = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="ropearm-dispatch", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        self._wake.set()
        self._thread.join(timeout=5)
        with self._lock:
            for job_id, (proc, _) in list(self._procs.items()):
                _kill_group(proc)
                proc.join(timeout=5)
                self.store.set_status(
                    job_id, "failed", only_if=("running",), error="interrupted by shutdown"
                )
            self._procs.clear()

    def notify(self) -> None:
        self._wake.set()

    @property
    def running(self) -> int:
        with self._lock:
            return len(self._procs)

    def cancel(self, job_id: str) -> bool:
        """Cancel a queued or running job; True if it was cancelled."""
        with self._transition:
            if self.store.set_status(job_id, "cancelled", only_if=("queued",)):
                return True
            with self._lock:
                entry = self._procs.get(job_id)
            if entry is None:
                return False
            self._end(job_id, entry[0], "cancelled", "cancelled by request")
            return True

    def _end(self, job_id: str, proc, status: str, error: str) -> None:
        """Kill a job's process if it still runs, free its slot and record why it ended
        (a job that finished by itself has recorded its own status already)."""
        if proc.is_alive():
            _kill_group(proc)
        proc.join(timeout=1.0)
        with self._lock:
            self._procs.pop(job_id, None)
        self.store.set_status(job_id, status, only_if=("running",), error=error)
        self.store.partial_path(job_id).unlink(missing_ok=True)  # a killed job's samples so far
        self._wake.set()

    def _loop(self) -> None:
        last_purge = -math.inf
        while not self._stop.is_set():
            self._reap()
            self._dispatch()
            max_age = self.limits.get("max_age_s")
            if max_age and time.monotonic() - last_purge > PURGE_EVERY_S:
                last_purge = time.monotonic()
                self.store.purge_older_than(max_age)
            self._wake.wait(0.05)
            self._wake.clear()

    def _reap(self) -> None:
        now = time.monotonic()
        with self._lock:
            items = list(self._procs.items())
        for job_id, (proc, started) in items:
            if not proc.is_alive():
                self._end(job_id, proc, "failed", self._exit_text(proc.exitcode))
            elif now - started > self.limits["max_wall_s"]:
                self._end(
                    job_id,
                    proc,
                    "failed",
                    f"exceeded the wall-time limit of {self.limits['max_wall_s']} s",
                )

    def _exit_text(self, code: int | None) -> str:
        """Why a job process that recorded nothing ended."""
        text = f"worker process exited with code {code}"
        memory = self.limits.get("max_job_memory_bytes")
        if memory and code is not None and code < 0:  # killed by a signal
            text += f" (signal {-code}; a job may use at most {memory} bytes of memory)"
        return text

    def figures(self) -> dict:
        """The executor's figures for /healthz: slots, running jobs, their memory (resident
        bytes, from /proc) and the limits."""
        with self._lock:
            pids = [proc.pid for proc, _ in self._procs.values()]
        return {
            "workers": self.workers,
            "running": len(pids),
            "running_rss_bytes": sum(_rss_bytes(pid) for pid in pids),
            "max_job_memory_bytes": self.limits.get("max_job_memory_bytes"),
            "max_wall_s": self.limits["max_wall_s"],
        }

    def _dispatch(self) -> None:
        while self.running < self.workers and not self._stop.is_set():
            with self._transition:
                job = self.store.next_queued()
                if job is None:
                    return
                if not self.store.set_status(job["id"], "running", only_if=("queued",)):
                    continue
                proc = self._ctx.Process(
                    target=worker.main,
                    name=f"ropearm-job-{job['id']}",
                    args=(
                        job["id"],
                        job["kind"],
                        job["spec"],
                        str(self.store.data_dir),
                        {**self.limits, "job_kind_modules": registry.plugin_modules()},
                        os.getpid(),
                    ),
                    # not daemonic: a sweep's job process starts its own local Dask workers;
                    # stop() and cancel kill the job's process group
                    daemon=False,
                )
                proc.start()
                # before the child gets to its imports (a spawned child starts afresh); it may
                # already have exited, which the reaper records
                with contextlib.suppress(OSError):
                    os.setpriority(os.PRIO_PROCESS, proc.pid, JOB_NICENESS)
                with self._lock:
                    self._procs[job["id"]] = (proc, time.monotonic())
