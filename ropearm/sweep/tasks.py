"""The worker side of a sweep: run batches of tasks against per-process cached models.

A worker process keeps, in module-level dictionaries, the parsed base of every sweep it has
seen (by the sweep's digest) and one compiled :class:`~ropearm.Model` per topology (by the
topology digest). A task changes numbers only, through ``Model.with_description``, which
reuses the compiled library: no task generates or compiles code. The client builds the
library (and the vibration analysis functions) into the shared cache directory before it
dispatches anything, and tells the workers where that directory is.

Every task catches its own failures: a diverged simulation is a row with status
``diverged`` (and the figures of the diverged run), a value the model's validation rejects
is ``invalid``, anything else that raises is ``failed`` with the error text. None of them
takes the worker down.
"""

from __future__ import annotations

import json
import math
import os
import socket
import threading
import time
import traceback
import zlib
from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .. import __version__
from ..codegen.build import CFLAGS, LIB_NAME
from ..codegen.cache import cache_dir, compiler, library_key
from ..compiled import Model
from ..dynamics.topology import Topology
from ..jobs import pipeline, registry
from ..model.description import ModelDescription
from ..model.errors import ModelError
from .spec import Parameter, Target, _check_job_numbers, apply_params, core_job

_LOCK = threading.RLock()
_BASES: OrderedDict[str, Base] = OrderedDict()  # recent sweeps by digest (long-lived workers)
BASE_CACHE = 8
_MODELS: dict[str, Any] = {}  # topology digest -> Model
#: recent task models by (topology digest, the model-changing parameter values): tasks of a
#: grid that differ only in job fields share one description and model
_TASK_MODELS: OrderedDict[tuple, Any] = OrderedDict()
TASK_MODEL_CACHE = 64
#: what this process did: models loaded from the cache, libraries it had to compile
STATS = {"models_loaded": 0, "libraries_compiled": 0, "tasks": 0}


@dataclass
class Base:
    """What every task of a sweep shares (sent to the workers compressed, parsed once)."""

    digest: str
    kind: str
    job: dict
    model_json: str
    parameters: list[dict]
    figures: list[str]
    capstan: bool | None
    max_steps: int
    cache_dir: str | None
    _description: Any = field(default=None, repr=False)
    _parameters: Any = field(default=None, repr=False)

    def fresh_model(self) -> dict:
        """A new copy of the base model description dict."""
        return json.loads(self.model_json)

    def description(self):
        """The base :class:`ModelDescription` (parsed once)."""
        with _LOCK:
            if self._description is None:
                self._description = ModelDescription.from_dict(self.fresh_model())
            return self._description

    def params(self) -> list:
        """The parameters as :class:`~ropearm.sweep.spec.Parameter` (targets and apply)."""
        with _LOCK:
            if self._parameters is None:
                self._parameters = [
                    Parameter(
                        p["name"],
                        tuple(
                            Target(scope, ".".join(tok), tuple(tok)) for scope, tok in p["targets"]
                        ),
                        p["apply"],
                        None,
                        None,
                        False,
                        {},
                    )
                    for p in self.parameters
                ]
            return self._parameters


def encode_base(spec, cache_dir: str | None) -> bytes:
    """The compressed base of a sweep for the workers (a few kB even for the paper arm)."""
    data = {
        "digest": spec.digest,
        "kind": spec.kind,
        "job": spec.job,
        "model_json": json.dumps(spec.model, separators=(",", ":")),
        "parameters": [
            {
                "name": p.name,
                "apply": p.apply,
                "targets": [[t.scope, list(t.tokens)] for t in p.targets],
            }
            for p in spec.parameters
        ],
        "figures": list(spec.figures),
        "capstan": spec.capstan,
        "max_steps": spec.max_steps,
        "cache_dir": cache_dir,
    }
    return zlib.compress(json.dumps(data, separators=(",", ":")).encode(), 6)


def decode_base(blob: bytes) -> Base:
    """The parsed base of a sweep, cached in this process by the sweep's digest."""
    data = json.loads(zlib.decompress(blob))
    with _LOCK:
        base = _BASES.get(data["digest"])
        if base is None:
            base = Base(**data)
            _BASES[base.digest] = base
            while len(_BASES) > BASE_CACHE:
                _BASES.popitem(last=False)
        _BASES.move_to_end(base.digest)
        return base


class _CacheDir:
    """Point the library cache at the client's directory while a model is loaded (when this
    machine sees that directory); the worker's own cache otherwise."""

    def __init__(self, path: str | None) -> None:
        self.path = path if path and os.path.isdir(path) else None
        self.old: str | None = None

    def __enter__(self) -> None:
        if self.path is not None:
            self.old = os.environ.get("ROPEARM_CACHE_DIR")
            os.environ["ROPEARM_CACHE_DIR"] = self.path

    def __exit__(self, *exc: object) -> None:
        if self.path is not None:
            if self.old is None:
                os.environ.pop("ROPEARM_CACHE_DIR", None)
            else:
                os.environ["ROPEARM_CACHE_DIR"] = self.old


def core_spec(kind: str, job: dict):
    """The job core's spec of a task's job (its sweep-only fields left out)."""
    return pipeline.parse(kind, core_job(kind, job), where="job.")


def model_options(kind: str, job: dict) -> dict:
    """The ``Model`` options (variant, formulation, Jacobian) a job of ``kind`` needs: the
    job core's, with the Jacobian also where a sweep-only setting needs it (an implicit
    reference run)."""
    opts = pipeline.model_options(core_spec(kind, job))
    needs_jacobian = registry.get(kind).sweep.needs_jacobian
    if needs_jacobian is not None and needs_jacobian(job):
        opts["jacobian"] = True
    opts.pop("capstan")
    return opts


def base_model(base: Base, description) -> Any:
    """This process's compiled model of the sweep's topology (loaded once per topology)."""
    opts = model_options(base.kind, base.job)
    top = Topology.of(description, capstan=base.capstan, **opts)
    key = top.digest()
    with _LOCK:
        model = _MODELS.get(key)
        if model is None:
            with _CacheDir(base.cache_dir):
                lib_dir = cache_dir() / library_key(top.to_dict(), compiler(), CFLAGS)
                cached = (lib_dir / LIB_NAME).is_file() and (lib_dir / "meta.json").is_file()
                model = Model(description, capstan=top.capstan, **opts)
            STATS["models_loaded"] += 1
            STATS["libraries_compiled"] += 0 if cached else 1
            _MODELS[key] = model
        return model


def _worker_name() -> str:
    try:
        from distributed import get_worker

        return get_worker().address
    except (ImportError, ValueError):
        return f"local:{socket.gethostname()}:{os.getpid()}"


def run_batch(blob: bytes, tasks: Sequence[tuple[int, str, dict, int]]) -> list[dict]:
    """Run tasks ``(index, task_id, params, attempt)`` of the sweep ``blob``; their rows."""
    base = decode_base(blob)
    worker = _worker_name()
    return [run_task(base, *t, worker=worker) for t in tasks]


def run_task(
    base: Base, index: int, task_id: str, params: dict, attempt: int = 1, worker: str = ""
) -> dict:
    """One row: the figures of one task, its status and error, attempt number, wall time."""
    t0 = time.perf_counter()
    figures: dict[str, Any] = {}
    status, error = "succeeded", ""
    try:
        figures, status, error = _compute(base, params)
    except ModelError as exc:
        status, error = "invalid", str(exc)
    except Exception as exc:
        status = "failed"
        tb = traceback.extract_tb(exc.__traceback__)
        where = f" (at {tb[-1].filename.rsplit('/', 1)[-1]}:{tb[-1].lineno})" if tb else ""
        error = f"{type(exc).__name__}: {exc}{where}"
    STATS["tasks"] += 1
    return {
        "task_id": task_id,
        "index": index,
        "params": params,
        "figures": {f: _clean(figures.get(f)) for f in base.figures},
        "status": status,
        "error": error,
        "attempts": attempt,
        "wall_s": time.perf_counter() - t0,
        "worker": worker,
    }


def _clean(v: Any) -> Any:
    if v is None:
        return None
    if isinstance(v, bool | np.bool_):
        return bool(v)
    if isinstance(v, int | np.integer):
        return int(v)
    v = float(v)
    return v if math.isfinite(v) else None


def _compute(base: Base, params: dict) -> tuple[dict, str, str]:
    job, model_dict = apply_params(base.job, base.fresh_model, base.params(), params)
    _check_job_numbers(base.kind, job, base.max_steps)
    model = base_model(base, base.description())
    if model_dict is not None:
        key = (
            model.topology.digest(),
            base.digest,
            json.dumps([params[p.name] for p in base.params() if p.scope_model]),
        )
        with _LOCK:
            cached = _TASK_MODELS.get(key)
            if cached is not None:
                _TASK_MODELS.move_to_end(key)
        if cached is None:
            cached = model.with_description(ModelDescription.from_dict(model_dict))
            with _LOCK:
                _TASK_MODELS[key] = cached
                while len(_TASK_MODELS) > TASK_MODEL_CACHE:
                    _TASK_MODELS.popitem(last=False)
        model = cached
    figures_of = registry.get(base.kind).sweep.figures_of
    return figures_of(model, core_spec(base.kind, job), job, base.max_steps)


def worker_info() -> dict:
    """This process: ropearm version, pid, host, and :data:`STATS` (for ``client.run``)."""
    return {"ropearm": __version__, "pid": os.getpid(), "host": socket.gethostname(), **STATS}
