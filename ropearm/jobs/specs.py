"""What the job specs share: the model choice every kind of job starts from, and the
choices its fields take.

Each kind's spec is in its own module (:mod:`ropearm.jobs.kinds`); one definition for every
front end: the CLI builds specs from its options, the HTTP service takes them as request
bodies (and documents them in its OpenAPI document), the sweeps use them as their base job.
SI units; frames and layouts in docs/conventions.md. Every error names the field.
"""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ConfigDict, Field

from ..enums import (
    Codegen,
    ExplicitMethod,
    FmuMethodName,
    Formulation,
    ModalVariant,
    SimulationMethod,
    Variant,
)

__all__ = [
    "Codegen",
    "ExplicitMethod",
    "FmuMethodName",
    "Formulation",
    "ModalVariant",
    "ModelChoice",
    "SimulationMethod",
    "Variant",
]


class ModelChoice(BaseModel):
    """The model of a job: a preset by name, or a full model description (not both; neither
    means the ``paper`` preset)."""

    # strict: a number field takes numbers only (not true, not "1.5")
    model_config = ConfigDict(extra="forbid", strict=True)

    preset: str | None = Field(
        None,
        min_length=1,
        description="preset name (paper, small); or give model; neither: paper",
        examples=["paper"],
    )
    model: dict[str, Any] | None = Field(
        None, description="a full model description (JSON of `ropearm preset show NAME --json`)"
    )
    codegen: Codegen = Field(
        "auto",
        description="generated code: 'unrolled' (straight-line, fastest for small arms), "
        "'looped' (kernels in loops, builds in seconds at any size) or 'auto' (by size; "
        "docs/codegen.md)",
    )
