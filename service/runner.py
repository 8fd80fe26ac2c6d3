"""The job process side: run one stored job through the job core and record how it ended.

Every kind goes through :func:`ropearm.jobs.run`, and leaves what its kind's
:class:`~ropearm.jobs.ResultFiles` say, where :meth:`JobStore.result_location` puts it:

* simulation: ``results/<id>.npz`` (and, while it runs, ``results/<id>.partial.npz``);
* modal, stability, linearize, step: ``results/<id>.json``, ``{"ok", "summary", "message"}``;
* fmu: ``results/<id>.fmu``;
* sweep: ``sweeps/<id>/`` (spec, journal, tables); a sweep queued again after a restart
  resumes from its journal;
* plan: ``plans/<id>/``: ``plan.json``, ``replay_plan.npz``, ``replay_naive.npz``,
  ``fmu_inputs.csv`` (:func:`ropearm.plan.files.save_outcome`; a plan whose IPOPT run
  failed leaves its plan document and FMU input file, and no replays).

Every file is written under a temporary name and renamed into place, so a file that exists
is complete. A :class:`ModelError` (a bad field the submission checks could not see) is
recorded as ``field: reason``; anything else with its type.
"""

from __future__ import annotations

import time
from pathlib import Path

from ropearm import jobs
from ropearm.jobs import registry
from ropearm.model import ModelError

from .store import JobStore


def sweep_dir(data_dir: str | Path, job_id: str) -> Path:
    """The folder of a sweep job's files."""
    return JobStore.location(data_dir, registry.get("sweep"), job_id)


def plan_dir(data_dir: str | Path, job_id: str) -> Path:
    """The folder of a plan job's files (``ropearm.plan.files``: plan.json, the replays,
    fmu_inputs.csv)."""
    return JobStore.location(data_dir, registry.get("plan"), job_id)


class StoreProgress:
    """Progress of a job to the store, at most every 0.2 s (and at the end).

    A job reports the fraction of its kind's ``progress_stage`` and what it has done
    (simulated time, tasks); other stages (a build) are not written. A kind with a progress
    ``detail`` (a plan job: :func:`ropearm.jobs.kinds.plan.plan_detail`) reports the
    fraction of its current stage and that detail: a new stage is written at once, the rest
    at most every 0.2 s, and :meth:`flush` writes the last one held back (a plan's final
    IPOPT iteration)."""

    def __init__(self, store: JobStore, job_id: str, kind: str | None = None) -> None:
        self.store, self.job_id, self.last = store, job_id, 0.0
        known = None if kind is None else registry.get(kind)
        #: the stage whose ``done`` is written, and the status detail of a stage (the kind's)
        self.counted = None if known is None else known.progress_stage
        self.detail_of = None if known is None else known.progress_detail
        self.detail: dict | None = None  # the last stage and its figures
        self.pending: tuple[float, dict] | None = None

    def __call__(self, stage: str, fraction: float, done: float | None) -> None:
        if self.detail_of is not None:
            detail = self.detail_of(stage)
            return None if detail is None else self._detailed(fraction, detail)
        if done is None or stage != self.counted:
            return
        now = time.monotonic()
        if now - self.last > 0.2 or fraction >= 1.0:
            self.last = now
            self.store.set_progress(self.job_id, fraction, done)

    def _detailed(self, fraction: float, detail: dict) -> None:
        new_stage = self.detail is None or self.detail["stage"] != detail["stage"]
        # a later stage keeps the figures of the earlier ones (the replay: the last iteration)
        self.detail = {**(self.detail or {}), **detail}
        now = time.monotonic()
        if new_stage or now - self.last > 0.2 or fraction >= 1.0:
            self.last, self.pending = now, None
            self.store.set_progress(self.job_id, fraction, detail=self.detail)
        else:
            self.pending = (fraction, self.detail)

    def flush(self) -> None:
        """Write the progress held back by the 0.2 s limit, if any."""
        if self.pending is not None:
            fraction, detail = self.pending
            self.pending = None
            self.store.set_progress(self.job_id, fraction, detail=detail)


def run_options(limits: dict) -> dict:
    """The front end's options of a run (a sweep's scheduler and workers; a sweep queued
    again after a restart continues from its journal)."""
    scheduler = limits.get("dask_scheduler")
    return {
        "scheduler": scheduler,
        "workers": None if scheduler else limits.get("sweep_workers"),
        "resume": True,
    }


def run_job(job_id: str, kind_name: str, spec: dict, data_dir: str, limits: dict) -> None:
    """Entry point of a job process (after the executor's set-up)."""
    store = JobStore(data_dir)
    try:
        # the modules of the job kinds of one's own that the server knows
        registry.load_plugins(limits.get("job_kind_modules"))
        kind = registry.get(kind_name)
        job = jobs.parse(kind_name, spec)
        files = kind.result
        dest = store.result_location(kind, job_id)
        partial = store.partial_path(job_id)
        snapshot = None
        if files.snapshot is not None:

            def snapshot(value) -> None:
                files.snapshot(value, partial)

        progress = StoreProgress(store, job_id, kind.name)
        outcome = jobs.run(
            job,
            progress=progress,
            snapshot=snapshot,
            limits=jobs.JobLimits(**limits["job"]),
            out=dest if files.written_by_run else None,
            options=run_options(limits),
        )
        progress.flush()
        if files.write is not None:
            files.write(outcome, dest)
        partial.unlink(missing_ok=True)
        record_outcome(store, job_id, kind, outcome)
    except Exception as exc:
        record_failure(store, job_id, exc, limits.get("max_job_memory_bytes"))


def record_outcome(store: JobStore, job_id: str, kind: registry.JobKind, outcome) -> None:
    """A job ran: succeeded, or failed when its run was not ``ok`` and its kind says so
    (the others record that in their result)."""
    failed = not outcome.ok and kind.failed_run_fails_job
    error = (outcome.message or f"the {kind.name} job failed") if failed else None
    summary = outcome.summary if kind.summary_in_status else None
    store.set_status(
        job_id,
        "failed" if failed else "succeeded",
        only_if=("running",),
        error=error,
        summary=summary,
    )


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
