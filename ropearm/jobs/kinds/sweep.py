"""The ``sweep`` kind: a parameter sweep over a base job of a sweepable kind (docs/sweeps.md),
run by :mod:`ropearm.sweep` on Dask. It builds no one model: each worker keeps its own.

:mod:`ropearm.sweep` runs its tasks through this package, so the functions here import it
when a sweep is checked or run (a job process of another kind never loads it)."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

from ...dynamics.topology import Topology
from ...enums import SweepMode, SweepPlot
from ...model.description import ModelDescription
from .. import registry
from ..pipeline import check_model_size
from ..types import JobLimits, JobOutcome, RunContext


class SweepJob(BaseModel):
    """A sweep: a base job, the parameters to vary and the figures to collect (docs/sweeps.md;
    validated in full by :func:`ropearm.sweep.load_spec`)."""

    model_config = ConfigDict(extra="forbid", strict=True)

    format: Literal["ropearm.sweep/1"] = "ropearm.sweep/1"
    name: str = Field("sweep", description="1-100 characters of A-Z a-z 0-9 _ . + -")
    description: str = ""
    job: dict[str, Any] = Field(
        description="the base job: kind (simulation, modal, stability) and its fields, as "
        "for POST /v1/simulations, /v1/modal or /v1/stability",
        examples=[{"kind": "modal", "preset": "small"}],
    )
    parameters: list[dict[str, Any]] = Field(
        description="each: path (a job field such as kc_scale, or a model-description path "
        "such as driving_ropes[*].youngs_modulus_pa, or a list of them), optional name, "
        "apply (set or scale) and values, linspace [a, b, n] or geomspace [a, b, n] "
        "(uniform / loguniform [a, b] in random mode)",
        examples=[[{"path": "kc_scale", "values": [1, 10]}]],
    )
    figures: list[str] | None = Field(
        None, description="figures to collect (default: the job kind's usual figures)"
    )
    mode: SweepMode = "grid"
    samples: int | None = Field(None, ge=1, description="random mode: number of tasks")
    seed: int | None = Field(None, ge=0, description="random mode: seed")
    retries: int = Field(2, ge=0, le=10, description="attempts after a task's first failure")
    batch_size: int | None = Field(None, ge=1, le=10_000, description="tasks per Dask task")
    plot: SweepPlot = "generic"


def normalise(job: SweepJob) -> dict[str, Any]:
    return job.model_dump(exclude_none=True)


def _loaded(job: SweepJob, limits: JobLimits):
    from ...sweep.spec import load_spec

    return load_spec(normalise(job), task_limit=limits.max_sweep_tasks, max_steps=limits.max_steps)


def check(job: SweepJob, limits: JobLimits) -> float:
    loaded = _loaded(job, limits)
    # a sweep's parameters never change the topology: its base model's size is all
    check_model_size(Topology.of(ModelDescription.from_dict(loaded.model)), limits)
    return float(loaded.n_tasks)


def label(job: SweepJob) -> str:
    return f"sweep {job.name}"


def run(job: SweepJob, ctx: RunContext) -> JobOutcome:
    from ...sweep.runner import run_sweep

    if ctx.out is None:
        raise ValueError("out: a sweep job needs the directory of its results")
    progress = ctx.progress
    task_progress = None
    if progress is not None:

        def task_progress(done: int, total: int) -> None:
            progress("tasks", done / max(total, 1), float(done))

    res = run_sweep(_loaded(job, ctx.limits), ctx.out, progress=task_progress, **ctx.options)
    summary = {
        "counts": res.counts,
        "executed": res.executed,
        "resumed": res.resumed,
        "wall_s": res.wall_s,
        "executor": res.executor,
    }
    return JobOutcome("sweep", res, summary, res.complete, "" if res.complete else "incomplete")


KIND = registry.register(
    registry.JobKind(
        name="sweep",
        spec=SweepJob,
        check=check,
        label=label,
        run=run,
        normalise=normalise,
        result=registry.ResultFiles(
            suffix="", folder="sweeps", written_by_run=True, write=None, read=None
        ),
        resumable=True,
        failed_run_fails_job=False,
        collection="sweeps",
        progress_stage="tasks",
    )
)
