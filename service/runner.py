"""The job process side: run one stored job through the job core and record how it ended.

Every kind goes through :func:`ropearm.jobs.run`. What a job leaves behind:

* simulation: ``results/<id>.npz`` (and, while it runs, ``results/<id>.partial.npz``);
* modal, stability: ``results/<id>.json``, ``{"ok", "summary", "message"}``;
* fmu: ``results/<id>.fmu``;
* sweep: ``sweeps/<id>/`` (spec, journal, tables); a sweep queued again after a restart
  resumes from its journal;
* plan: ``plans/<id>/`` (:func:`plan_dir`): ``plan.json``, ``replay_plan.npz``,
  ``replay_naive.npz``, ``fmu_inputs.csv`` (:func:`ropearm.plan.files.save_outcome`; a plan
  whose IPOPT run failed leaves its plan document and FMU input file, and no replays).

Every file is written under a temporary name and renamed into place, so a file that exists
is complete. A :class:`ModelError` (a bad field the submission checks could not see) is
recorded as ``field: reason``; anything else with its type.
"""

from __future__ import annotations

import json
import re
import time
from pathlib import Path

from ropearm import jobs
from ropearm.fileio import atomic_write
from ropearm.model import ModelError
from ropearm.sim.result import json_safe

from .store import JobStore


def sweep_dir(data_dir: str | Path, job_id: str) -> Path:
    return Path(data_dir) / "sweeps" / job_id


def plan_dir(data_dir: str | Path, job_id: str) -> Path:
    """The folder of a plan job's files (``ropearm.plan.files``: plan.json, the replays,
    fmu_inputs.csv)."""
    return Path(data_dir) / "plans" / job_id


#: the job core's progress stage of one IPOPT iteration of a plan
PLAN_ITERATION = re.compile(
    r"^plan: iteration (?P<iteration>\d+), objective (?P<objective>\S+), "
    r"violation (?P<violation>\S+)$"
)


def _number(text: str) -> float | None:
    try:
        return float(text)
    except ValueError:
        return None


def plan_detail(stage: str) -> dict | None:
    """What a plan job's progress ``stage`` says (the store's ``detail`` of the job):
    ``{"stage": "build" | "plan" | "replay"}``, with ``iteration``, ``objective`` and
    ``constraint_violation`` for an IPOPT iteration; None for any other stage."""
    found = PLAN_ITERATION.match(stage)
    if found is not None:
        return {
            "stage": "plan",
            "iteration": int(found["iteration"]),
            "objective": _number(found["objective"]),
            "constraint_violation": _number(found["violation"]),
        }
    if stage == "replay":
        return {"stage": "replay"}
    if stage.startswith("build"):
        return {"stage": "build"}
    return None


class StoreProgress:
    """Progress of a job to the store, at most every 0.2 s (and at the end).

    Simulations and sweeps report the fraction and the simulated time or tasks done. A plan
    job reports the fraction of its current stage and a ``detail`` (:func:`plan_detail`):
    a new stage is written at once, the IPOPT iterations and the replay's fraction at most
    every 0.2 s, and :meth:`flush` writes the last one held back (the final iteration)."""

    def __init__(self, store: JobStore, job_id: str, kind: str | None = None) -> None:
        self.store, self.job_id, self.last = store, job_id, 0.0
        self.kind = kind
        self.detail: dict | None = None  # a plan job's last stage, iteration, objective...
        self.pending: tuple[float, dict] | None = None

    def __call__(self, stage: str, fraction: float, done: float | None) -> None:
        if self.kind == "plan":
            detail = plan_detail(stage)
            return None if detail is None else self._plan(fraction, detail)
        if done is None or stage not in ("simulate", "tasks"):
            return
        now = time.monotonic()
        if now - self.last > 0.2 or fraction >= 1.0:
            self.last = now
            self.store.set_progress(self.job_id, fraction, done)

    def _plan(self, fraction: float, detail: dict) -> None:
        new_stage = self.detail is None or self.detail["stage"] != detail["stage"]
        # the replay (and a build after the plan) keeps the last iteration's figures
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


def run_job(job_id: str, kind: str, spec: dict, data_dir: str, limits: dict) -> None:
    """Entry point of a job process (after the executor's set-up)."""
    store = JobStore(data_dir)
    try:
        job = jobs.parse(kind, spec)
        job_limits = jobs.JobLimits(**limits["job"])
        progress = StoreProgress(store, job_id, kind)
        if kind == "simulation":
            _simulation(store, job_id, job, job_limits, progress)
        elif kind == "sweep":
            _sweep(store, job_id, job, job_limits, progress, data_dir, limits)
        elif kind == "plan":
            _plan(store, job_id, job, job_limits, progress, data_dir)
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


def _plan(store: JobStore, job_id: str, job, limits, progress, data_dir) -> None:
    """Plan (and replay), then save the plan's files. A plan whose IPOPT run failed saves
    what it has (the plan document says IPOPT's status) and fails with ``IPOPT: status``."""
    from ropearm.plan.files import save_outcome

    outcome = jobs.run(job, progress=progress, limits=limits)
    progress.flush()
    try:
        save_outcome(outcome.value, plan_dir(data_dir, job_id))
    except Exception:
        if outcome.ok:
            raise
        # an unconverged plan that cannot be written still fails with IPOPT's status
    status = "succeeded" if outcome.ok else "failed"
    error = None if outcome.ok else (outcome.message or "the plan failed")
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
