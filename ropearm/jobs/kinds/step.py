"""The ``step`` kind: the automatic step of a simulation (``dt = "auto"``), which the
service resolves before it accepts a simulation, so that the step limit is checked at
submission."""

from __future__ import annotations

from ...stability import auto_step
from .. import registry
from ..pipeline import check_model_only, model_name, variant_options
from ..specs import Formulation, ModelChoice, SimulationMethod, Variant
from ..types import JobOutcome, RunContext


class StepJob(ModelChoice):
    """The automatic step (``dt = "auto"``) of a simulation of this model, variant and
    method: :func:`ropearm.stability.auto_step`. The service resolves ``auto`` with it
    before it accepts a simulation, so that the step limit is checked at submission."""

    variant: Variant = "elastic"
    formulation: Formulation | None = None
    method: SimulationMethod = "rk4"


def step_job(job) -> StepJob:
    """The job that resolves ``dt = "auto"`` of a simulation job (its model, variant,
    formulation and method)."""
    return StepJob(**job.model_dump(include=set(StepJob.model_fields)))


def label(job: StepJob) -> str:
    return f"{model_name(job)}, automatic step of {job.variant} {job.method}"


def execute(job: StepJob, model, ctx: RunContext) -> JobOutcome:
    dt = auto_step(model, job.method)
    return JobOutcome("step", dt, {"dt_s": dt, "method": job.method, "variant": job.variant})


KIND = registry.register(
    registry.JobKind(
        name="step",
        spec=StepJob,
        check=check_model_only,
        label=label,
        execute=execute,
        model_options=variant_options,
        **registry.WAITED_ANALYSIS,
    )
)
