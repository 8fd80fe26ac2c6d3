"""The job pipeline: parse and check a job, build its model, run it.

Every front end (``ropearm`` CLI, HTTP service, sweeps, FMU builder, viewer) goes through
these functions, so a default, a limit or a rule is defined once:

* :func:`parse` turns a dict into a job spec (:mod:`ropearm.jobs.specs`), errors naming the
  field;
* :func:`check` validates everything that can be checked without generating code (model
  description, topology, initial state, inputs, step and output limits);
* :func:`build_model` compiles (or loads) the model a job needs;
* :func:`run` runs a job, :func:`execute` runs it on a model the caller already has (the
  sweeps keep one compiled model per topology).

Defaults defined here: the initial state of a simulation is Numerical Example 1's; the
rigid variant, whose input is the motor tension, holds every motor at the rope's pretension;
``dt = "auto"`` is :func:`ropearm.stability.auto_step`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ValidationError

from ..model.description import ModelDescription
from ..model.errors import ModelError
from .specs import (
    JOB_TYPES,
    FmuJob,
    Job,
    JobLimits,
    LinearizeJob,
    ModalJob,
    PlanJob,
    SimulationJob,
    StabilityJob,
    StepJob,
    SweepJob,
    kind_of,
)

#: ``progress(stage, fraction, done)``: stage ``build``, ``simulate``, ``tasks``, ``fmu``;
#: fraction of that stage in [0, 1]; done: simulated time (s) or tasks done, else None
ProgressFn = Callable[[str, float, float | None], None]
DEFAULT_PRESET = "paper"


@dataclass
class JobOutcome:
    """What a job gave: ``value`` (a SimulationResult, ModalResult, StabilityResult, the
    FMU's path or a SweepResult), its JSON-safe ``summary`` figures, whether it succeeded
    (``ok``; a diverged run or a model without a stable step is not) and why not."""

    kind: str
    value: Any
    summary: dict[str, Any] = field(default_factory=dict)
    ok: bool = True
    message: str = ""


# ---------------------------------------------------------------------------- parsing
def parse(kind: str, data: Mapping[str, Any] | BaseModel, where: str = "") -> Job:
    """The job spec of ``kind`` from ``data`` (a dict, or a spec already); a
    :class:`ModelError` naming the field (prefixed by ``where``) otherwise."""
    if kind not in JOB_TYPES:
        raise ModelError(where + "kind" if where else "kind", f"must be one of {list(JOB_TYPES)}")
    cls = JOB_TYPES[kind]
    if isinstance(data, cls):
        return data
    if isinstance(data, BaseModel):
        data = data.model_dump()
    try:
        return cls.model_validate(dict(data))
    except ValidationError as exc:
        raise pydantic_error(exc, where) from None
    except TypeError:
        raise ModelError(where.rstrip(".") or "job", "must be an object") from None


def pydantic_error(exc: ValidationError, where: str = "") -> ModelError:
    """The first error of a pydantic validation as a :class:`ModelError` with its field
    path (``a.b[2].c``)."""
    err = exc.errors()[0]
    path = ""
    for part in err.get("loc", ()):
        path += f"[{part}]" if isinstance(part, int) else (f".{part}" if path else str(part))
    msg = str(err.get("msg", exc)).removeprefix("Value error, ")
    got = err.get("input")
    text = f"{msg}, got {got!r}" if got is not None and not isinstance(got, dict) else msg
    name = (where + path) if path else (where.rstrip(".") or "body")
    return ModelError(name, text)


def _prefixed(exc: ModelError, prefix: str) -> ModelError:
    return ModelError(f"{prefix}.{exc.field}" if exc.field else prefix, exc.reason)


# ---------------------------------------------------------------------------- the model
def description_of(job: Job) -> ModelDescription:
    """The model description of a job (``preset`` or ``model``; neither: ``paper``)."""
    from ..model.presets import preset

    if job.preset is not None and job.model is not None:
        raise ModelError("preset", "give either preset or model, not both")
    if job.model is None:
        try:
            return preset(DEFAULT_PRESET if job.preset is None else job.preset)
        except ValueError as exc:
            raise ModelError("preset", str(exc).split(": ", 1)[-1]) from None
    try:
        return ModelDescription.from_dict(job.model)
    except ModelError as exc:
        raise _prefixed(exc, "model") from None


def model_options(job: Job) -> dict[str, Any]:
    """The options of :class:`ropearm.Model` a job needs (variant, formulation, capstan,
    jacobian, codegen). The analyses work on the elastic model."""
    codegen = None if getattr(job, "codegen", "auto") == "auto" else job.codegen
    return {**_variant_options(job), "codegen": codegen}


def _variant_options(job: Job) -> dict[str, Any]:
    if isinstance(job, SimulationJob):
        return {
            "variant": job.variant,
            "formulation": job.formulation,
            "capstan": None,
            "jacobian": job.method == "implicit-midpoint",
        }
    if isinstance(job, StepJob | LinearizeJob):
        return {
            "variant": job.variant,
            "formulation": job.formulation,
            "capstan": None,
            "jacobian": False,
        }
    if isinstance(job, FmuJob):
        return {
            "variant": job.variant,
            "formulation": job.formulation,
            "capstan": True if job.friction else None,
            "jacobian": job.method == "implicit",
        }
    return {"variant": "elastic", "formulation": None, "capstan": None, "jacobian": False}


def topology_of(job: Job, description: ModelDescription):
    """The :class:`~ropearm.dynamics.topology.Topology` of a job's model (nothing built);
    a combination the variants refuse is a ModelError naming ``formulation`` or ``method``."""
    from ..dynamics.topology import Topology

    opts = model_options(job)
    if opts["formulation"] is not None and opts["variant"] == "elastic":
        raise ModelError(
            "formulation",
            "is for the rigid variants (reduced or expansion); leave it out (null) for the "
            f"elastic variant, got {opts['formulation']!r}",
        )
    try:
        return Topology.of(description, **opts)
    except ModelError:
        raise
    except ValueError as exc:
        field, _, message = str(exc).partition(": ")
        name = field if field == "codegen" else "method" if opts["jacobian"] else "formulation"
        raise ModelError(name, message or str(exc)) from None


def build_model(job: Job, progress: ProgressFn | None = None):
    """The compiled :class:`ropearm.Model` of a job (from the cache, or built now)."""
    from ..compiled import Model

    desc = description_of(job)
    opts = model_options(job)
    build_progress = None
    if progress is not None:

        def build_progress(stage: str, fraction: float) -> None:
            progress(f"build: {stage}", fraction, None)

    return Model(desc, progress=build_progress, **opts)


# ---------------------------------------------------------------------------- defaults
def drive_key(variant: str) -> str:
    """The drive channel of a variant: motor tension (N) for ``rigid``, else reel-in (m)."""
    return "motor_tension" if variant == "rigid" else "l_drive"


def drive_inputs(job: SimulationJob, description: ModelDescription) -> dict | None:
    """The job's inputs; for the rigid variant without inputs, every motor tension at the
    rope's pretension T0 (N) (Numerical Example 2 as the paper states it)."""
    from ..sim.state import example2_inputs

    if job.inputs is None and job.variant == "rigid":
        return example2_inputs(description)
    return job.inputs


def initial_state_fields(job: SimulationJob) -> dict:
    """The job's initial-state fields; Numerical Example 1's when none are given."""
    from ..sim.state import EXAMPLE1_STATE

    return dict(job.initial_state) if job.initial_state is not None else dict(EXAMPLE1_STATE)


def step_job(job: SimulationJob) -> StepJob:
    """The job that resolves ``dt = "auto"`` of a simulation job."""
    return StepJob(
        preset=job.preset,
        model=job.model,
        codegen=job.codegen,
        variant=job.variant,
        formulation=job.formulation,
        method=job.method,
    )


def resolve_step(job: SimulationJob, model) -> float:
    """The job's step (s): ``dt``, or :func:`ropearm.stability.auto_step` for ``auto``."""
    from ..stability import auto_step

    return auto_step(model, job.method) if job.dt == "auto" else float(job.dt)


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


# ---------------------------------------------------------------------------- checks
@dataclass(frozen=True)
class CheckedJob:
    """A job that passed :func:`check`: its normalised dict (defaults filled in) and its
    size (simulated time in s of a simulation, tasks of a sweep, else 0)."""

    spec: dict[str, Any]
    size: float


def check(job: Job, limits: JobLimits | None = None) -> CheckedJob:
    """Validate everything about ``job`` that needs no generated code. Raises
    :class:`ModelError` naming the field."""
    limits = limits or JobLimits()
    if isinstance(job, SweepJob):
        from ..dynamics.topology import Topology
        from ..sweep import load_spec

        spec = job.model_dump(exclude_none=True)
        loaded = load_spec(spec, task_limit=limits.max_sweep_tasks, max_steps=limits.max_steps)
        # a sweep's parameters never change the topology: its base model's size is all
        check_model_size(Topology.of(ModelDescription.from_dict(loaded.model)), limits)
        return CheckedJob(spec, float(loaded.n_tasks))
    desc = description_of(job)
    top = topology_of(job, desc)
    check_model_size(top, limits)
    if isinstance(job, SimulationJob):
        _check_simulation(job, desc, top, limits)
    elif isinstance(job, ModalJob):
        if job.exact and job.variant != "elastic":
            raise ModelError("exact", "the exact linearization is of the elastic model")
    elif isinstance(job, StabilityJob):
        _check_stability(job)
    elif isinstance(job, PlanJob):
        _check_plan(job, top, limits)
    elif isinstance(job, FmuJob) and job.method == "implicit" and top.formulation == "expansion":
        raise ModelError("method", "implicit needs the reduced formulation of the rigid variants")
    return CheckedJob(job.model_dump(), job.t_end if isinstance(job, SimulationJob) else 0.0)


def check_model_size(top, limits: JobLimits) -> None:
    """The model's links, ropes and rope divisions against ``limits`` (ModelError naming
    ``model``), before anything is generated."""
    divisions = sum(len(bodies) - 1 for bodies in top.rope_bodies)
    for what, value, limit in (
        ("links", top.n_links, limits.max_links),
        ("driving ropes", top.n_ropes, limits.max_ropes),
        ("rope divisions", divisions, limits.max_rope_divisions),
    ):
        if limit is not None and value > limit:
            raise ModelError(
                "model",
                f"has {value} {what}, over this server's limit of {limit} (the generated "
                "code and its compile time grow with the model)",
            )


def _check_simulation(job: SimulationJob, desc, top, limits: JobLimits) -> None:
    from ..control.feedback import check_law_shape
    from ..dynamics.layout import output_layout
    from ..sim.signals import InputSchedule
    from ..sim.state import state_vector

    state_vector(top, desc, initial_state_fields(job))
    sched = InputSchedule.parse(
        drive_inputs(job, desc), top.n_ropes, drive_key=drive_key(job.variant)
    )
    if sched.feedback is not None:
        dt = None if job.dt == "auto" else float(job.dt)
        check_law_shape(sched.feedback, top, dt, "inputs.feedback")
    if job.dt != "auto":
        check_run_size(job, float(job.dt), top.nx, output_layout(top).size, limits)


def _check_plan(job: PlanJob, top, limits: JobLimits) -> None:
    from ..plan.goals import parse_goal
    from ..plan.transcription import DEGREE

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


def plan_limits(job: PlanJob, fns):
    """The plan's limits: the job's, the defaults (:func:`ropearm.plan.default_limits`)
    where it gives none."""
    from ..plan import Limits, default_limits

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


def _check_stability(job: StabilityJob) -> None:
    from ..sim.tableaux import tableau
    from ..stability import imaginary_axis_bound

    if job.measure:
        if job.variant != "elastic":
            raise ModelError("measure", "the measured bound simulates the elastic variant only")
        if imaginary_axis_bound(tableau(job.method)) == 0.0:
            raise ModelError(
                "measure",
                f"{job.method} has no stability interval on the imaginary axis: every step "
                "amplifies the undamped modes, there is no bound to measure",
            )


def label(job: Job) -> str:
    """A short human label of a job (job lists, the viewer): model, variant, main setting."""
    if isinstance(job, SweepJob):
        return f"sweep {job.name}"
    name = job.preset or ((job.model or {}).get("name") if job.model else None) or DEFAULT_PRESET
    if isinstance(job, SimulationJob):
        return f"{name}, {job.variant}, t_end {job.t_end:g} s"
    if isinstance(job, FmuJob):
        return f"{name}, {job.variant}, FMI {job.fmi}"
    if isinstance(job, StepJob):
        return f"{name}, automatic step of {job.variant} {job.method}"
    if isinstance(job, LinearizeJob):
        return f"{name}, linearization of {job.variant}"
    if isinstance(job, PlanJob):
        return f"{name}, plan of {job.duration_s:g} s"
    return f"{name}, {kind_of(job)} {job.variant}"


# ---------------------------------------------------------------------------- running
def run(
    job: Job,
    *,
    progress: ProgressFn | None = None,
    snapshot: Callable[[Any], None] | None = None,
    limits: JobLimits | None = None,
    out: str | Path | None = None,
    sweep_options: Mapping[str, Any] | None = None,
) -> JobOutcome:
    """Check, build and run ``job``. ``snapshot`` receives the partial result of a running
    simulation every ``limits.snapshot_s`` seconds; ``out`` is where an FMU or a sweep's
    files go (required for those kinds); ``sweep_options`` are passed to
    :func:`ropearm.sweep.run_sweep` (scheduler, workers, resume, cancel, ...)."""
    limits = limits or JobLimits()
    check(job, limits)
    if isinstance(job, SweepJob):
        return _run_sweep(job, out, progress, limits, sweep_options or {})
    model = build_model(job, progress)
    return execute(job, model, progress=progress, snapshot=snapshot, limits=limits, out=out)


def execute(
    job: Job,
    model,
    *,
    progress: ProgressFn | None = None,
    snapshot: Callable[[Any], None] | None = None,
    limits: JobLimits | None = None,
    out: str | Path | None = None,
) -> JobOutcome:
    """Run ``job`` on ``model`` (compiled with :func:`model_options` of the job, possibly
    with other numbers of the same topology)."""
    limits = limits or JobLimits()
    if isinstance(job, SimulationJob):
        return _simulate(job, model, progress, snapshot, limits)
    if isinstance(job, ModalJob):
        return _modal(job, model)
    if isinstance(job, StabilityJob):
        return _stability(job, model, limits)
    if isinstance(job, FmuJob):
        return _fmu(job, model, out, progress)
    if isinstance(job, LinearizeJob):
        return _linearize(job, model)
    if isinstance(job, PlanJob):
        return _plan(job, model, progress, limits)
    if isinstance(job, StepJob):
        from ..stability import auto_step

        dt = auto_step(model, job.method)
        return JobOutcome("step", dt, {"dt_s": dt, "method": job.method, "variant": job.variant})
    raise TypeError(f"job: cannot execute a {type(job).__name__} on a model")


def _simulate(job: SimulationJob, model, progress, snapshot, limits: JobLimits) -> JobOutcome:
    from ..sim.simulate import simulate
    from ..sim.state import initial_state

    x0 = initial_state(model, initial_state_fields(job))
    inputs = drive_inputs(job, model.description)
    dt = resolve_step(job, model)
    check_run_size(job, dt, model.nx, model.y_layout.size, limits)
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
        snapshot=snapshot,
        snapshot_every_s=limits.snapshot_s,
    )
    return JobOutcome("simulation", res, res.summary(), not res.diverged, res.message)


def _plan(job: PlanJob, model, progress, limits: JobLimits) -> JobOutcome:
    """Plan, then replay the plan and the naive schedule on the elastic model (each replay
    within the step limit, checked before it starts)."""
    from ..plan import Weights, manoeuvre, parse_goal, replay
    from ..plan.planning_model import planning_functions

    fns = planning_functions(model)
    goal = parse_goal(job.goal, model.topology.n_groups)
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
            max_steps=limits.max_steps,
        )
        summary.update(result.replay.figures)
    return JobOutcome("plan", result, summary)


@dataclass
class PlanOutcome:
    """A plan job's value: the plan and (unless the job said no) its replay."""

    plan: Any
    replay: Any


def _modal(job: ModalJob, model) -> JobOutcome:
    from ..modal import modal_analysis

    res = modal_analysis(
        model, kc_scale=job.kc_scale, kd_scale=job.kd_scale, exact=job.exact, variant=job.variant
    )
    return JobOutcome("modal", res, res.summary())


def _stability(job: StabilityJob, model, limits: JobLimits) -> JobOutcome:
    from ..stability import NoStepBound, stability_analysis

    try:
        res = stability_analysis(
            model,
            job.method,
            measure=job.measure,
            variant=job.variant,
            t_end=job.t_end,
            rel_tol=job.rel_tol,
            max_steps=limits.max_steps,
        )
    except NoStepBound as exc:
        predicted = stability_analysis(model, job.method, variant=job.variant)
        return JobOutcome("stability", predicted, predicted.summary(), False, str(exc))
    return JobOutcome("stability", res, res.summary())


def _fmu(job: FmuJob, model, out, progress) -> JobOutcome:
    from ..fmu.build import build_fmu, fmu_summary

    if out is None:
        raise ValueError("out: an FMU job needs the path of the FMU to write")
    fmu_progress = None
    if progress is not None:

        def fmu_progress(stage: str, fraction: float) -> None:
            progress(f"fmu: {stage}", fraction, None)

    path = build_fmu(
        model,
        out,
        fmi=job.fmi,
        method=job.method,
        internal_step=job.internal_step,
        progress=fmu_progress,
    )
    return JobOutcome("fmu", Path(path), fmu_summary(path))


def _linearize(job: LinearizeJob, model) -> JobOutcome:
    from ..linearize import available_outputs, linearize

    known = available_outputs(model)
    for i, name in enumerate(job.outputs):
        if name not in known:
            raise ModelError(f"outputs[{i}]", f"unknown output {name!r}; known: {known}")
    ss = linearize(model, outputs=job.outputs, rate_inputs=job.rate_inputs, reduce=job.reduce)
    return JobOutcome("linearize", ss, {**ss.summary(), "state_space": ss.to_dict()})


def _run_sweep(job: SweepJob, out, progress, limits: JobLimits, options) -> JobOutcome:
    from ..sweep import load_spec, run_sweep

    if out is None:
        raise ValueError("out: a sweep job needs the directory of its results")
    spec = load_spec(
        job.model_dump(exclude_none=True),
        task_limit=limits.max_sweep_tasks,
        max_steps=limits.max_steps,
    )
    task_progress = None
    if progress is not None:

        def task_progress(done: int, total: int) -> None:
            progress("tasks", done / max(total, 1), float(done))

    res = run_sweep(spec, out, progress=task_progress, **options)
    summary = {
        "counts": res.counts,
        "executed": res.executed,
        "resumed": res.resumed,
        "wall_s": res.wall_s,
        "executor": res.executor,
    }
    return JobOutcome("sweep", res, summary, res.complete, "" if res.complete else "incomplete")
