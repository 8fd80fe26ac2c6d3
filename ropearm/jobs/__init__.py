"""The one job core under every front end (CLI, HTTP service, sweeps, FMU builder, viewer).

A job is a validated spec (:mod:`ropearm.jobs.specs`); :mod:`ropearm.jobs.pipeline` checks
it, builds its model and runs it::

    from ropearm import jobs
    job = jobs.parse("simulation", {"preset": "small", "t_end": 0.1, "dt": 1e-4})
    outcome = jobs.run(job)          # JobOutcome: value (a SimulationResult), summary, ok
"""

from .pipeline import (
    CheckedJob,
    JobOutcome,
    PlanOutcome,
    ProgressFn,
    build_model,
    check,
    check_model_size,
    check_run_size,
    description_of,
    drive_inputs,
    drive_key,
    execute,
    initial_state_fields,
    label,
    model_options,
    parse,
    pydantic_error,
    resolve_step,
    run,
    step_job,
    topology_of,
)
from .specs import (
    JOB_TYPES,
    KINDS,
    QUICK_PLAN,
    FmuJob,
    Job,
    JobLimits,
    LinearizeJob,
    ModalJob,
    ModelChoice,
    PlanJob,
    SimulationJob,
    StabilityJob,
    StepJob,
    SweepJob,
    kind_of,
)

__all__ = [
    "JOB_TYPES",
    "KINDS",
    "QUICK_PLAN",
    "CheckedJob",
    "FmuJob",
    "Job",
    "JobLimits",
    "JobOutcome",
    "LinearizeJob",
    "ModalJob",
    "ModelChoice",
    "PlanJob",
    "PlanOutcome",
    "ProgressFn",
    "SimulationJob",
    "StabilityJob",
    "StepJob",
    "SweepJob",
    "build_model",
    "check",
    "check_model_size",
    "check_run_size",
    "description_of",
    "drive_inputs",
    "drive_key",
    "execute",
    "initial_state_fields",
    "kind_of",
    "label",
    "model_options",
    "parse",
    "pydantic_error",
    "resolve_step",
    "run",
    "step_job",
    "topology_of",
]
