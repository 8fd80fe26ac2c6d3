"""Sweep specifications: validated up front, expanded into tasks with stable ids.

A sweep spec (JSON) names a base job, the parameters to vary and the figures to collect::

    {
      "format": "ropearm.sweep/1",
      "name": "fmax-vs-stiffness",
      "job": {"kind": "modal", "preset": "paper"},
      "parameters": [
        {"path": "kc_scale", "values": [0.1, 1, 10]},
        {"path": "driving_ropes[*].youngs_modulus_pa", "geomspace": [1e10, 1e12, 5]}
      ],
      "mode": "grid",
      "figures": ["f_max_hz"]
    }

The base job is a job of the job core (``ropearm.jobs``: the same fields, the same validation
as the CLI and the HTTP service) with a ``kind`` (a sweepable kind: ``simulation``, ``modal``
or ``stability``) and a few sweep-only fields (its kind's SweepFacet, :func:`job_fields`).
A parameter path is either a field of the job (``dt``, ``kc_scale``,
``initial_state.joint_rates_rad_s``, ...) or a path into the model description in the syntax of
:meth:`ModelDescription.replace_values` (``driving_ropes[*].pretension_n``); the prefixes
``job.`` and ``model.`` make the choice explicit. ``"apply": "scale"`` multiplies the base
value(s) by the parameter instead of setting them; a parameter may name several paths (it
then needs a ``name``), so that one factor scales, for example, both Young's moduli and the
pretension.

Everything is checked by :func:`load_spec` before anything runs, and every error is a
:class:`~ropearm.model.ModelError` naming the field of the spec, for example
``parameters[1].path: unknown field 'x'; ...`` or ``parameters[0].values[2]:
driving_ropes[0].youngs_modulus_pa must be in (0.0, inf), got -1.0``.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import math
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..enums import SWEEP_MODES, SWEEP_PLOTS
from ..jobs import pipeline, registry
from ..jobs.registry import SweepFacet
from ..jobs.types import JobLimits
from ..model.description import ModelDescription
from ..model.errors import ModelError

FORMAT = "ropearm.sweep/1"
MODES = SWEEP_MODES
APPLY = ("set", "scale")
VALUE_KEYS = ("values", "linspace", "geomspace")
RANDOM_KEYS = ("uniform", "loguniform")
PLOTS = SWEEP_PLOTS

#: default limits of :func:`load_spec` (the service may pass its own)
TASK_LIMIT = 100_000
MAX_STEPS = 10**7
#: combinations validated in full before the run when several parameters touch the model
FULL_CHECK_TASKS = 256
#: statuses of a row: ran and gave its figures / ran and the physics diverged (figures of the
#: diverged run, the message in ``error``) / rejected by validation (not retried) / raised
#: after every retry / not run (the sweep was interrupted; ``--resume`` runs it)
STATUSES = ("succeeded", "diverged", "invalid", "failed", "pending")
META_COLUMNS = ("status", "error", "attempts", "wall_s", "worker")


def facet(kind: str) -> SweepFacet:
    """How a sweep varies a job of ``kind`` (its kind's SweepFacet, from the registry)."""
    return registry.get(kind).sweep


def job_fields(kind: str) -> dict[str, Any]:
    """The base job of ``kind``: field -> default (None: no default / optional); the kind's
    fields and its sweep-only ones."""
    core = {name: f.default for name, f in registry.get(kind).spec.model_fields.items()}
    return {**core, **facet(kind).extra_fields}


#: the built-in sweepable kinds' base jobs (:func:`job_fields`) and figures: name -> (type,
#: description with unit); types: float, int, bool
JOB_FIELDS: dict[str, dict[str, Any]] = {k: job_fields(k) for k in registry.sweepable()}
FIGURES: dict[str, dict[str, tuple[str, str]]] = {
    k: dict(facet(k).figures) for k in registry.sweepable()
}

_TOKEN = re.compile(r"[^.\[\]]+|\[\*\]|\[\d+\]")


# ---------------------------------------------------------------------------------- paths
def parse_path(path: str, where: str) -> tuple[str, ...]:
    """The tokens of a field path (``a.b[2].c``, ``a[*].c``); ModelError at ``where``."""
    if not isinstance(path, str) or not path:
        raise ModelError(where, f"must be a non-empty field path string, got {path!r}")
    tokens = tuple(_TOKEN.findall(path))
    rebuilt = "".join(t if t.startswith("[") else "." + t for t in tokens).lstrip(".")
    if not tokens or tokens[0].startswith("[") or rebuilt != path:
        raise ModelError(where, f"{path!r} is not a valid field path (use a.b[2].c or a[*].c)")
    return tokens


def _join(where: str, tok: str) -> str:
    return f"{where}{tok}" if tok.startswith("[") else (f"{where}.{tok}" if where else tok)


def leaves(data: Any, tokens: Sequence[str], where: str = "") -> list[tuple[Any, Any, str]]:
    """Every (container, key, field path) a path reaches; ``[*]`` fans out over a list.

    Raises ModelError naming the first missing field."""
    out: list[tuple[Any, Any, str]] = []

    def walk(node: Any, toks: Sequence[str], at: str) -> None:
        tok, rest = toks[0], toks[1:]
        if tok.startswith("["):
            if not isinstance(node, list):
                raise ModelError(at, "is not a list")
            if tok == "[*]":
                idx = range(len(node))
                if not node:
                    raise ModelError(at, "is an empty list")
            else:
                i = int(tok[1:-1])
                if i >= len(node):
                    raise ModelError(f"{at}[{i}]", f"index out of range (0..{len(node) - 1})")
                idx = [i]
            for i in idx:
                if rest:
                    walk(node[i], rest, f"{at}[{i}]")
                else:
                    out.append((node, i, f"{at}[{i}]"))
        else:
            key_path = _join(at, tok)
            if not isinstance(node, dict):
                raise ModelError(key_path, f"no such field ({at or 'the top'} is not an object)")
            if tok not in node:
                known = [k for k in node if k not in ("format", "name", "description")]
                raise ModelError(key_path, f"no such field; the fields there: {known}")
            if rest:
                walk(node[tok], rest, key_path)
            else:
                out.append((node, tok, key_path))

    walk(data, list(tokens), where)
    return out


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float | np.integer | np.floating) and not isinstance(v, bool)


def _scaled(value: Any, factor: float, at: str) -> Any:
    if _is_number(value):
        return value * factor
    if isinstance(value, list) and value:
        return [_scaled(v, factor, f"{at}[{i}]") for i, v in enumerate(value)]
    raise ModelError(at, f"is not numeric ({value!r}), so it cannot be scaled")


def apply_target(data: Any, tokens: Sequence[str], apply: str, value: Any) -> None:
    """Set (or scale by) ``value`` every leaf a path reaches, in place."""
    for node, key, at in leaves(data, tokens):
        node[key] = value if apply == "set" else _scaled(node[key], value, at)


# ---------------------------------------------------------------------------------- spec
@dataclass(frozen=True)
class Target:
    """One field a parameter changes: in the ``job`` or in the ``model`` description."""

    scope: str
    path: str
    tokens: tuple[str, ...]


@dataclass(frozen=True)
class Parameter:
    """A varied quantity: its column name, the fields it changes, how, and its values.

    ``values`` holds the discrete values (grid, zip, random choice); ``distribution`` is
    ``("uniform" | "loguniform", lo, hi)`` for random sampling instead.
    """

    name: str
    targets: tuple[Target, ...]
    apply: str
    values: tuple[float | int, ...] | None
    distribution: tuple[str, float, float] | None
    integer: bool
    source: dict

    @property
    def scope_model(self) -> bool:
        """Whether this parameter changes the model description."""
        return any(t.scope == "model" for t in self.targets)

    def to_dict(self) -> dict:
        return dict(self.source)


@dataclass(frozen=True)
class Task:
    """One run of the base job with these parameter values (``index``: order in the sweep)."""

    index: int
    task_id: str
    params: dict[str, float | int]


def task_id(params: Mapping[str, Any]) -> str:
    """Stable id of a parameter combination: a hash of the names and values (repr-exact)."""
    text = json.dumps({k: params[k] for k in sorted(params)}, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


@dataclass(frozen=True)
class SweepSpec:
    """A validated sweep: base job, parameters, figures, mode; expands into :class:`Task` s.

    Build it with :func:`load_spec`. ``digest`` identifies what the results depend on (base
    job, model description, parameters, mode, seed, figures; not the execution options
    ``retries`` and ``batch_size``), so a resumed sweep can check it continues the same one.
    """

    name: str
    description: str
    kind: str
    job: dict
    model: dict
    parameters: tuple[Parameter, ...]
    mode: str
    samples: int | None
    seed: int | None
    figures: tuple[str, ...]
    retries: int
    batch_size: int | None
    plot: str
    capstan: bool | None
    max_steps: int
    tasks: tuple[Task, ...] = field(repr=False)
    duplicates: int = 0
    digest: str = ""

    @property
    def n_tasks(self) -> int:
        return len(self.tasks)

    @property
    def parameter_names(self) -> list[str]:
        return [p.name for p in self.parameters]

    @property
    def columns(self) -> list[str]:
        """Table columns: task_id, index, each parameter, each figure, status, error,
        attempts, wall_s, worker."""
        return ["task_id", "index", *self.parameter_names, *self.figures, *META_COLUMNS]

    def column_types(self) -> dict[str, str]:
        """Column -> ``str``, ``int``, ``float`` or ``bool``."""
        types = {"task_id": "str", "index": "int"}
        for p in self.parameters:
            types[p.name] = "int" if p.integer else "float"
        for f in self.figures:
            types[f] = facet(self.kind).figures[f][0]
        types.update(status="str", error="str", attempts="int", wall_s="float", worker="str")
        return types

    def to_dict(self) -> dict:
        """The normalised spec (defaults filled in), loadable by :func:`load_spec`."""
        job = {"kind": self.kind, **{k: v for k, v in self.job.items() if k != "model"}}
        job.pop("preset", None)
        job["model"] = self.model
        out: dict[str, Any] = {
            "format": FORMAT,
            "name": self.name,
            "description": self.description,
            "job": job,
            "parameters": [p.to_dict() for p in self.parameters],
            "mode": self.mode,
            "figures": list(self.figures),
            "retries": self.retries,
            "batch_size": self.batch_size,
            "plot": self.plot,
        }
        if self.mode == "random":
            out["samples"], out["seed"] = self.samples, self.seed
        return out

    def task_job_and_model(self, params: Mapping[str, Any]) -> tuple[dict, dict | None]:
        """The job dict and (if any parameter changes it) the model description dict of a
        task; neither validated here."""
        return apply_params(self.job, self.model, self.parameters, params)


def apply_params(
    job: dict,
    model: dict | Callable[[], dict],
    parameters: Sequence[Parameter],
    params: Mapping[str, Any],
) -> tuple[dict, dict | None]:
    """The job and model description (None: unchanged) with the parameter values applied.

    ``model`` is the base description dict (deep-copied when changed) or a function that
    returns a fresh copy of it."""
    new_job = copy.deepcopy(job)
    new_model = None
    for p in parameters:
        value = params[p.name]
        for t in p.targets:
            if t.scope == "job":
                apply_target(new_job, t.tokens, p.apply, value)
            else:
                if new_model is None:
                    new_model = model() if callable(model) else copy.deepcopy(model)
                apply_target(new_model, t.tokens, p.apply, value)
    return new_job, new_model


# ---------------------------------------------------------------------------------- loading
def _mapping(where: str, d: Any, required: Sequence[str], optional: Sequence[str]) -> dict:
    if not isinstance(d, Mapping):
        raise ModelError(where or "spec", f"must be an object, got {type(d).__name__}")
    for k in required:
        if k not in d:
            raise ModelError(_join(where, k), "is required")
    allowed = set(required) | set(optional)
    for k in d:
        if k not in allowed:
            raise ModelError(_join(where, str(k)), f"unknown field; allowed: {sorted(allowed)}")
    return dict(d)


def _int(where: str, v: Any, lo: int, hi: int) -> int:
    if isinstance(v, bool) or not isinstance(v, int | np.integer) or not lo <= v <= hi:
        raise ModelError(where, f"must be an integer in [{lo}, {hi}], got {v!r}")
    return int(v)


def _finite(where: str, v: Any) -> float:
    if not _is_number(v) or not math.isfinite(float(v)):
        raise ModelError(where, f"must be a finite number, got {v!r}")
    return float(v)


def core_job(kind: str, job: Mapping[str, Any]) -> dict:
    """The fields of a sweep's base job that the job core knows (the rest are sweep-only)."""
    known = registry.get(kind).spec.model_fields
    return {k: v for k, v in job.items() if k in known}


def _core_check(kind: str, job: dict, max_steps: int, where: str = "job") -> ModelDescription:
    """Validate a base job with the job core (:func:`ropearm.jobs.check`); its model
    description. Errors name the field under ``where``."""
    try:
        spec = pipeline.parse(kind, core_job(kind, job))
        pipeline.check(spec, JobLimits(max_steps=max_steps))
        return pipeline.description_of(spec)
    except ModelError as exc:
        raise ModelError(f"{where}.{exc.field}" if exc.field else where, exc.reason) from None


def _check_job_numbers(kind: str, job: dict, max_steps: int, where: str = "job") -> None:
    """The job's numbers of one task (cheap: run per task, no model description parsed)."""
    facet(kind).check_numbers(job, max_steps, where)


def _check_job_rest(
    kind: str, job: dict, desc: ModelDescription, where: str = "job", *, nested: bool = True
) -> None:
    """The sweep-only settings of a job (the kind's), and, when ``nested``, the whole job
    again through the job core (a parameter changed its initial state or inputs)."""
    extra = facet(kind).check_extra
    if extra is not None:
        extra(job, where, lambda changed: _core_check(kind, changed, 10**18, where))
    if nested:
        _core_check(kind, {**job, "model": desc.to_dict(), "preset": None}, 10**18, where)


def _normalise_job(d: Any) -> tuple[str, dict]:
    if not isinstance(d, Mapping):
        raise ModelError("job", f"must be an object, got {type(d).__name__}")
    kind = d.get("kind")
    kinds = registry.sweepable()
    if kind not in kinds:
        raise ModelError("job.kind", f"must be one of {kinds}, got {kind!r}")
    fields = job_fields(kind)
    d = _mapping("job", d, ["kind"], list(fields))
    job = {k: copy.deepcopy(d.get(k, v)) for k, v in fields.items()}
    if job["preset"] is not None and job["model"] is not None:
        raise ModelError("job.preset", "give either preset or model, not both")
    if job["preset"] is None and job["model"] is None:
        job["preset"] = "paper"
    defaults = facet(kind).defaults
    if defaults is not None:
        defaults(job)
    return kind, job


MAX_VALUE_CHECKS = 64


def _values_of(where: str, d: dict, mode: str) -> tuple[tuple | None, tuple | None]:
    present = [k for k in (*VALUE_KEYS, *RANDOM_KEYS) if k in d]
    if len(present) != 1:
        keys = list(VALUE_KEYS) + (list(RANDOM_KEYS) if mode == "random" else [])
        raise ModelError(where, f"give exactly one of {keys}, got {present or 'none'}")
    key = present[0]
    raw = d[key]
    at = f"{where}.{key}"
    if key == "values":
        if isinstance(raw, str | bytes) or not isinstance(raw, Sequence) or not raw:
            raise ModelError(at, f"must be a non-empty list of numbers, got {raw!r}")
        if len(raw) > TASK_LIMIT:
            raise ModelError(at, f"has {len(raw)} values, over the limit of {TASK_LIMIT}")
        for i, v in enumerate(raw):
            _finite(f"{at}[{i}]", v)
        return tuple(raw), None
    if key in ("linspace", "geomspace"):
        if not isinstance(raw, Sequence) or isinstance(raw, str | bytes) or len(raw) != 3:
            raise ModelError(at, f"must be [start, stop, num], got {raw!r}")
        start, stop = _finite(f"{at}[0]", raw[0]), _finite(f"{at}[1]", raw[1])
        num = _int(f"{at}[2]", raw[2], 1, TASK_LIMIT)
        if key == "geomspace":
            if start <= 0 or stop <= 0:
                raise ModelError(at, f"start and stop must be > 0, got {raw!r}")
            vals = np.geomspace(start, stop, num)
        else:
            vals = np.linspace(start, stop, num)
        return tuple(float(v) for v in vals), None
    if mode != "random":
        raise ModelError(at, f"is for mode 'random' only (this sweep's mode is {mode!r})")
    if not isinstance(raw, Sequence) or isinstance(raw, str | bytes) or len(raw) != 2:
        raise ModelError(at, f"must be [low, high], got {raw!r}")
    lo, hi = _finite(f"{at}[0]", raw[0]), _finite(f"{at}[1]", raw[1])
    if not lo < hi:
        raise ModelError(at, f"needs low < high, got {raw!r}")
    if key == "loguniform" and lo <= 0:
        raise ModelError(at, f"needs low > 0, got {raw!r}")
    return None, (key, lo, hi)


def _typed_values(where: str, key: str, values: tuple, integer: bool) -> tuple:
    if not integer:
        return tuple(float(v) for v in values)
    out = []
    for i, v in enumerate(values):
        if not float(v).is_integer():
            at = f"{where}.{key}[{i}]" if key == "values" else f"{where}.{key}"
            raise ModelError(at, f"the field takes integers, got {v!r}")
        out.append(int(v))
    return tuple(out)


def _value_checks(i: int, p: Parameter) -> list[tuple[str, Any]]:
    """(spec field, value) pairs to validate on their own: every distinct value (or, for
    many values, the extremes and an even sample: the fields' ranges are intervals)."""
    if p.values is None:
        name, lo, hi = p.distribution  # type: ignore[misc]
        return [(f"parameters[{i}].{name}[0]", lo), (f"parameters[{i}].{name}[1]", hi)]
    key = next(k for k in VALUE_KEYS if k in p.source)
    pairs: list[tuple[str, Any]] = []
    seen = set()
    for j, v in enumerate(p.values):
        if v not in seen:
            seen.add(v)
            where = (
                f"parameters[{i}].values[{j}]"
                if key == "values"
                else (f"parameters[{i}].{key} (value {v!r})")
            )
            pairs.append((where, v))
    if len(pairs) > MAX_VALUE_CHECKS:
        lo = min(range(len(pairs)), key=lambda k: pairs[k][1])
        hi = max(range(len(pairs)), key=lambda k: pairs[k][1])
        step = (len(pairs) - 1) / (MAX_VALUE_CHECKS - 3)
        keep = {lo, hi, *(round(k * step) for k in range(MAX_VALUE_CHECKS - 2))}
        pairs = [pairs[k] for k in sorted(keep)]
    return pairs


def _resolve_target(
    where: str, path: str, kind: str, job: dict, model: dict, apply: str = "set"
) -> Target:
    tokens = parse_path(path, where)
    scope = None
    if tokens[0] in ("job", "model") and len(tokens) > 1:
        scope, tokens = tokens[0], tokens[1:]
    elif tokens[0] in job:
        scope = "job"
    elif tokens[0] in model:
        scope = "model"
    numeric_job = facet(kind).numeric_fields
    nested = facet(kind).nested_fields
    model_keys = [k for k in model if k not in ("format", "name", "description")]
    if scope is None:
        raise ModelError(
            where,
            f"unknown field {tokens[0]!r}; fields of the model description: {model_keys}; "
            f"numeric fields of the {kind} job: {list(numeric_job) + list(nested)}",
        )
    if scope == "job":
        if tokens[0] not in job:
            raise ModelError(
                where,
                f"unknown field {tokens[0]!r} of the {kind} job; numeric fields: "
                f"{list(numeric_job) + list(nested)}",
            )
        if tokens[0] not in numeric_job and tokens[0] not in nested:
            raise ModelError(
                where,
                f"{tokens[0]!r} is not a numeric field of the {kind} job (sweeps vary numbers; "
                f"numeric fields: {list(numeric_job) + list(nested)}); run one sweep per "
                "setting instead",
            )
        if tokens[0] in numeric_job and len(tokens) > 1:
            raise ModelError(where, f"{tokens[0]!r} is a number; it has no fields")
        data = job
    else:
        if tokens[0] in ("format", "name", "description"):
            raise ModelError(where, f"{tokens[0]!r} is not a numeric field")
        data = model
    try:
        found = leaves(data, tokens)
    except ModelError as exc:
        raise ModelError(where, f"unknown field {exc.field!r} ({exc.reason})") from None
    for _node, key, at in found:
        value = _node[key]
        if key == "body":
            raise ModelError(
                where,
                f"{at} is a rope routing index: it changes the topology (the generated "
                "code); sweeps vary the parameters of one topology",
            )
        if isinstance(value, dict):
            raise ModelError(where, f"{at} is an object, not a number; give a path to a number")
        if isinstance(value, str | bool) or (
            value is None and (apply == "scale" or at != "reference_dt")
        ):
            raise ModelError(where, f"{at} is not a numeric field (its value is {value!r})")
    return Target(scope, ".".join(tokens).replace(".[", "["), tokens)


def load_spec(
    data: Mapping[str, Any] | str,
    *,
    task_limit: int = TASK_LIMIT,
    max_steps: int = MAX_STEPS,
) -> SweepSpec:
    """Validate a sweep spec (a dict, or JSON text) and expand its tasks.

    Checks, before anything runs: the spec's fields; the base job (kind, model description,
    variant, method, steps, initial state, inputs) through the job core's validation;
    each parameter's path against the job and the model description, and its values by
    applying each to the base and validating (the description's own checks name the field;
    beyond :data:`MAX_VALUE_CHECKS` distinct values, the extremes and an even sample); the
    job's numbers of every task (``dt <= t_end``, at most ``max_steps`` steps per task); when
    several parameters change the model, every combination in full (up to
    :data:`FULL_CHECK_TASKS`, else the grid's corners and an even sample; a combination that
    still fails at run time becomes a row with status ``invalid``); the figure names for the
    job kind; the number of tasks against ``task_limit``.

    Raises :class:`~ropearm.model.ModelError` (a ValueError) naming the spec's field.
    """
    if isinstance(data, str | bytes):
        try:
            data = json.loads(data)
        except json.JSONDecodeError as exc:
            raise ModelError("spec", f"is not valid JSON: {exc}") from None
    d = _mapping("", data, ["job", "parameters"], _TOP_FIELDS)
    if d.get("format", FORMAT) != FORMAT:
        raise ModelError("format", f"must be {FORMAT!r}, got {d.get('format')!r}")
    name = d.get("name", "sweep")
    if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z0-9_.+-]{1,100}", name):
        raise ModelError("name", f"must be 1-100 characters of A-Z a-z 0-9 _ . + -, got {name!r}")
    description = d.get("description", "")
    if not isinstance(description, str):
        raise ModelError("description", "must be a string")
    mode = d.get("mode", "grid")
    if mode not in MODES:
        raise ModelError("mode", f"must be one of {list(MODES)}, got {mode!r}")
    samples = seed = None
    if mode == "random":
        if "samples" not in d:
            raise ModelError("samples", "is required for mode 'random'")
        if "seed" not in d:
            raise ModelError("seed", "is required for mode 'random' (results are reproducible)")
        samples = _int("samples", d["samples"], 1, task_limit)
        seed = _int("seed", d["seed"], 0, 2**63 - 1)
    else:
        for k in ("samples", "seed"):
            if k in d:
                raise ModelError(k, f"is for mode 'random' only (mode is {mode!r})")
    retries = _int("retries", d.get("retries", 2), 0, 10)
    batch_size = d.get("batch_size")
    if batch_size is not None:
        batch_size = _int("batch_size", batch_size, 1, 10_000)
    plot = d.get("plot", "generic")
    if plot not in PLOTS:
        raise ModelError("plot", f"must be one of {list(PLOTS)}, got {plot!r}")

    kind, full_job = _normalise_job(d["job"])
    desc = _core_check(kind, full_job, max_steps)
    job = {k: v for k, v in full_job.items() if k not in ("preset", "model")}
    _check_job_numbers(kind, job, max_steps)
    _check_job_rest(kind, job, desc, nested=False)
    model = desc.to_dict()
    model_json = json.dumps(model)

    def fresh() -> dict:
        return json.loads(model_json)

    figs = _figures(d.get("figures", list(facet(kind).default_figures)), kind, job)
    params = _parameters(d["parameters"], kind, job, model, mode, {*figs})

    # every value of every parameter on its own, applied to the base (errors of a job field
    # another parameter varies too wait for the per-task check of the job's numbers)
    job_fields = [{t.tokens[0] for t in p.targets if t.scope == "job"} for p in params]
    for i, p in enumerate(params):
        others = frozenset().union(*(f for k, f in enumerate(job_fields) if k != i))
        for where, v in _value_checks(i, p):
            _check_values(kind, job, fresh, desc, [p], {p.name: v}, max_steps, where, defer=others)

    tasks, duplicates = _expand(params, mode, samples, seed, task_limit)
    # the job's numbers of every task (cheap), and every combination of the model when
    # several parameters change it together (their checks may interact)
    job_params = [p for p in params if any(t.scope == "job" for t in p.targets)]
    model_params = [p for p in params if any(t.scope == "model" for t in p.targets)]
    if len(job_params) > 1:
        for t in tasks:
            new_job, _ = apply_params(job, model, job_params, t.params)
            try:
                _check_job_numbers(kind, new_job, max_steps)
            except ModelError as exc:
                raise ModelError(
                    "parameters", f"the task {_describe(t.params)}: {exc.field} {exc.reason}"
                ) from None
    if len(model_params) > 1:
        for t in _check_sample(tasks, params, mode):
            _check_values(
                kind, job, fresh, desc, params, t.params, max_steps, "parameters", combo=True
            )

    capstan = True if any("friction" in t.tokens for p in params for t in p.targets) else None
    spec = SweepSpec(
        name=name,
        description=description,
        kind=kind,
        job=job,
        model=model,
        parameters=tuple(params),
        mode=mode,
        samples=samples,
        seed=seed,
        figures=tuple(figs),
        retries=retries,
        batch_size=batch_size,
        plot=plot,
        capstan=capstan,
        max_steps=max_steps,
        tasks=tuple(tasks),
        duplicates=duplicates,
    )
    identity = {
        "format": FORMAT,
        "kind": kind,
        "job": job,
        "model": model,
        "parameters": [
            {
                "name": p.name,
                "targets": [[t.scope, t.path] for t in p.targets],
                "apply": p.apply,
                "values": p.values,
                "distribution": p.distribution,
            }
            for p in params
        ],
        "mode": mode,
        "samples": samples,
        "seed": seed,
        "figures": list(figs),
        "max_steps": max_steps,
    }
    digest = hashlib.sha256(
        json.dumps(identity, sort_keys=True, separators=(",", ":")).encode()
    ).hexdigest()[:32]
    object.__setattr__(spec, "digest", digest)
    return spec


_TOP_FIELDS = (
    "format",
    "name",
    "description",
    "mode",
    "samples",
    "seed",
    "figures",
    "retries",
    "batch_size",
    "plot",
)


def _figures(figs: Any, kind: str, job: dict) -> list[str]:
    if isinstance(figs, str | bytes) or not isinstance(figs, Sequence) or not figs:
        raise ModelError("figures", f"must be a non-empty list of figure names, got {figs!r}")
    known = facet(kind).figures
    out = []
    for i, f in enumerate(figs):
        if f not in known:
            raise ModelError(
                f"figures[{i}]", f"unknown figure {f!r} for a {kind} job; known: {list(known)}"
            )
        if f in out:
            raise ModelError(f"figures[{i}]", f"lists {f!r} twice")
        need = facet(kind).figure_needs.get(f)
        if need is not None:
            key, value = need
            if (value is None and job[key] is None) or (value is not None and job[key] != value):
                what = "set" if value is None else json.dumps(value)
                raise ModelError(f"figures[{i}]", f"{f} needs job.{key} = {what}")
        out.append(f)
    return out


def _parameters(
    plist: Any, kind: str, job: dict, model: dict, mode: str, reserved: set[str]
) -> list[Parameter]:
    if isinstance(plist, str | bytes) or not isinstance(plist, Sequence) or not plist:
        raise ModelError("parameters", "must be a non-empty list of parameters")
    reserved = {"task_id", "index", *META_COLUMNS, *reserved}
    params: list[Parameter] = []
    seen_paths: dict[tuple[str, str], int] = {}
    for i, pd in enumerate(plist):
        where = f"parameters[{i}]"
        pd = _mapping(where, pd, ["path"], ["name", "apply", *VALUE_KEYS, *RANDOM_KEYS])
        raw_paths = pd["path"]
        if isinstance(raw_paths, str):
            paths = [raw_paths]
            pname = pd.get("name", raw_paths)
        else:
            if isinstance(raw_paths, bytes) or not isinstance(raw_paths, Sequence) or not raw_paths:
                raise ModelError(f"{where}.path", "must be a field path or a list of them")
            paths = list(raw_paths)
            if "name" not in pd:
                raise ModelError(f"{where}.name", "is required when path lists several fields")
            pname = pd["name"]
        if not isinstance(pname, str) or not re.fullmatch(r"[A-Za-z0-9_.\[\]*+-]{1,200}", pname):
            raise ModelError(f"{where}.name", f"must be a short column name, got {pname!r}")
        if pname in reserved:
            raise ModelError(f"{where}.name", f"{pname!r} is already a column of the table")
        reserved.add(pname)
        apply = pd.get("apply", "set")
        if apply not in APPLY:
            raise ModelError(f"{where}.apply", f"must be one of {list(APPLY)}, got {apply!r}")
        targets = []
        for j, path in enumerate(paths):
            at = f"{where}.path" if isinstance(raw_paths, str) else f"{where}.path[{j}]"
            t = _resolve_target(at, path, kind, job, model, apply)
            if (t.scope, t.path) in seen_paths:
                raise ModelError(
                    at, f"{t.path!r} is already varied by parameters[{seen_paths[t.scope, t.path]}]"
                )
            seen_paths[t.scope, t.path] = i
            targets.append(t)
        integer = apply == "set" and any(
            t.scope == "job" and t.tokens[0] in facet(kind).integer_fields for t in targets
        )
        values, dist = _values_of(where, pd, mode)
        if integer and dist is not None:
            raise ModelError(where, "an integer field takes a list of values, not a distribution")
        if values is not None:
            key = next(k for k in VALUE_KEYS if k in pd)
            values = _typed_values(where, key, values, integer)
        params.append(Parameter(pname, tuple(targets), apply, values, dist, integer, dict(pd)))
    return params


def _describe(params: Mapping[str, Any]) -> str:
    return "{" + ", ".join(f"{k} = {v!r}" for k, v in params.items()) + "}"


def _check_values(
    kind: str,
    job: dict,
    model: dict | Callable[[], dict],
    desc: ModelDescription,
    params: Sequence[Parameter],
    values: Mapping[str, Any],
    max_steps: int,
    where: str,
    combo: bool = False,
    defer: frozenset[str] = frozenset(),
) -> None:
    """Apply ``values`` to the base job and model and validate; ModelError at ``where``.

    Errors of the job fields in ``defer`` (varied by other parameters too: checked per task
    instead) are ignored."""
    try:
        new_job, new_model = apply_params(job, model, params, values)
        if new_model is not None:
            ModelDescription.from_dict(new_model)
        _check_job_numbers(kind, new_job, max_steps, where="job")
        touched = {t.tokens[0] for p in params for t in p.targets if t.scope == "job"}
        if touched & {"initial_state", "inputs"}:
            _check_job_rest(kind, new_job, desc, where="job")
    except ModelError as exc:
        if exc.field.startswith("job.") and parse_path(exc.field[4:], "")[0] in defer:
            return
        text = f"{exc.field} {exc.reason}" if exc.field else exc.reason
        if combo:
            text = f"the task {_describe(values)}: {text}"
        raise ModelError(where, text) from None


def _expand(
    params: Sequence[Parameter], mode: str, samples: int | None, seed: int | None, limit: int
) -> tuple[list[Task], int]:
    if mode == "grid":
        n = math.prod(len(p.values) for p in params)  # type: ignore[arg-type]
        if n > limit:
            raise ModelError(
                "parameters", f"the grid has {n} tasks, over the limit of {limit} per sweep"
            )
        combos = itertools.product(*(p.values for p in params))  # type: ignore[misc]
    elif mode == "zip":
        lengths = [len(p.values) for p in params]  # type: ignore[arg-type]
        for i, m in enumerate(lengths):
            if m != lengths[0]:
                raise ModelError(
                    f"parameters[{i}]",
                    f"has {m} values, parameters[0] has {lengths[0]}: mode 'zip' needs equal "
                    "lengths",
                )
        combos = zip(*(p.values for p in params), strict=True)  # type: ignore[misc]
    else:
        rng = np.random.default_rng(seed)
        columns = []
        for p in params:
            if p.values is not None:
                idx = rng.integers(0, len(p.values), size=samples)
                columns.append([p.values[int(k)] for k in idx])
            else:
                name, lo, hi = p.distribution  # type: ignore[misc]
                if name == "uniform":
                    columns.append([float(v) for v in rng.uniform(lo, hi, size=samples)])
                else:
                    u = rng.uniform(math.log(lo), math.log(hi), size=samples)
                    columns.append([float(v) for v in np.clip(np.exp(u), lo, hi)])
        combos = zip(*columns, strict=True)
    tasks, seen, dup = [], set(), 0
    for combo in combos:
        values = {p.name: v for p, v in zip(params, combo, strict=True)}
        tid = task_id(values)
        if tid in seen:
            dup += 1
            continue
        seen.add(tid)
        tasks.append(Task(len(tasks), tid, values))
    return tasks, dup


def _check_sample(tasks: Sequence[Task], params: Sequence[Parameter], mode: str) -> list[Task]:
    """Every task when there are few; else the grid's corners and an even sample."""
    if len(tasks) <= FULL_CHECK_TASKS:
        return list(tasks)
    chosen: dict[str, Task] = {}
    if mode == "grid":
        by_values = {tuple(t.params[p.name] for p in params): t for t in tasks}
        ends = [(min(p.values), max(p.values)) for p in params]  # type: ignore[type-var]
        if 2 ** len(params) <= FULL_CHECK_TASKS // 2:
            for corner in itertools.product(*ends):
                t = by_values.get(corner)
                if t is not None:
                    chosen[t.task_id] = t
    step = len(tasks) / (FULL_CHECK_TASKS - len(chosen))
    for k in range(FULL_CHECK_TASKS - len(chosen)):
        t = tasks[min(len(tasks) - 1, int(k * step))]
        chosen[t.task_id] = t
    chosen[tasks[-1].task_id] = tasks[-1]
    return sorted(chosen.values(), key=lambda t: t.index)
