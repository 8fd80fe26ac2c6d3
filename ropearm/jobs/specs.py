"""Job specifications: what a simulation, an analysis, an FMU build or a sweep needs.

One definition for every front end: the CLI builds these from its options, the HTTP service
takes them as request bodies (and documents them in its OpenAPI document), the sweeps use
them as their base job. SI units; frames and layouts in docs/conventions.md. Validation that
needs the model description (initial state, inputs, step limits) is in
:mod:`ropearm.jobs.pipeline`; every error names the field.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, StrictBool, field_validator

Variant = Literal["elastic", "rigid-connecting", "rigid"]
Formulation = Literal["reduced", "expansion"]
Codegen = Literal["auto", "unrolled", "looped"]
ExplicitMethod = Literal["euler", "rk2", "rk3", "rk4"]
SimulationMethod = Literal["euler", "rk2", "rk3", "rk4", "implicit-midpoint"]
KINDS = ("simulation", "modal", "stability", "fmu", "sweep", "step", "linearize", "plan")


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


class ModalJob(ModelChoice):
    """Natural frequencies and mode shapes (paper Sec. 3)."""

    variant: Literal["elastic", "rigid-connecting"] = "elastic"
    kc_scale: float = Field(1.0, ge=0.0, le=1e6, description="factor on K_cv")
    kd_scale: float = Field(1.0, ge=0.0, le=1e6, description="factor on K_dv")
    exact: StrictBool = Field(
        False, description="exact linearization of the dynamics instead of the paper's K_v"
    )


class StabilityJob(ModelChoice):
    """The explicit Runge-Kutta step bound (paper Sec. 4), predicted and optionally
    measured by bisection on simulations of Numerical Example 1."""

    variant: Literal["elastic", "rigid-connecting"] = "elastic"
    method: ExplicitMethod = "rk4"
    measure: StrictBool = Field(False, description="also bisect the step on simulations")
    t_end: float = Field(1.0, gt=0.0, le=1e4, description="horizon of each bisection run (s)")
    rel_tol: float = Field(1e-3, ge=1e-9, le=0.5, description="bisection's relative tolerance")


class FmuJob(ModelChoice):
    """An FMI 2.0 / 3.0 co-simulation FMU."""

    variant: Variant = "elastic"
    formulation: Formulation | None = None
    fmi: Literal[2, 3] = 2
    method: Literal["rk4", "implicit"] = "rk4"
    internal_step: float | None = Field(
        None,
        gt=0.0,
        le=1.0,
        description="internal step (s); default: ropearm.stability.auto_step on a 1 ms grid",
    )
    friction: StrictBool = Field(
        True, description="capstan friction tunable in the FMU (False: left out, faster)"
    )


class StepJob(ModelChoice):
    """The automatic step (``dt = "auto"``) of a simulation of this model, variant and
    method: :func:`ropearm.stability.auto_step`. The service resolves ``auto`` with it
    before it accepts a simulation, so that the step limit is checked at submission."""

    variant: Variant = "elastic"
    formulation: Formulation | None = None
    method: SimulationMethod = "rk4"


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
    rate_inputs: Literal["tied", "integrated", "separate"] = Field(
        "tied", description="how the reel-in rate inputs enter (docs/linearization.md)"
    )
    reduce: StrictBool = Field(
        False, description="expansion formulation: restrict to the constraint manifold"
    )


class PlanWeights(BaseModel):
    """Objective weights of a plan (dimensionless; ropearm.plan.Weights: each term is
    divided by its reference)."""

    model_config = ConfigDict(extra="forbid", strict=True)

    attitude_end: float = Field(1.0, ge=0.0, le=1e6, description="platform rotation at the end")
    attitude_path: float = Field(0.1, ge=0.0, le=1e6, description="platform rotation on the way")
    vibration: float = Field(1.0, ge=0.0, le=1e6, description="kinetic energy at the end")
    effort: float = Field(1e-3, ge=0.0, le=1e6, description="tension change (tension stage)")
    rate: float = Field(1e-2, ge=0.0, le=1e6, description="tension rate (tension stage)")
    jerk: float = Field(1.0, ge=0.0, le=1e6, description="group jerk")


class PlanLimits(BaseModel):
    """Limits a plan keeps on its grid (default: ropearm.plan.default_limits)."""

    model_config = ConfigDict(extra="forbid", strict=True)

    tension_min_n: float | None = Field(None, ge=0.0, le=1e6, description="N")
    tension_max_n: float | None = Field(None, gt=0.0, le=1e6, description="N")
    motor_speed_m_s: float | None = Field(None, gt=0.0, le=10.0, description="m/s")
    motor_accel_m_s2: float | None = Field(None, gt=0.0, le=1e3, description="m/s^2")


#: a plan job that plans and replays in about a second (small preset, a bending goal, the
#: attitude terms off): the service's example body and the fast case of the tests
QUICK_PLAN: dict[str, Any] = {
    "preset": "small",
    "goal": {"group_bending_rad": [[0.1, 0.0], [0.05, 0.02]]},
    "duration_s": 1.0,
    "intervals": 6,
    "weights": {"attitude_end": 0.0, "attitude_path": 0.0},
    "settle_s": 0.2,
}


class PlanJob(ModelChoice):
    """A planned manoeuvre (ropearm.plan.manoeuvre) from the straight arm at rest to a goal,
    replayed with the naive schedule on the elastic model (docs/planning.md)."""

    goal: dict[str, Any] = Field(
        description="{'tip_position_m': [x, y, z]} in the platform frame, or "
        "{'group_bending_rad': [[alpha, beta], ...]} (total bending per group)",
        examples=[{"tip_position_m": [0.3, 0.0, 2.35]}],
    )
    duration_s: float = Field(10.0, ge=0.01, le=1000.0, description="manoeuvre time (s)")
    intervals: int = Field(20, ge=2, le=200, description="collocation intervals")
    weights: PlanWeights = Field(default_factory=PlanWeights)
    limits: PlanLimits = Field(default_factory=PlanLimits)
    max_iter: int = Field(500, ge=1, le=5000, description="IPOPT iterations per stage")
    tol: float = Field(1e-6, ge=1e-12, le=1e-1, description="IPOPT tolerance")
    replay: StrictBool = Field(True, description="replay plan and naive schedule (elastic)")
    settle_s: float = Field(1.0, ge=0.0, le=100.0, description="replay time after the end (s)")


class SweepJob(BaseModel):
    """A sweep: a base job, the parameters to vary and the figures to collect (docs/sweeps.md;
    validated in full by :func:`ropearm.sweep.load_spec`)."""

    model_config = ConfigDict(extra="forbid", strict=True)

    format: Literal["ropearm.sweep/1"] = "ropearm.sweep/1"
    name: str = Field("sweep", description="1-100 characters of A-Z a-z 0-9 _ . + -")
    description: str = ""
    job: dict[str, Any] = Field(
        description="the base job: kind (simulation, modal, stability) and its fields, as "
        "for POST /v1/simulations, /v1/modal or /v1/stability",
        examples=[{"kind": "modal", "preset": "small"}],
    )
    parameters: list[dict[str, Any]] = Field(
        description="each: path (a job field such as kc_scale, or a model-description path "
        "such as driving_ropes[*].youngs_modulus_pa, or a list of them), optional name, "
        "apply (set or scale) and values, linspace [a, b, n] or geomspace [a, b, n] "
        "(uniform / loguniform [a, b] in random mode)",
        examples=[[{"path": "kc_scale", "values": [1, 10]}]],
    )
    figures: list[str] | None = Field(
        None, description="figures to collect (default: the job kind's usual figures)"
    )
    mode: Literal["grid", "zip", "random"] = "grid"
    samples: int | None = Field(None, ge=1, description="random mode: number of tasks")
    seed: int | None = Field(None, ge=0, description="random mode: seed")
    retries: int = Field(2, ge=0, le=10, description="attempts after a task's first failure")
    batch_size: int | None = Field(None, ge=1, le=10_000, description="tasks per Dask task")
    plot: Literal["generic", "fmax-vs-stiffness", "step-bound-vs-modulus"] = "generic"


JOB_TYPES: dict[str, type[BaseModel]] = {
    "simulation": SimulationJob,
    "modal": ModalJob,
    "stability": StabilityJob,
    "fmu": FmuJob,
    "sweep": SweepJob,
    "step": StepJob,
    "linearize": LinearizeJob,
    "plan": PlanJob,
}
Job = SimulationJob | ModalJob | StabilityJob | FmuJob | SweepJob | StepJob | LinearizeJob | PlanJob


@dataclass(frozen=True)
class JobLimits:
    """What one job may use; checked before a job is accepted (and again when it runs).
    The model-size limits (None: none) are checked before any code is generated: the
    generated code, its compile time and the compiler's memory grow with them."""

    max_steps: int = 10**7  # steps of one simulation
    max_output_bytes: int = 2 * 10**8  # samples x (states + outputs) x 8 bytes
    max_sweep_tasks: int = 100_000
    snapshot_s: float = 2.0  # how often a running simulation reports its samples so far (s)
    max_links: int | None = None  # links of the chain
    max_ropes: int | None = None  # driving ropes
    max_rope_divisions: int | None = None  # straight divisions of all driving ropes
    max_plan_points: int = 20_000  # collocation points x group coordinates of one plan


def kind_of(job: BaseModel) -> str:
    """The kind name of a job spec."""
    for kind, cls in JOB_TYPES.items():
        if type(job) is cls:
            return kind
    raise TypeError(f"job: not a ropearm job spec ({type(job).__name__})")
