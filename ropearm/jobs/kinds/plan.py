"""The ``plan`` kind: a planned manoeuvre (:func:`ropearm.plan.manoeuvre`) from the straight
arm at rest to a goal, replayed with the naive schedule on the elastic model
(docs/planning.md). Its files: :mod:`ropearm.plan.files`.

The planner (:mod:`ropearm.plan`, with its IPOPT problem) is imported by the functions that
use it: a job process of another kind never loads it."""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, StrictBool

from ...model.errors import ModelError
from .. import registry
from ..pipeline import checked_model, model_name
from ..specs import ModelChoice
from ..types import JobLimits, JobOutcome, RunContext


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


@dataclass
class PlanOutcome:
    """A plan job's value: the plan and (unless the job said no) its replay."""

    plan: Any
    replay: Any


def check(job: PlanJob, limits: JobLimits) -> float:
    from ...plan.goals import parse_goal
    from ...plan.transcription import DEGREE

    _, top = checked_model(job, limits)
    parse_goal(job.goal, top.n_groups)
    lim = job.limits
    low, high = lim.tension_min_n, lim.tension_max_n
    if low is not None and high is not None and low >= high:
        raise ModelError("limits.tension_max_n", "must be above limits.tension_min_n")
    points = job.intervals * DEGREE * (6 + 4 * top.n_groups)
    if points > limits.max_plan_points:
        raise ModelError(
            "intervals",
            f"{job.intervals} intervals x {DEGREE} points x {6 + 4 * top.n_groups} values of "
            f"this arm is {points}, over this server's limit of {limits.max_plan_points}",
        )
    return 0.0


def plan_limits(job: PlanJob, fns):
    """The plan's limits (:class:`ropearm.plan.Limits`): the job's, the defaults
    (:func:`ropearm.plan.default_limits`) where it gives none."""
    from ...plan import Limits, default_limits

    base = default_limits(fns)
    given = job.limits.model_dump(exclude_none=True)
    lim = Limits(**{**base.__dict__, **given})
    if lim.tension_min_n >= lim.tension_max_n:
        raise ModelError(
            "limits",
            f"tension_min_n ({lim.tension_min_n} N) must be below tension_max_n "
            f"({lim.tension_max_n} N)",
        )
    return lim


def label(job: PlanJob) -> str:
    return f"{model_name(job)}, plan of {job.duration_s:g} s"


def execute(job: PlanJob, model, ctx: RunContext) -> JobOutcome:
    """Plan, then replay the plan and the naive schedule on the elastic model (each replay
    within the step limit, checked before it starts)."""
    from ...plan import Weights, manoeuvre, parse_goal, replay
    from ...plan.planning_model import planning_functions

    fns = planning_functions(model)
    goal = parse_goal(job.goal, model.topology.n_groups)
    progress = ctx.progress
    iteration_progress = None
    if progress is not None:

        def iteration_progress(it: int, objective: float, violation: float) -> None:
            progress(
                f"plan: iteration {it}, objective {objective:.6g}, violation {violation:.2e}",
                min(it / job.max_iter, 1.0),
                float(it),
            )

    plan = manoeuvre(
        model,
        goal,
        job.duration_s,
        intervals=job.intervals,
        weights=Weights(**job.weights.model_dump()),
        limits=plan_limits(job, fns),
        max_iter=job.max_iter,
        tol=job.tol,
        progress=iteration_progress,
        functions=fns,
    )
    summary: dict[str, Any] = {
        "ipopt_status": plan.status,
        "solve_s": plan.ipopt["solve_s"],
        "iterations": plan.ipopt["iterations"],
        "objective": plan.ipopt["objective"],
        "limit_violations": plan.limit_violations(),
    }
    result = PlanOutcome(plan, None)
    if not plan.success:
        return JobOutcome("plan", result, summary, False, f"IPOPT: {plan.status}")
    if job.replay:
        replay_progress = None
        if progress is not None:

            def replay_progress(fraction: float) -> None:
                progress("replay", fraction, None)

        result.replay = replay(
            model,
            plan,
            settle_s=job.settle_s,
            progress=replay_progress,
            max_steps=ctx.limits.max_steps,
        )
        summary.update(result.replay.figures)
    return JobOutcome("plan", result, summary)


def write_result(outcome: JobOutcome, folder: Path) -> None:
    """The plan's files (:func:`ropearm.plan.files.save_outcome`). A plan whose IPOPT run
    failed saves what it has (the plan document says IPOPT's status); one that cannot be
    written still fails with IPOPT's status."""
    from ...plan.files import save_outcome

    try:
        save_outcome(outcome.value, folder)
    except Exception:
        if outcome.ok:
            raise


#: the progress stage of one IPOPT iteration (as :func:`execute` reports it)
PLAN_ITERATION = re.compile(
    r"^plan: iteration (?P<iteration>\d+), objective (?P<objective>\S+), "
    r"violation (?P<violation>\S+)$"
)


def _number(text: str) -> float | None:
    try:
        return float(text)
    except ValueError:
        return None


def plan_detail(stage: str) -> dict | None:
    """What a plan job's progress ``stage`` says (the status ``detail`` of the job):
    ``{"stage": "build" | "plan" | "replay"}``, with ``iteration``, ``objective`` and
    ``constraint_violation`` for an IPOPT iteration; None for any other stage."""
    found = PLAN_ITERATION.match(stage)
    if found is not None:
        return {
            "stage": "plan",
            "iteration": int(found["iteration"]),
            "objective": _number(found["objective"]),
            "constraint_violation": _number(found["violation"]),
        }
    if stage == "replay":
        return {"stage": "replay"}
    if stage.startswith("build"):
        return {"stage": "build"}
    return None


KIND = registry.register(
    registry.JobKind(
        name="plan",
        spec=PlanJob,
        check=check,
        label=label,
        execute=execute,
        result=registry.ResultFiles(suffix="", folder="plans", write=write_result, read=Path),
        collection="plans",
        progress_detail=plan_detail,
    )
)
