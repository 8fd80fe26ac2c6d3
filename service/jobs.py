"""Job specifications (validated at submission) and their execution in a child process."""

from __future__ import annotations

import math
import time
from types import SimpleNamespace
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, StrictBool, field_validator

import ropearm
from ropearm.dynamics.topology import Topology
from ropearm.model import ModelDescription, ModelError, preset
from ropearm.sim.signals import InputSchedule
from ropearm.sim.state import EXAMPLE1_STATE, example2_inputs, initial_state


class SimulationSpec(BaseModel):
    """A simulation job. SI units; see docs/conventions.md for frames and layouts."""

    model_config = ConfigDict(extra="forbid")

    preset: str | None = Field(
        None, description="preset name (paper, small); or give model", examples=["paper"]
    )
    model: dict[str, Any] | None = Field(
        None, description="a full model description (JSON of `ropearm preset show NAME --json`)"
    )
    variant: Literal["elastic", "rigid-connecting", "rigid"] = "elastic"
    formulation: Literal["reduced", "expansion"] | None = None
    method: Literal["euler", "rk2", "rk3", "rk4", "implicit-midpoint"] = "rk4"
    dt: float | Literal["auto"] = Field(
        3e-4, description="step (s), or 'auto' (0.9 x the RK4 stability bound)"
    )
    t_end: float = Field(1.0, gt=0.0, description="simulated time (s)", examples=[1.0])
    initial_state: dict[str, Any] | None = Field(
        None, description="initial state fields (default: Numerical Example 1)"
    )
    inputs: dict[str, Any] | None = Field(None, description="drive laws and wrenches")
    decimation: int = Field(10, ge=1, le=10**6, description="keep every N-th step")

    @field_validator("dt")
    @classmethod
    def _dt(cls, v):
        if v != "auto" and not (isinstance(v, float | int) and math.isfinite(v) and v > 0):
            raise ValueError("must be > 0 (s) or 'auto'")
        return v


class AnalysisSpec(BaseModel):
    model_config = ConfigDict(extra="forbid")

    preset: str | None = Field(None, examples=["paper"])
    model: dict[str, Any] | None = None
    variant: Literal["elastic", "rigid-connecting"] = "elastic"
    kc_scale: float = Field(1.0, ge=0.0, le=1e6)
    kd_scale: float = Field(1.0, ge=0.0, le=1e6)
    exact: StrictBool = False
    method: Literal["euler", "rk2", "rk3", "rk4"] = "rk4"
    measure: StrictBool = False


Status = Literal["queued", "running", "succeeded", "failed", "cancelled"]


class JobView(BaseModel):
    """A job's status as the API reports it. Times are Unix seconds (UTC)."""

    id: str = Field(description="random UUID of the job")
    kind: Literal["simulation"] = "simulation"
    status: Status
    progress: float = Field(ge=0.0, le=1.0, description="fraction of the simulated time done")
    sim_time_s: float | None = Field(None, description="simulated time reached (s)")
    t_end_s: float | None = Field(None, description="simulated time requested (s)")
    eta_s: float | None = Field(None, description="estimated wall time left (s), when running")
    error: str | None = Field(None, description="why the job failed or was cancelled")
    created: float = Field(description="submission time (s since the epoch)")
    started: float | None = Field(None, description="start time (s since the epoch)")
    finished: float | None = Field(None, description="end time (s since the epoch)")
    summary: dict[str, Any] | None = Field(
        None, description="conservation figures and tension range of a finished run"
    )
    url: str = Field(description="this job's status URL")


class JobList(BaseModel):
    total: int = Field(ge=0, description="jobs matching the filter")
    offset: int = Field(ge=0)
    limit: int = Field(ge=1)
    items: list[JobView]


def description_of(spec) -> ModelDescription:
    if spec.preset is not None and spec.model is not None:
        raise ModelError("preset", "give either preset or model, not both")
    if spec.model is None:
        try:
            return preset(spec.preset or "paper")
        except ValueError as exc:
            raise ModelError("preset", str(exc).split(": ", 1)[-1]) from None
    try:
        return ModelDescription.from_dict(spec.model)
    except ModelError as exc:
        raise ModelError(f"model.{exc.field}" if exc.field else "model", exc.reason) from None


def check_simulation(spec: SimulationSpec, max_steps: int) -> dict:
    """Validate everything that can be checked without compiling; the normalised spec."""
    desc = description_of(spec)
    top = Topology.of(desc, variant=spec.variant, formulation=spec.formulation)
    shape = SimpleNamespace(topology=top, description=desc, nx=top.nx)
    initial_state(shape, spec.initial_state or EXAMPLE1_STATE)
    drive_key = "motor_tension" if spec.variant == "rigid" else "l_drive"
    InputSchedule.parse(spec.inputs, top.n_ropes, drive_key=drive_key)
    if spec.dt != "auto":
        if spec.dt > spec.t_end:
            raise ModelError("dt", f"must be <= t_end = {spec.t_end} s")
        steps = spec.t_end / spec.dt
        if steps > max_steps:
            raise ModelError(
                "t_end",
                f"t_end / dt = {steps:.3g} steps is over the limit of {max_steps} steps per job",
            )
    return spec.model_dump()


def build_model(spec: dict) -> ropearm.Model:
    s = SimulationSpec(**spec) if "t_end" in spec else AnalysisSpec(**spec)
    desc = description_of(s)
    variant = getattr(s, "variant", "elastic")
    return ropearm.Model(
        desc,
        variant=variant,
        formulation=getattr(s, "formulation", None),
        jacobian=getattr(s, "method", "") == "implicit-midpoint",
    )


def run_simulation(job_id: str, spec: dict, data_dir: str, limits: dict) -> None:
    """Entry point of a job process: run, write the result atomically, update the store."""
    from .store import JobStore

    store = JobStore(data_dir)
    try:
        model = build_model(spec)
        s = SimulationSpec(**spec)
        dt = s.dt
        if dt == "auto":
            from ropearm.stability import stability_analysis

            dt = (
                0.9
                * stability_analysis(
                    model.with_variant("elastic") if model.variant != "elastic" else model
                ).predicted_dt_max_s
            )
        steps = s.t_end / dt
        if steps > limits["max_steps"]:
            raise ModelError(
                "t_end", f"{steps:.3g} steps is over the limit of {limits['max_steps']}"
            )
        samples = steps / s.decimation
        if samples * (model.nx + model.y_layout.size) * 8 > limits["max_output_bytes"]:
            raise ModelError(
                "decimation",
                "the result would exceed the output size limit of "
                f"{limits['max_output_bytes']} bytes; increase decimation",
            )
        x0 = initial_state(model, s.initial_state or EXAMPLE1_STATE)
        inputs = s.inputs
        if inputs is None and model.variant == "rigid":
            inputs = example2_inputs(model)
        last = [0.0]

        def progress(fraction: float, t: float) -> None:
            now = time.monotonic()
            if now - last[0] > 0.2 or fraction >= 1.0:
                last[0] = now
                store.set_progress(job_id, fraction, t)

        res = ropearm.simulate(
            model,
            x0,
            t_end=s.t_end,
            dt=dt,
            inputs=inputs,
            decimation=s.decimation,
            method=s.method,
            progress=progress,
            snapshot=lambda partial: partial.save(store.partial_path(job_id)),
            snapshot_every_s=limits.get("snapshot_s", 2.0),
        )
        res.save(store.result_path(job_id))  # atomic: temporary file, then rename
        store.partial_path(job_id).unlink(missing_ok=True)
        summary = res.summary()
        if res.diverged:
            store.set_status(
                job_id, "failed", only_if=("running",), error=res.message, summary=summary
            )
        else:
            store.set_status(job_id, "succeeded", only_if=("running",), summary=summary)
    except Exception as exc:
        record_failure(store, job_id, exc)


def record_failure(store, job_id: str, exc: Exception) -> None:
    """A running job failed: record why (a ModelError names the field; anything else its
    type too)."""
    error = str(exc) if isinstance(exc, ModelError) else f"{type(exc).__name__}: {exc}"
    store.set_status(job_id, "failed", only_if=("running",), error=error)
