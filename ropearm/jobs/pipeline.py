"""The job pipeline: parse and check a job, build its model, run it.

Every front end (``ropearm`` CLI, HTTP service, sweeps, FMU builder, viewer) goes through
these functions, so a default, a limit or a rule is defined once. What differs between
kinds is the kind's own (:mod:`ropearm.jobs.kinds`), looked up in the registry
(:mod:`ropearm.jobs.registry`):

* :func:`parse` turns a dict into a job spec, errors naming the field;
* :func:`check` validates everything that can be checked without generating code (model
  description, topology, initial state, inputs, step and output limits);
* :func:`build_model` compiles (or loads) the model a job needs;
* :func:`run` runs a job, :func:`execute` runs it on a model the caller already has (the
  sweeps keep one compiled model per topology).

The helpers below them (:func:`description_of`, :func:`topology_of`,
:func:`check_model_size`, :func:`model_name`) are what the kinds share.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ValidationError

from ..compiled import Model
from ..dynamics.topology import Topology
from ..model.description import ModelDescription
from ..model.errors import ModelError
from ..model.presets import preset
from . import registry
from .types import CheckedJob, JobLimits, JobOutcome, ProgressFn, RunContext

DEFAULT_PRESET = "paper"
#: the options of :class:`ropearm.Model` of a kind that says none: the elastic model
ELASTIC_OPTIONS: dict[str, Any] = {
    "variant": "elastic",
    "formulation": None,
    "capstan": None,
    "jacobian": False,
}


# ---------------------------------------------------------------------------- parsing
def parse(kind: str, data: Mapping[str, Any] | BaseModel, where: str = "") -> Any:
    """The job spec of ``kind`` from ``data`` (a dict, or a spec already); a
    :class:`ModelError` naming the field (prefixed by ``where``) otherwise."""
    cls = registry.get(kind, where).spec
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


def kind_of(job: BaseModel) -> str:
    """The kind name of a job spec."""
    return registry.of(job).name


def _prefixed(exc: ModelError, prefix: str) -> ModelError:
    return ModelError(f"{prefix}.{exc.field}" if exc.field else prefix, exc.reason)


# ---------------------------------------------------------------------------- the model
def description_of(job: Any) -> ModelDescription:
    """The model description of a job (``preset`` or ``model``; neither: ``paper``)."""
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


def model_name(job: Any) -> str:
    """The model's name in a job's label: the preset, the description's name, or paper."""
    return job.preset or ((job.model or {}).get("name") if job.model else None) or DEFAULT_PRESET


def variant_options(job: Any, *, capstan: bool | None = None, jacobian: bool = False) -> dict:
    """The options of :class:`ropearm.Model` of a job that names its variant and
    formulation (``capstan``: the friction terms in the graph; ``jacobian``: its
    Jacobian-vector product)."""
    return {
        "variant": job.variant,
        "formulation": job.formulation,
        "capstan": capstan,
        "jacobian": jacobian,
    }


def model_options(job: Any) -> dict[str, Any]:
    """The options of :class:`ropearm.Model` a job needs (variant, formulation, capstan,
    jacobian, codegen); the kind's, the elastic model's if it says none."""
    kind = registry.of(job)
    options = ELASTIC_OPTIONS if kind.model_options is None else kind.model_options(job)
    codegen = None if getattr(job, "codegen", "auto") == "auto" else job.codegen
    return {**options, "codegen": codegen}


def topology_of(job: Any, description: ModelDescription) -> Topology:
    """The :class:`~ropearm.dynamics.topology.Topology` of a job's model (nothing built);
    a combination the variants refuse is a ModelError naming ``formulation`` or ``method``."""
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


def checked_model(job: Any, limits: JobLimits) -> tuple[ModelDescription, Topology]:
    """The description and topology of a job's model, checked against ``limits``."""
    desc = description_of(job)
    top = topology_of(job, desc)
    check_model_size(top, limits)
    return desc, top


def check_model_only(job: Any, limits: JobLimits) -> float:
    """The check of a kind whose job has nothing to check beyond its model (its size: 0)."""
    checked_model(job, limits)
    return 0.0


def check_model_size(top: Topology, limits: JobLimits) -> None:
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


def build_model(job: Any, progress: ProgressFn | None = None) -> Model:
    """The compiled :class:`ropearm.Model` of a job (from the cache, or built now)."""
    build_progress = RunContext(progress=progress).stage_progress("build")
    return Model(description_of(job), progress=build_progress, **model_options(job))


# ---------------------------------------------------------------------------- checks
def check(job: Any, limits: JobLimits | None = None) -> CheckedJob:
    """Validate everything about ``job`` that needs no generated code. Raises
    :class:`ModelError` naming the field."""
    kind = registry.of(job)
    size = kind.check(job, limits or JobLimits())
    return CheckedJob(kind.normalise(job), float(size))


def label(job: Any) -> str:
    """A short human label of a job (job lists, the viewer): model, variant, main setting."""
    return registry.of(job).label(job)


# ---------------------------------------------------------------------------- running
def run(
    job: Any,
    *,
    progress: ProgressFn | None = None,
    snapshot: Callable[[Any], None] | None = None,
    limits: JobLimits | None = None,
    out: str | Path | None = None,
    options: Mapping[str, Any] | None = None,
) -> JobOutcome:
    """Check, build and run ``job``. ``snapshot`` receives the partial result of a running
    simulation every ``limits.snapshot_s`` seconds; ``out`` is where a kind that writes its
    own result puts it (an FMU's file, a sweep's folder; required for those kinds);
    ``options`` go to the kind's run (a sweep's: scheduler, workers, resume, cancel, ...)."""
    limits = limits or JobLimits()
    check(job, limits)
    ctx = _context(progress, snapshot, limits, out, options or {})
    kind = registry.of(job)
    if kind.run is not None:
        return kind.run(job, ctx)
    return kind.execute(job, build_model(job, progress), ctx)


def execute(
    job: Any,
    model: Model,
    *,
    progress: ProgressFn | None = None,
    snapshot: Callable[[Any], None] | None = None,
    limits: JobLimits | None = None,
    out: str | Path | None = None,
    options: Mapping[str, Any] | None = None,
) -> JobOutcome:
    """Run ``job`` on ``model`` (compiled with :func:`model_options` of the job, possibly
    with other numbers of the same topology)."""
    kind = registry.of(job)
    if kind.execute is None:
        raise TypeError(f"job: a {kind.name} job does not run on one model")
    ctx = _context(progress, snapshot, limits or JobLimits(), out, options or {})
    return kind.execute(job, model, ctx)


def _context(progress, snapshot, limits, out, options) -> RunContext:
    path = None if out is None else Path(out)
    return RunContext(progress, snapshot, limits, path, options)
