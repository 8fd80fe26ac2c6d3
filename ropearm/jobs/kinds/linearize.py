"""The ``linearize`` kind: the exact linear state space (A, B, C, D) at the straight arm at
rest, by automatic differentiation (:func:`ropearm.linearize.linearize`)."""

from __future__ import annotations

from pydantic import Field, StrictBool

from ...enums import RateInputs
from ...linearize import available_outputs, linearize
from ...model.errors import ModelError
from .. import registry
from ..pipeline import check_model_only, model_name, variant_options
from ..specs import Formulation, ModelChoice, Variant
from ..types import JobOutcome, RunContext


class LinearizeJob(ModelChoice):
    """The exact linear state space (A, B, C, D) at the straight arm at rest (for
    ``rigid``: every motor tension at its pretension), by automatic differentiation
    (:func:`ropearm.linearize.linearize`; the platform attitude in three local
    coordinates)."""

    variant: Variant = "elastic"
    formulation: Formulation | None = None
    outputs: list[str] = Field(
        default_factory=lambda: ["group_bending", "group_bending_rate", "tip_position"],
        min_length=1,
        max_length=64,
        description="output blocks by name (ropearm.linearize.available_outputs)",
    )
    rate_inputs: RateInputs = Field(
        "tied", description="how the reel-in rate inputs enter (docs/linearization.md)"
    )
    reduce: StrictBool = Field(
        False, description="expansion formulation: restrict to the constraint manifold"
    )


def label(job: LinearizeJob) -> str:
    return f"{model_name(job)}, linearization of {job.variant}"


def execute(job: LinearizeJob, model, ctx: RunContext) -> JobOutcome:
    known = available_outputs(model)
    for i, name in enumerate(job.outputs):
        if name not in known:
            raise ModelError(f"outputs[{i}]", f"unknown output {name!r}; known: {known}")
    ss = linearize(model, outputs=job.outputs, rate_inputs=job.rate_inputs, reduce=job.reduce)
    return JobOutcome("linearize", ss, {**ss.summary(), "state_space": ss.to_dict()})


KIND = registry.register(
    registry.JobKind(
        name="linearize",
        spec=LinearizeJob,
        check=check_model_only,
        label=label,
        execute=execute,
        model_options=variant_options,
        **registry.WAITED_ANALYSIS,
    )
)
