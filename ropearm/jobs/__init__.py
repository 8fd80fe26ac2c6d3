"""The one job core under every front end (CLI, HTTP service, sweeps, FMU builder, viewer).

A job is a validated spec of a registered kind (:mod:`ropearm.jobs.registry`; the built-in
kinds are the modules of :mod:`ropearm.jobs.kinds`); :mod:`ropearm.jobs.pipeline` checks
it, builds its model and runs it::

    from ropearm import jobs
    job = jobs.parse("simulation", {"preset": "small", "t_end": 0.1, "dt": 1e-4})
    outcome = jobs.run(job)          # JobOutcome: value (a SimulationResult), summary, ok
"""

from . import registry
from .kinds.fmu import FmuJob
from .kinds.linearize import LinearizeJob
from .kinds.modal import ModalJob
from .kinds.plan import QUICK_PLAN, PlanJob, PlanOutcome, plan_limits
from .kinds.simulation import (
    SimulationJob,
    check_run_size,
    drive_inputs,
    drive_key,
    initial_state_fields,
    resolve_step,
)
from .kinds.stability import StabilityJob
from .kinds.step import StepJob, step_job
from .kinds.sweep import SweepJob
from .pipeline import (
    build_model,
    check,
    check_model_size,
    description_of,
    execute,
    kind_of,
    label,
    model_options,
    parse,
    pydantic_error,
    run,
    topology_of,
)
from .registry import JobKind, ResultFiles, SweepFacet, register
from .specs import ModelChoice
from .types import CheckedJob, JobLimits, JobOutcome, ProgressFn, RunContext

#: the built-in kinds' names and specs, as registered by .kinds above (the registry holds
#: every kind, one's own too: registry.names())
KINDS = tuple(registry.names())
JOB_TYPES = {name: registry.get(name).spec for name in KINDS}
Job = SimulationJob | ModalJob | StabilityJob | FmuJob | SweepJob | StepJob | LinearizeJob | PlanJob

__all__ = [
    "JOB_TYPES",
    "KINDS",
    "QUICK_PLAN",
    "CheckedJob",
    "FmuJob",
    "Job",
    "JobKind",
    "JobLimits",
    "JobOutcome",
    "LinearizeJob",
    "ModalJob",
    "ModelChoice",
    "PlanJob",
    "PlanOutcome",
    "ProgressFn",
    "ResultFiles",
    "RunContext",
    "SimulationJob",
    "StabilityJob",
    "StepJob",
    "SweepFacet",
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
    "plan_limits",
    "pydantic_error",
    "register",
    "registry",
    "resolve_step",
    "run",
    "step_job",
    "topology_of",
]
