"""The job process side: run one stored job through the job core and record how it ended.

Every kind goes through :func:`ropearm.jobs.run`. What a job leaves behind:

* simulation: ``results/<id>.npz`` (and, while it runs, ``results/<id>.partial.npz``);
* modal, stability: ``results/<id>.json``, ``{"ok", "summary", "message"}``;
* fmu: ``results/<id>.fmu``;
* sweep: ``sweeps/<id>/`` (spec, journal, tables); a sweep queued again after a restart
  resumes from its journal.

Every file is written under a temporary name and renamed into place, so a file that exists
is complete. A :class:`ModelError` (a bad field the submission checks could not see) is
recorded as ``field: reason``; anything else with its type.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

from ropearm import jobs
from ropearm.fileio import atomic_write
from ropearm.model import ModelError
from ropearm.sim.result import json_safe

from .store import JobStore


def sweep_dir(data_dir: str | Path, job_id: str) -> Path:
    return Path(data_dir) / "sweeps" / job_id


class StoreProgress:
    """Progress of a job to the store, at most every 0.2 s (and at the end)."""

    def __init__(self, store: JobStore, job_id: str) -> None:
        self.store, self.job_id, self.last = store, job_id, 0.0

    def __call__(self, stage: str, fraction: float, done: float | None) -> None:
        if done is None or stage not in ("simulate", "tasks"):
            return
        now = time.monotonic()
        if now - self.last > 0.2 or fraction >= 1.0:
            self.last = now
            self.store.set_progress(self.job_id, fraction, done)


def run_job(job_id: str, kind: str, spec: dict, data_dir: str, limits: dict) -> None:
    """Entry point of a job process (after the executor's set-up)."""
    store = JobStore(data_dir)
    try:
        job = jobs.parse(kind, spec)
        job_limits = jobs.JobLimits(**limits["job"])
        progress = StoreProgress(store, job_id)
        if kind == "simulation":
            _simulation(store, job_id, job, job_limits, progress)
        elif kind == "sweep":
            _sweep(store, job_id, job, job_limits, progress, data_dir, limits)
        elif kind == "fmu":
            out = store.output_path(job_id, ".fmu")
            jobs.run(job, limits=job_limits, out=out)
            store.set_status(job_id, "succeeded", only_if=("running",))
        else:
            _analysis(store, job_id, job, job_limits)
    except Exception as exc:
        record_failure(store, job_id, exc, limits.get("max_job_memory_bytes"))


def _simulation(store: JobStore, job_id: str, job, limits, progress) -> None:
    partial = store.partial_path(job_id)
    outcome = jobs.run(
        job, progress=progress, snapshot=lambda res: res.save(partial), limits=limits
    )
    outcome.value.save(store.result_path(job_id))
    partial.unlink(missing_ok=True)
    status = "succeeded" if outcome.ok else "failed"
    error = None if outcome.ok else outcome.message
    store.set_status(job_id, status, only_if=("running",), error=error, summary=outcome.summary)


def _analysis(store: JobStore, job_id: str, job, limits) -> None:
    outcome = jobs.run(job, limits=limits)
    body = {"ok": outcome.ok, "summary": outcome.summary, "message": outcome.message}
    atomic_write(
        store.output_path(job_id, ".json"),
        lambda tmp: Path(tmp).write_text(json.dumps(json_safe(body))),
    )
    store.set_status(job_id, "succeeded", only_if=("running",))


def _sweep(store: JobStore, job_id: str, job, limits, progress, data_dir, options: dict) -> None:
    scheduler = options.get("dask_scheduler")
    outcome = jobs.run(
        job,
        progress=progress,
        limits=limits,
        out=sweep_dir(data_dir, job_id),
        sweep_options={
            "scheduler": scheduler,
            "workers": None if scheduler else options.get("sweep_workers"),
            "resume": True,  # a sweep queued again after a restart continues from its journal
        },
    )
    store.set_status(job_id, "succeeded", only_if=("running",), summary=outcome.summary)


MEMORY_SIGNS = ("MemoryError", "out of memory", "virtual memory exhausted", "Cannot allocate")


def failure_text(exc: Exception, memory_limit: int | None = None) -> str:
    """Why a job failed: a ModelError names the field; an allocation that failed (in Python
    or in the compiler) says the memory limit; anything else its type and message."""
    if isinstance(exc, ModelError):
        return str(exc)
    text = f"{type(exc).__name__}: {exc}"
    if memory_limit and (isinstance(exc, MemoryError) or any(s in text for s in MEMORY_SIGNS)):
        return f"exceeded the memory limit of {memory_limit} bytes per job ({text[:300]})"
    return text


def record_failure(store: JobStore, job_id: str, exc: Exception, memory_limit=None) -> None:
    """A running job failed: record why (:func:`failure_text`)."""
    store.set_status(job_id, "failed", only_if=("running",), error=failure_text(exc, memory_limit))
