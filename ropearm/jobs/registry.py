"""The registry of job kinds: one :class:`JobKind` per kind, registered by its own module.

A kind is everything the front ends need to know of one kind of job: its spec (a pydantic
model), its checks, its label, how it runs, how its result is written and read back, and
how the service and the sweeps treat it. :mod:`ropearm.jobs.pipeline`, the service, the
sweeps and the CLI look kinds up here by name or by spec type; none of them names a kind.

The built-in kinds are the modules of :mod:`ropearm.jobs.kinds`. A kind of one's own is a
module that calls :func:`register`; ``ROPEARM_JOB_KINDS`` (comma-separated module names)
makes the CLI, the service and its job processes import such modules
(:func:`load_plugins`), so that they know the kind too (docs/architecture.md).
"""

from __future__ import annotations

import importlib
import json
import os
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pydantic import BaseModel

from ..fileio import atomic_write
from ..model.errors import ModelError
from ..sim.result import json_safe
from .types import JobLimits, JobOutcome, RunContext

BUILTIN_PACKAGE = "ropearm.jobs.kinds"
PLUGINS_VARIABLE = "ROPEARM_JOB_KINDS"


def write_summary(outcome: JobOutcome, path: Path) -> None:
    """The result of a kind whose figures are its result: ``{"ok", "summary", "message"}``
    as JSON (written under a temporary name and renamed into place)."""
    body = {"ok": outcome.ok, "summary": outcome.summary, "message": outcome.message}
    atomic_write(path, lambda tmp: Path(tmp).write_text(json.dumps(json_safe(body))))


def read_summary(path: Path) -> dict[str, Any]:
    """What :func:`write_summary` wrote."""
    return json.loads(Path(path).read_text())


@dataclass(frozen=True)
class ResultFiles:
    """Where and how a job's result is kept.

    A result is one file (``suffix``, e.g. ``.npz``) or a folder (``folder``: its parent's
    name, e.g. ``sweeps``; the service keeps it at ``<data>/<folder>/<job id>``). A kind
    whose run writes the result itself (an FMU, a sweep's folder) gets its path as ``out``
    (``written_by_run``); otherwise ``write(outcome, path)`` writes it after the run.
    ``read(path)`` reads it back (a dict or list to answer as JSON, a path to send as a
    file, or the kind's result object). ``snapshot(partial, path)`` saves a running job's
    partial result (None: the kind has none)."""

    suffix: str = ".json"
    folder: str | None = None
    written_by_run: bool = False
    write: Callable[[JobOutcome, Path], None] | None = write_summary
    read: Callable[[Path], Any] | None = read_summary
    snapshot: Callable[[Any, Path], None] | None = None


def always(job: dict) -> bool:
    return True


@dataclass(frozen=True)
class SweepFacet:
    """How the sweeps (:mod:`ropearm.sweep`) vary a kind: the base job's sweep-only fields
    (field -> default), the numeric fields a parameter may set (``nested``: fields whose
    nested paths it may set; ``integers``: fields that take integers), the figures a task
    collects (name -> (type float/int/bool, description with unit)), the figures that need
    a setting (figure -> (job field, required value or None = set)), the default figures,
    and the functions that check one task's numbers, check the sweep-only settings, fill
    the base job's defaults and compute one task's figures."""

    figures: Mapping[str, tuple[str, str]]
    default_figures: tuple[str, ...]
    numeric_fields: tuple[str, ...]
    #: ``check_numbers(job, max_steps, where)``: the job's numbers of one task (cheap)
    check_numbers: Callable[[dict, int, str], None]
    #: ``figures_of(model, spec, job, max_steps)``: (figures, status, error) of one task
    #: (``spec``: the task's job as the kind's spec; ``job``: with the sweep-only fields)
    figures_of: Callable[[Any, Any, dict, int], tuple[dict, str, str]]
    extra_fields: Mapping[str, Any] = field(default_factory=dict)
    nested_fields: tuple[str, ...] = ()
    integer_fields: tuple[str, ...] = ()
    figure_needs: Mapping[str, tuple[str, Any]] = field(default_factory=dict)
    #: ``check_extra(job, where, core_check)``: the sweep-only settings; ``core_check(job)``
    #: validates a job through the job core
    check_extra: Callable[[dict, str, Callable[[dict], Any]], None] | None = None
    #: ``defaults(job)``: fill the base job's defaults in place (e.g. an initial state)
    defaults: Callable[[dict], None] | None = None
    #: ``uses_analyses(job)``: whether the tasks need the vibration analysis functions
    #: (built once before the tasks are dispatched)
    uses_analyses: Callable[[dict], bool] = always
    #: ``needs_jacobian(job)``: whether a sweep-only setting needs the model with its
    #: Jacobian (an implicit reference run); None: none does
    needs_jacobian: Callable[[dict], bool] | None = None


def model_dump(job: BaseModel) -> dict[str, Any]:
    return job.model_dump()


@dataclass(frozen=True)
class JobKind:
    """One kind of job.

    * ``spec``: its pydantic model (the request body of the service, the fields of the CLI);
    * ``check(job, limits)``: everything that needs no generated code (ModelError naming
      the field); returns the job's size (simulated time of a simulation, tasks of a sweep,
      else 0);
    * ``label(job)``: a short human label (job lists, the viewer);
    * ``execute(job, model, ctx)``: the run on a compiled model, built with
      ``model_options(job)`` (the options of :class:`ropearm.Model`; None: the elastic
      model); or ``run(job, ctx)`` for a kind that builds no one model (a sweep);
    * ``result``: how the result is written and read back (:class:`ResultFiles`);
    * ``normalise(job)``: the JSON the service stores of a checked job;
    * how the service treats it: ``waited`` (a request waits for it: it runs before the
      queued ones), ``resumable`` (queued again after a restart), ``failed_run_fails_job``
      (a run that is not ``ok`` fails the job; else the result says so),
      ``summary_in_status`` (the summary is shown in the job's status), ``collection``
      (its collection's URL segment, ``/v1/<collection>``; None: no collection),
      ``progress_stage`` (the stage whose ``done`` is the job's progress figure: simulated
      time, tasks; None: none), ``progress_detail(stage)`` (the status detail of a
      progress stage, or None);
    * ``sweep``: how sweeps vary it (None: not sweepable).
    """

    name: str
    spec: type[BaseModel]
    check: Callable[[Any, JobLimits], float]
    label: Callable[[Any], str]
    execute: Callable[[Any, Any, RunContext], JobOutcome] | None = None
    model_options: Callable[[Any], dict[str, Any]] | None = None
    run: Callable[[Any, RunContext], JobOutcome] | None = None
    result: ResultFiles = field(default_factory=ResultFiles)
    normalise: Callable[[Any], dict[str, Any]] = model_dump
    waited: bool = False
    resumable: bool = False
    failed_run_fails_job: bool = True
    summary_in_status: bool = True
    collection: str | None = None
    progress_stage: str | None = None
    progress_detail: Callable[[str], dict | None] | None = None
    sweep: SweepFacet | None = None

    def __post_init__(self) -> None:
        if (self.execute is None) == (self.run is None):
            raise ValueError(f"job kind {self.name!r}: give execute or run, not both or none")


#: how the service treats an analysis: a request waits for it (it runs before the queued
#: jobs), and its result, ok or not, is its summary file (the job succeeds either way)
WAITED_ANALYSIS: dict[str, bool] = {
    "waited": True,
    "failed_run_fails_job": False,
    "summary_in_status": False,
}

_KINDS: dict[str, JobKind] = {}


def register(kind: JobKind, *, replace: bool = False) -> JobKind:
    """Add ``kind`` to the registry (``replace``: over a kind of the same name)."""
    if not replace and kind.name in _KINDS and _KINDS[kind.name] is not kind:
        raise ValueError(f"job kind {kind.name!r} is already registered")
    for other in _KINDS.values():
        if other.name != kind.name and other.spec is kind.spec:
            raise ValueError(f"job kind {kind.name!r}: its spec is {other.name!r}'s")
    _KINDS[kind.name] = kind
    return kind


def unregister(name: str) -> None:
    """Take a kind out of the registry (a kind of one's own; tests)."""
    _KINDS.pop(name, None)


def get(name: str, where: str = "") -> JobKind:
    """The kind called ``name``; a ModelError naming ``kind`` (after ``where``) otherwise."""
    try:
        return _KINDS[name]
    except (KeyError, TypeError):
        raise ModelError(f"{where}kind", f"must be one of {names()}, got {name!r}") from None


def of(job: Any) -> JobKind:
    """The kind of a job spec."""
    for kind in _KINDS.values():
        if type(job) is kind.spec:
            return kind
    raise TypeError(f"job: not a ropearm job spec ({type(job).__name__})")


def kinds() -> Iterator[JobKind]:
    """Every registered kind, in registration order."""
    return iter(list(_KINDS.values()))


def names() -> list[str]:
    return list(_KINDS)


def sweepable() -> list[str]:
    """The kinds a sweep can vary."""
    return [k.name for k in _KINDS.values() if k.sweep is not None]


def plugin_modules() -> list[str]:
    """The modules of the registered kinds that are not built in (a job process imports
    them, so that it knows those kinds too)."""
    out = []
    for kind in _KINDS.values():
        module = kind.spec.__module__
        if not module.startswith(BUILTIN_PACKAGE + ".") and module not in out:
            out.append(module)
    return out


def load_plugins(modules: list[str] | None = None, env: Mapping[str, str] | None = None) -> None:
    """Import the modules of kinds of one's own: ``modules``, and those that
    ``ROPEARM_JOB_KINDS`` names (comma-separated). A module that cannot be imported is a
    ModelError naming the variable."""
    env = os.environ if env is None else env
    named = [m.strip() for m in env.get(PLUGINS_VARIABLE, "").split(",") if m.strip()]
    for module in [*(modules or []), *named]:
        try:
            importlib.import_module(module)
        except ImportError as exc:
            raise ModelError(PLUGINS_VARIABLE, f"cannot import {module!r}: {exc}") from None
