"""The ``modal`` kind: natural frequencies and mode shapes (paper Sec. 3)."""

from __future__ import annotations

from pydantic import Field, StrictBool

from ...model import checks as ck
from ...model.errors import ModelError
from .. import registry
from ..pipeline import checked_model, model_name
from ..specs import ModalVariant, ModelChoice
from ..types import JobLimits, JobOutcome, RunContext


class ModalJob(ModelChoice):
    """Natural frequencies and mode shapes (paper Sec. 3)."""

    variant: ModalVariant = "elastic"
    kc_scale: float = Field(1.0, ge=0.0, le=1e6, description="factor on K_cv")
    kd_scale: float = Field(1.0, ge=0.0, le=1e6, description="factor on K_dv")
    exact: StrictBool = Field(
        False, description="exact linearization of the dynamics instead of the paper's K_v"
    )


def check(job: ModalJob, limits: JobLimits) -> float:
    checked_model(job, limits)
    if job.exact and job.variant != "elastic":
        raise ModelError("exact", "the exact linearization is of the elastic model")
    return 0.0


def label(job: ModalJob) -> str:
    return f"{model_name(job)}, modal {job.variant}"


def execute(job: ModalJob, model, ctx: RunContext) -> JobOutcome:
    # imported here: the eigensolvers load SciPy, which a job process of another kind (and
    # the API process) never needs (0.3 s of every job's start)
    from ...modal import modal_analysis

    res = modal_analysis(
        model, kc_scale=job.kc_scale, kd_scale=job.kd_scale, exact=job.exact, variant=job.variant
    )
    return JobOutcome("modal", res, res.summary())


def check_sweep_numbers(job: dict, max_steps: int, where: str = "job") -> None:
    ck.number(f"{where}.kc_scale", job["kc_scale"], lo=0.0, hi=1e6)
    ck.number(f"{where}.kd_scale", job["kd_scale"], lo=0.0, hi=1e6)


def sweep_figures(model, spec: ModalJob, job: dict, max_steps: int) -> tuple[dict, str, str]:
    """One task's figures: the analysis's summary without the frequency list, the
    constrained f_max of the rigid-connecting variant, the paper's figures of an exact
    analysis."""
    res = execute(spec, model, RunContext()).value
    out = dict(res.summary())
    out.pop("frequencies_hz", None)
    if res.reduced is not None:
        out["reduced_f_max_hz"] = res.reduced.f_max_hz
    out.update({k: v for k, v in res.settings.items() if k.startswith(("paper_", "exact_"))})
    return out, "succeeded", ""


SWEEP = registry.SweepFacet(
    numeric_fields=("kc_scale", "kd_scale"),
    figures={
        "f_max_hz": ("float", "highest natural frequency (Hz)"),
        "f_min_nonzero_hz": ("float", "lowest nonzero natural frequency (Hz)"),
        "n_zero_modes": ("int", "frequencies below 1e-6 Hz"),
        "n_rigid_body_modes": ("int", "rigid motions among the zero modes"),
        "n_dof": ("int", "coordinates of the eigenproblem"),
        "equilibrium_residual": ("float", "largest generalized force at the rest state (N, N m)"),
        "is_equilibrium": ("bool", "whether the rest state is an equilibrium"),
        "reduced_f_max_hz": (
            "float",
            "rigid-connecting: f_max of the exactly constrained system (Hz)",
        ),
        "paper_f_max_hz": ("float", "exact: f_max of the paper's K_v (Hz)"),
        "exact_vs_paper_f_max_rel": ("float", "exact: f_max exact / paper - 1"),
    },
    figure_needs={
        "reduced_f_max_hz": ("variant", "rigid-connecting"),
        "paper_f_max_hz": ("exact", True),
        "exact_vs_paper_f_max_rel": ("exact", True),
    },
    default_figures=("f_max_hz",),
    check_numbers=check_sweep_numbers,
    figures_of=sweep_figures,
)

KIND = registry.register(
    registry.JobKind(
        name="modal",
        spec=ModalJob,
        check=check,
        label=label,
        execute=execute,
        **registry.WAITED_ANALYSIS,
        sweep=SWEEP,
    )
)
