"""Schemas of the API's success bodies that are not job views (:mod:`.views`): results,
analyses, presets, health. They document what the routes answer; every key a body always
has is required, and a figure that can be null (a diverged run) says so.

Bodies whose keys depend on the job (an analysis's settings) are open objects
(``additionalProperties``) with their fixed keys typed.
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

ANSWERED = ConfigDict(json_schema_serialization_defaults_required=True)
OPEN = ConfigDict(extra="allow", json_schema_serialization_defaults_required=True)


class SimulationSummary(BaseModel):
    """The figures of a run (``ropearm simulate --json``). Drifts are null when the run
    diverged to a non-finite state; tensions are null for a model without driving ropes."""

    model_config = OPEN

    model: str | None = Field(description="the model's name")
    cpu_s: float = Field(description="CPU time of the integration (s)")
    wall_s: float = Field(description="wall time of the integration (s)")
    sim_time_s: float = Field(description="simulated time (s)")
    steps: int
    dt: float | None = Field(description="the step (s)")
    method: str | None
    samples: int = Field(description="output samples")
    max_rel_err_linear_momentum: float | None
    max_rel_err_angular_momentum: float | None
    max_rel_err_energy: float | None
    min_tension_n: float | None
    max_tension_n: float | None
    slack: bool = Field(description="some rope reached zero tension")
    diverged: bool
    message: str = Field(description="why the run stopped early (empty when it did not)")
    real_time_factor: float | None = Field(description="simulated time / CPU time")


class SweepSummary(BaseModel):
    """The figures of a finished sweep."""

    model_config = OPEN

    counts: dict[str, int] = Field(description="rows by status")
    executed: int = Field(description="tasks run by this job")
    resumed: int = Field(description="tasks found done (resumed)")
    wall_s: float
    executor: str = Field(description="the Dask cluster that ran it")


class PlanLimitViolations(BaseModel):
    """How far the plan goes past its limits on its fine grid (0: within them)."""

    model_config = OPEN

    tension: float | None = Field(description="N past [tension_min_n, tension_max_n]")
    motor_speed: float | None = Field(description="m/s past motor_speed_m_s")
    motor_accel: float | None = Field(description="m/s^2 past motor_accel_m_s2")


class PlanReplayFigures(BaseModel):
    """The figures of one replay on the elastic model (null where the replay diverged)."""

    model_config = OPEN

    tip_error_m: float | None = Field(description="distance of the tip from the goal at the end")
    platform_attitude_change_rad: float | None = Field(
        description="rotation of the free-floating platform at the end"
    )
    residual_vibration_j: float | None = Field(
        description="mechanical energy above the rest state at the end"
    )
    min_tension_n: float | None
    max_tension_n: float | None


class PlanSummary(BaseModel):
    """The figures of a plan job: IPOPT's run, the limit violations and, when the plan was
    replayed, the figures of the plan's replay and of the naive schedule's (null without a
    replay: replay false, or IPOPT failed)."""

    model_config = OPEN

    ipopt_status: str = Field(description="IPOPT's return status, e.g. Solve_Succeeded")
    solve_s: float | None = Field(description="IPOPT's wall time (s)")
    iterations: int = Field(description="IPOPT iterations")
    objective: float | None = Field(description="the objective at the end")
    limit_violations: PlanLimitViolations
    plan: PlanReplayFigures | None = Field(description="the replay of the plan")
    naive: PlanReplayFigures | None = Field(
        description="the replay of the naive schedule (same end, no planning)"
    )


class PlanIpopt(BaseModel):
    """IPOPT's run of a plan (``ipopt`` of the plan document)."""

    model_config = OPEN

    status: str
    success: bool
    iterations: int
    objective: float | None
    constraint_violation: float | None
    solve_s: float | None


class PlanDocument(BaseModel):
    """The plan document (``ropearm plan`` writes the same file): ``inputs`` is a simulation
    job's ``inputs`` (POST it as /v1/simulations ``inputs``, with the same model, to run
    the plan), ``predicted`` the planned trajectory, ``ipopt`` the solver's run, ``replay``
    (when the plan was replayed) the replay figures."""

    model_config = ConfigDict(extra="allow")

    kind: Literal["ropearm-plan"]
    goal: dict[str, Any]
    duration_s: float
    inputs: dict[str, Any] = Field(description="drive laws: a simulation job's inputs")
    predicted: dict[str, Any] = Field(
        description="the planned trajectory: times_s, group_bending_rad, "
        "platform_attitude_rad, tension_n, tip_position_m, l_drive_m"
    )
    naive_bending_rad: list[Any]
    limits: dict[str, float | None]
    ipopt: PlanIpopt
    replay: dict[str, Any] | None = Field(
        None, description="the replay figures (key absent without a replay)"
    )


class SimulationResultJSON(BaseModel):
    """A result as JSON: every state block and output block sampled at ``times_s``
    (``states[name][k]`` is the value of the block at sample k: a number or a nested list);
    non-finite numbers are null."""

    model_config = ANSWERED

    times_s: list[float | None]
    states: dict[str, list[Any]]
    outputs: dict[str, list[Any]]
    summary: SimulationSummary
    metadata: dict[str, Any]


class SweepRows(BaseModel):
    """The table of a sweep as JSON: one row per task (parameters, figures, status, error);
    ``complete`` once every task has a row."""

    model_config = ANSWERED

    rows: list[dict[str, Any]]
    complete: bool


class ModalSummary(BaseModel):
    """Natural frequencies (Hz, ascending) of a modal analysis, and its settings."""

    model_config = OPEN

    variant: str
    frequencies_hz: list[float]
    f_max_hz: float
    f_min_nonzero_hz: float | None
    n_zero_modes: int
    n_rigid_body_modes: int
    n_dof: int
    equilibrium_residual: float = Field(description="largest generalized force at rest")
    is_equilibrium: bool


class StabilitySummary(BaseModel):
    """The explicit Runge-Kutta step bound: predicted, and measured when asked."""

    model_config = OPEN

    method: str
    beta_imag: float = Field(description="stability interval on the imaginary axis")
    f_max_hz: float
    predicted_dt_max_s: float
    measured_dt_max_s: float | None
    divergence_criterion: str


class StateSpaceJSON(BaseModel):
    """(A, B, C, D) at the operating point, with the names and units of everything."""

    model_config = OPEN

    A: list[list[float]]
    B: list[list[float]]
    C: list[list[float]]
    D: list[list[float]]
    state_names: list[str]
    state_units: list[str]
    input_names: list[str]
    input_units: list[str]


class LinearizeSummary(BaseModel):
    """The linearization's figures and the state space itself."""

    model_config = OPEN

    n_states: int
    n_inputs: int
    n_outputs: int
    max_real_eigenvalue_per_s: float | None
    n_unstable: int
    equilibrium_residual: float
    state_space: StateSpaceJSON


class PresetSummary(BaseModel):
    model_config = ANSWERED

    name: str
    description: str
    links: int
    ropes: int


class PresetList(BaseModel):
    model_config = ANSWERED

    presets: list[PresetSummary]


class Health(BaseModel):
    """Liveness and the executor's figures."""

    model_config = ANSWERED

    status: Literal["ok"]
    version: str
    workers: int
    running: int
    running_rss_bytes: int
    max_job_memory_bytes: int | None
    max_wall_s: float
    queued: int
    max_queue: int


#: OpenAPI schemas of file bodies
BINARY_SCHEMA = {"type": "string", "format": "binary"}
TEXT_SCHEMA = {"type": "string"}
#: the models referenced by hand in route documentation (added to the document's components)
REFERENCED = (SimulationResultJSON, SweepRows, PlanDocument)


def ref(model: type[BaseModel]) -> dict:
    """A ``$ref`` to ``model`` in the document's components."""
    return {"$ref": f"#/components/schemas/{model.__name__}"}
