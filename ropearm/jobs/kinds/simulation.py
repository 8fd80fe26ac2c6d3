"""The ``simulation`` kind: a fixed-step simulation in compiled code.

Defaults defined here: the initial state is Numerical Example 1's; the rigid variant, whose
input is the motor tension, holds every motor at the rope's pretension; ``dt = "auto"`` is
:func:`ropearm.stability.auto_step`. Its sweeps collect the conservation figures, the
tension range and the tip (optionally against a reference run).
"""

from __future__ import annotations

import copy
import json
import threading
from collections import OrderedDict
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import Field, field_validator

from ...dynamics.layout import output_layout
from ...enums import IMPLICIT_METHODS
from ...model import checks as ck
from ...model.description import ModelDescription
from ...model.errors import ModelError
from ...sim.feedback import check_law_shape
from ...sim.result import SimulationResult
from ...sim.signals import InputSchedule
from ...sim.simulate import METHODS, simulate
from ...sim.state import EXAMPLE1_STATE, example2_inputs, initial_state, state_vector
from ...stability import auto_step
from .. import registry
from ..pipeline import checked_model, model_name, variant_options
from ..specs import Formulation, ModelChoice, SimulationMethod, Variant
from ..types import JobLimits, JobOutcome, RunContext


class SimulationJob(ModelChoice):
    """A fixed-step simulation."""

    variant: Variant = "elastic"
    formulation: Formulation | None = Field(
        None, description="of the rigid variants: exact reduction (default) or multipliers"
    )
    method: SimulationMethod = "rk4"
    dt: float | Literal["auto"] = Field(
        3e-4,
        description="step (s), or 'auto': 0.9 x the RK4 stability bound of the variant "
        "(ropearm.stability.auto_step)",
    )
    t_end: float = Field(1.0, gt=0.0, description="simulated time (s)", examples=[1.0])
    initial_state: dict[str, Any] | None = Field(
        None, description="initial state fields (default: Numerical Example 1)"
    )
    inputs: dict[str, Any] | None = Field(
        None,
        description="drive laws and wrenches (default: none; the rigid variant holds every "
        "motor tension at the rope's pretension)",
    )
    decimation: int = Field(10, ge=1, le=10**6, description="keep every N-th step")
    energy_limit_factor: float = Field(
        1e3, gt=1.0, description="stop when the total energy exceeds this factor x its start"
    )

    @field_validator("dt")
    @classmethod
    def _dt(cls, v: Any) -> Any:
        if v != "auto" and not (isinstance(v, float | int) and v == v and 0 < v < float("inf")):
            raise ValueError("must be in (0, inf) s or 'auto'")
        return v


# ---------------------------------------------------------------------------- defaults
def drive_key(variant: str) -> str:
    """The drive channel of a variant: motor tension (N) for ``rigid``, else reel-in (m)."""
    return "motor_tension" if variant == "rigid" else "l_drive"


def drive_inputs(job: SimulationJob, description: ModelDescription) -> dict | None:
    """The job's inputs; for the rigid variant without inputs, every motor tension at the
    rope's pretension T0 (N) (Numerical Example 2 as the paper states it)."""
    if job.inputs is None and job.variant == "rigid":
        return example2_inputs(description)
    return job.inputs


def initial_state_fields(job: SimulationJob) -> dict:
    """The job's initial-state fields; Numerical Example 1's when none are given."""
    return dict(job.initial_state) if job.initial_state is not None else dict(EXAMPLE1_STATE)


def resolve_step(job: SimulationJob, model) -> float:
    """The job's step (s): ``dt``, or :func:`ropearm.stability.auto_step` for ``auto``."""
    return auto_step(model, job.method) if job.dt == "auto" else float(job.dt)


def model_options(job: SimulationJob) -> dict:
    return variant_options(job, jacobian=job.method in IMPLICIT_METHODS)


# ---------------------------------------------------------------------------- checks
def check_run_size(job: SimulationJob, dt: float, nx: int, ny: int, limits: JobLimits) -> None:
    """Steps and result size of a simulation against ``limits`` (ModelError naming the
    field to change)."""
    if dt > job.t_end:
        raise ModelError("dt", f"must be <= t_end = {job.t_end} s, got {dt!r}")
    steps = job.t_end / dt
    auto = " (dt = 'auto')" if job.dt == "auto" else ""
    if steps > limits.max_steps:
        raise ModelError(
            "t_end",
            f"t_end / dt = {steps:.3g} steps{auto} is over the limit of {limits.max_steps} "
            "steps per job",
        )
    size = (steps / job.decimation + 2) * (nx + ny) * 8
    if size > limits.max_output_bytes:
        raise ModelError(
            "decimation",
            f"the result would take {size:.3g} bytes, over the limit of "
            f"{limits.max_output_bytes} bytes; increase decimation",
        )


def check(job: SimulationJob, limits: JobLimits) -> float:
    desc, top = checked_model(job, limits)
    state_vector(top, desc, initial_state_fields(job))
    sched = InputSchedule.parse(
        drive_inputs(job, desc), top.n_ropes, drive_key=drive_key(job.variant)
    )
    if sched.feedback is not None:
        dt = None if job.dt == "auto" else float(job.dt)
        check_law_shape(sched.feedback, top, dt, "inputs.feedback")
    if job.dt != "auto":
        check_run_size(job, float(job.dt), top.nx, output_layout(top).size, limits)
    return job.t_end


def label(job: SimulationJob) -> str:
    return f"{model_name(job)}, {job.variant}, t_end {job.t_end:g} s"


# ---------------------------------------------------------------------------- running
def execute(job: SimulationJob, model, ctx: RunContext) -> JobOutcome:
    x0 = initial_state(model, initial_state_fields(job))
    inputs = drive_inputs(job, model.description)
    dt = resolve_step(job, model)
    check_run_size(job, dt, model.nx, model.y_layout.size, ctx.limits)
    progress = ctx.progress
    sim_progress = None
    if progress is not None:

        def sim_progress(fraction: float, t: float) -> None:
            progress("simulate", fraction, t)

    res = simulate(
        model,
        x0,
        t_end=job.t_end,
        dt=dt,
        inputs=inputs,
        decimation=job.decimation,
        method=job.method,
        energy_limit_factor=job.energy_limit_factor,
        progress=sim_progress,
        snapshot=ctx.snapshot,
        snapshot_every_s=ctx.limits.snapshot_s,
    )
    return JobOutcome("simulation", res, res.summary(), not res.diverged, res.message)


def write_result(outcome: JobOutcome, path: Path) -> None:
    outcome.value.save(path)


def save_snapshot(partial: SimulationResult, path: Path) -> None:
    partial.save(path)


# ---------------------------------------------------------------------------- sweeps
def check_sweep_numbers(job: dict, max_steps: int, where: str = "job") -> None:
    """A task's numbers: time, step and reference step against ``max_steps``."""
    t_end = ck.number(f"{where}.t_end", job["t_end"], lo=0.0, lo_open=True, hi=1e7)
    dt = job["dt"]
    if dt != "auto":
        dt = ck.number(f"{where}.dt", dt, lo=0.0, lo_open=True, hi=t_end)
        if t_end / dt > max_steps:
            raise ModelError(
                f"{where}.t_end",
                f"t_end / dt = {t_end / dt:.3g} steps is over the limit of {max_steps} "
                "steps per task",
            )
    ck.integer(f"{where}.decimation", job["decimation"], lo=1, hi=10**6)
    ck.number(f"{where}.energy_limit_factor", job["energy_limit_factor"], lo=1.0, lo_open=True)
    ref = job["reference_dt"]
    if ref is not None:
        ref = ck.number(f"{where}.reference_dt", ref, lo=0.0, lo_open=True, hi=t_end)
        if t_end / ref > max_steps:
            raise ModelError(
                f"{where}.reference_dt",
                f"t_end / reference_dt = {t_end / ref:.3g} steps is over the limit of "
                f"{max_steps} steps per task",
            )


def check_sweep_extra(job: dict, where: str, core_check) -> None:
    """The reference method; an implicit reference needs the model with its Jacobian."""
    ck.choice(f"{where}.reference_method", job["reference_method"], list(METHODS))
    if job["reference_method"] == "implicit-midpoint" and job["method"] != "implicit-midpoint":
        core_check({**job, "method": "implicit-midpoint"})


def sweep_uses_analyses(job: dict) -> bool:
    """A simulation's tasks need the vibration analysis for ``dt = "auto"`` only."""
    return job.get("dt") == "auto"


def sweep_needs_jacobian(job: dict) -> bool:
    """An implicit reference run needs the model with its Jacobian."""
    return job.get("reference_method") == "implicit-midpoint"


def sweep_defaults(job: dict) -> None:
    if job["initial_state"] is None:
        job["initial_state"] = copy.deepcopy(EXAMPLE1_STATE)


_REFERENCES: OrderedDict[tuple, np.ndarray] = OrderedDict()
_REFERENCES_LOCK = threading.Lock()
REFERENCE_CACHE = 16


def reference_tip(model, x0, inputs, job: dict) -> tuple[np.ndarray | None, str]:
    """The tip position at t_end of the reference run (cached per model and settings), or
    None and why when the reference run diverged."""
    key = (
        model.built.key,
        model.p.tobytes(),
        np.asarray(x0).tobytes(),
        json.dumps(inputs, sort_keys=True),
        job["t_end"],
        job["reference_dt"],
        job["reference_method"],
    )
    with _REFERENCES_LOCK:
        hit = _REFERENCES.get(key)
        if hit is not None:
            _REFERENCES.move_to_end(key)
            return hit, ""
    n = max(1, round(job["t_end"] / job["reference_dt"]))
    ref = simulate(
        model,
        x0,
        t_end=job["t_end"],
        dt=job["reference_dt"],
        inputs=inputs,
        method=job["reference_method"],
        decimation=max(1, n),
        energy_limit_factor=job["energy_limit_factor"],
    )
    if ref.diverged:
        return None, f"the reference run (reference_dt) {ref.message}"
    tip = np.array(ref.output("tip_position")[-1])
    with _REFERENCES_LOCK:
        _REFERENCES[key] = tip
        while len(_REFERENCES) > REFERENCE_CACHE:
            _REFERENCES.popitem(last=False)
    return tip, ""


def sweep_figures(model, spec: SimulationJob, job: dict, max_steps: int) -> tuple[dict, str, str]:
    """One task's figures: the run's summary, the step, the tip, the constraint
    violation, and the tip against the reference run when ``reference_dt`` is set."""
    ctx = RunContext(limits=JobLimits(max_steps=max_steps))
    outcome = execute(spec, model, ctx)
    res = outcome.value
    out = dict(outcome.summary)
    out["dt_s"] = res.metadata["settings"]["dt_s"]
    tip = res.output("tip_position")
    out["tip_x_m"], out["tip_y_m"], out["tip_z_m"] = (float(v) for v in tip[-1])
    out["tip_displacement_m"] = float(np.linalg.norm(tip[-1] - tip[0]))
    out["max_constraint_violation_rad"] = float(np.max(res.output("constraint_violation")[:, 0]))
    if not outcome.ok:
        return out, "diverged", res.message
    if job["reference_dt"] is not None:
        inputs = drive_inputs(spec, model.description)
        ref_tip, why = reference_tip(model, res.states[0], inputs, job)
        if ref_tip is None:
            return out, "diverged", why
        out["tip_error_m"] = float(np.linalg.norm(tip[-1] - ref_tip))
    return out, "succeeded", ""


SWEEP = registry.SweepFacet(
    # tip_error_m: the tip at t_end against a reference run with this step and method
    extra_fields={"reference_dt": None, "reference_method": "rk4"},
    numeric_fields=("dt", "t_end", "decimation", "energy_limit_factor", "reference_dt"),
    nested_fields=("initial_state", "inputs"),
    integer_fields=("decimation",),
    figures={
        "cpu_s": ("float", "CPU time of the integration (s)"),
        "steps": ("int", "steps taken"),
        "sim_time_s": ("float", "simulated time reached (s)"),
        "dt_s": ("float", "the step used (s; resolves dt = 'auto')"),
        "max_rel_err_linear_momentum": ("float", "max relative drift of linear momentum"),
        "max_rel_err_angular_momentum": ("float", "max relative drift of angular momentum"),
        "max_rel_err_energy": ("float", "max relative drift of the total energy"),
        "min_tension_n": ("float", "lowest rope tension over the samples (N)"),
        "max_tension_n": ("float", "highest rope tension over the samples (N)"),
        "slack": ("bool", "whether a rope went slack"),
        "diverged": ("bool", "whether the run diverged"),
        "real_time_factor": ("float", "simulated time / CPU time"),
        "tip_x_m": ("float", "tip position at the end, world x (m)"),
        "tip_y_m": ("float", "tip position at the end, world y (m)"),
        "tip_z_m": ("float", "tip position at the end, world z (m)"),
        "tip_displacement_m": ("float", "|tip(end) - tip(0)| (m)"),
        "tip_error_m": (
            "float",
            "|tip(end) - tip(end) of a reference run at reference_dt| (m)",
        ),
        "max_constraint_violation_rad": (
            "float",
            "largest joint difference inside a group over the samples (rad)",
        ),
        "min_clearance_m": ("float", "least arm-obstacle distance over the samples (m)"),
        "max_contact_force_n": ("float", "largest normal contact force over the samples (N)"),
    },
    figure_needs={"tip_error_m": ("reference_dt", None)},
    default_figures=("max_rel_err_energy", "max_tension_n", "diverged"),
    check_numbers=check_sweep_numbers,
    check_extra=check_sweep_extra,
    defaults=sweep_defaults,
    uses_analyses=sweep_uses_analyses,
    needs_jacobian=sweep_needs_jacobian,
    figures_of=sweep_figures,
)

KIND = registry.register(
    registry.JobKind(
        name="simulation",
        spec=SimulationJob,
        check=check,
        label=label,
        execute=execute,
        model_options=model_options,
        result=registry.ResultFiles(
            suffix=".npz",
            write=write_result,
            read=SimulationResult.load,
            snapshot=save_snapshot,
        ),
        collection="simulations",
        progress_stage="simulate",
        sweep=SWEEP,
    )
)
