"""The ``stability`` kind: the explicit Runge-Kutta step bound (paper Sec. 4), predicted and
optionally measured by bisection on simulations of Numerical Example 1."""

from __future__ import annotations

from pydantic import Field, StrictBool

from ...model import checks as ck
from ...model.errors import ModelError
from ...sim.tableaux import tableau
from ...stability import NoStepBound, imaginary_axis_bound, stability_analysis
from .. import registry
from ..pipeline import checked_model, model_name
from ..specs import ExplicitMethod, ModalVariant, ModelChoice
from ..types import JobLimits, JobOutcome, RunContext


class StabilityJob(ModelChoice):
    """The explicit Runge-Kutta step bound (paper Sec. 4), predicted and optionally
    measured by bisection on simulations of Numerical Example 1."""

    variant: ModalVariant = "elastic"
    method: ExplicitMethod = "rk4"
    measure: StrictBool = Field(False, description="also bisect the step on simulations")
    t_end: float = Field(1.0, gt=0.0, le=1e4, description="horizon of each bisection run (s)")
    rel_tol: float = Field(1e-3, ge=1e-9, le=0.5, description="bisection's relative tolerance")


def check(job: StabilityJob, limits: JobLimits) -> float:
    checked_model(job, limits)
    if job.measure:
        if job.variant != "elastic":
            raise ModelError("measure", "the measured bound simulates the elastic variant only")
        if imaginary_axis_bound(tableau(job.method)) == 0.0:
            raise ModelError(
                "measure",
                f"{job.method} has no stability interval on the imaginary axis: every step "
                "amplifies the undamped modes, there is no bound to measure",
            )
    return 0.0


def label(job: StabilityJob) -> str:
    return f"{model_name(job)}, stability {job.variant}"


def execute(job: StabilityJob, model, ctx: RunContext) -> JobOutcome:
    try:
        res = stability_analysis(
            model,
            job.method,
            measure=job.measure,
            variant=job.variant,
            t_end=job.t_end,
            rel_tol=job.rel_tol,
            max_steps=ctx.limits.max_steps,
        )
    except NoStepBound as exc:
        predicted = stability_analysis(model, job.method, variant=job.variant)
        return JobOutcome("stability", predicted, predicted.summary(), False, str(exc))
    return JobOutcome("stability", res, res.summary())


def check_sweep_numbers(job: dict, max_steps: int, where: str = "job") -> None:
    ck.number(f"{where}.t_end", job["t_end"], lo=0.0, lo_open=True, hi=1e4)
    ck.number(f"{where}.rel_tol", job["rel_tol"], lo=1e-9, hi=0.5)


def sweep_figures(model, spec: StabilityJob, job: dict, max_steps: int) -> tuple[dict, str, str]:
    """One task's figures: the analysis's summary without the bisection's runs."""
    outcome = execute(spec, model, RunContext())
    out = dict(outcome.summary)
    out.pop("bisection", None)
    return out, ("succeeded" if outcome.ok else "diverged"), outcome.message


SWEEP = registry.SweepFacet(
    numeric_fields=("t_end", "rel_tol"),
    figures={
        "f_max_hz": ("float", "highest natural frequency (Hz)"),
        "beta_imag": ("float", "stability interval of the method on the imaginary axis"),
        "predicted_dt_max_s": ("float", "predicted step bound beta / (2 pi f_max) (s)"),
        "measured_dt_max_s": ("float", "measure: largest stable step by bisection (s)"),
        "measured_over_predicted": ("float", "measure: measured / predicted bound"),
        "bisection_runs": ("int", "measure: simulations of the bisection"),
        "reduced_f_max_hz": ("float", "rigid-connecting: exactly constrained f_max (Hz)"),
        "reduced_predicted_dt_max_s": ("float", "rigid-connecting: its step bound (s)"),
    },
    figure_needs={
        "measured_dt_max_s": ("measure", True),
        "measured_over_predicted": ("measure", True),
        "bisection_runs": ("measure", True),
        "reduced_f_max_hz": ("variant", "rigid-connecting"),
        "reduced_predicted_dt_max_s": ("variant", "rigid-connecting"),
    },
    default_figures=("f_max_hz", "predicted_dt_max_s"),
    check_numbers=check_sweep_numbers,
    figures_of=sweep_figures,
)

KIND = registry.register(
    registry.JobKind(
        name="stability",
        spec=StabilityJob,
        check=check,
        label=label,
        execute=execute,
        **registry.WAITED_ANALYSIS,
        sweep=SWEEP,
    )
)
