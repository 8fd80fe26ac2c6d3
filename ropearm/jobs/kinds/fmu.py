"""The ``fmu`` kind: an FMI 2.0 / 3.0 co-simulation FMU of the model (docs/fmu.md)."""

from __future__ import annotations

from pathlib import Path

from pydantic import Field, StrictBool

from ...enums import IMPLICIT_METHODS, FmiVersion, fmu_method
from ...model.errors import ModelError
from .. import registry
from ..pipeline import checked_model, model_name, variant_options
from ..specs import FmuMethodName, Formulation, ModelChoice, Variant
from ..types import JobLimits, JobOutcome, RunContext


class FmuJob(ModelChoice):
    """An FMI 2.0 / 3.0 co-simulation FMU."""

    variant: Variant = "elastic"
    formulation: Formulation | None = None
    fmi: FmiVersion = 2
    method: FmuMethodName = "rk4"
    internal_step: float | None = Field(
        None,
        gt=0.0,
        le=1.0,
        description="internal step (s); default: ropearm.stability.auto_step on a 1 ms grid",
    )
    friction: StrictBool = Field(
        True, description="capstan friction tunable in the FMU (False: left out, faster)"
    )


def model_options(job: FmuJob) -> dict:
    implicit = fmu_method(job.method) in IMPLICIT_METHODS
    return variant_options(job, capstan=True if job.friction else None, jacobian=implicit)


def check(job: FmuJob, limits: JobLimits) -> float:
    _, top = checked_model(job, limits)
    if fmu_method(job.method) in IMPLICIT_METHODS and top.formulation == "expansion":
        raise ModelError("method", "implicit needs the reduced formulation of the rigid variants")
    return 0.0


def label(job: FmuJob) -> str:
    return f"{model_name(job)}, {job.variant}, FMI {job.fmi}"


def execute(job: FmuJob, model, ctx: RunContext) -> JobOutcome:
    # imported here: the FMU builder is loaded by the job processes that build FMUs only
    from ...fmu.build import build_fmu, fmu_summary

    if ctx.out is None:
        raise ValueError("out: an FMU job needs the path of the FMU to write")
    path = build_fmu(
        model,
        ctx.out,
        fmi=job.fmi,
        method=job.method,
        internal_step=job.internal_step,
        progress=ctx.stage_progress("fmu"),
    )
    return JobOutcome("fmu", Path(path), fmu_summary(path))


KIND = registry.register(
    registry.JobKind(
        name="fmu",
        spec=FmuJob,
        check=check,
        label=label,
        execute=execute,
        model_options=model_options,
        result=registry.ResultFiles(suffix=".fmu", written_by_run=True, write=None, read=Path),
        **registry.WAITED_ANALYSIS,
    )
)
