"""A job kind of one's own, for the tests of the registry (``tests/test_job_kinds.py``): the
total mass of a model (kg) times a factor, computed from its description (nothing built).

Importing this module registers the kind ``toy`` (collection ``/v1/toys``); the CLI, the
service and its job processes import it when ``ROPEARM_JOB_KINDS=toy_kind`` (and this
folder is on ``PYTHONPATH``). No project file names it.
"""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ConfigDict, Field

from ropearm.jobs import JobLimits, JobOutcome, RunContext, registry
from ropearm.model import ModelError, preset
from ropearm.model.presets import PRESETS

NAME = "toy"


class ToyJob(BaseModel):
    """The total mass of a preset's model times ``scale``."""

    model_config = ConfigDict(extra="forbid", strict=True)

    preset: str = Field("small", description="preset name")
    scale: float = Field(1.0, gt=0.0, le=10.0, description="factor on the mass")


def masses(data: Any) -> list[float]:
    """Every ``mass_kg`` of a model description's JSON."""
    if isinstance(data, dict):
        own = [float(data["mass_kg"])] if "mass_kg" in data else []
        return own + [m for k, v in data.items() if k != "mass_kg" for m in masses(v)]
    if isinstance(data, list):
        return [m for v in data for m in masses(v)]
    return []


def check(job: ToyJob, limits: JobLimits) -> float:
    if job.preset not in PRESETS:
        raise ModelError("preset", f"must be one of {sorted(PRESETS)}, got {job.preset!r}")
    return 0.0


def run(job: ToyJob, ctx: RunContext) -> JobOutcome:
    desc = preset(job.preset)
    if ctx.progress is not None:
        ctx.progress("toy", 0.5, 1.0)
    total = sum(masses(desc.to_dict())) * job.scale
    summary = {"total_mass_kg": total, "links": desc.n_links, "scale": job.scale}
    return JobOutcome(NAME, total, summary)


KIND = registry.register(
    registry.JobKind(
        name=NAME,
        spec=ToyJob,
        check=check,
        label=lambda job: f"{job.preset}, mass x {job.scale:g}",
        run=run,
        collection="toys",
        progress_stage="toy",
    ),
    replace=True,
)
