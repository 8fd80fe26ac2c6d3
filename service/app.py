"""The ropearm HTTP API (FastAPI), versioned under /v1.

Configuration (environment): ``ROPEARM_DATA_DIR`` (jobs database and results, default
``./ropearm-data``), ``ROPEARM_API_TOKEN`` (bearer token required on every route but
/healthz when set), ``ROPEARM_WORKERS`` (job processes, default the CPU count),
``ROPEARM_MAX_QUEUE`` (queued jobs before 429, 64), ``ROPEARM_MAX_STEPS`` (per job, 1e7),
``ROPEARM_MAX_OUTPUT_BYTES`` (per result, 2e8), ``ROPEARM_MAX_WALL_S`` (per job, 3600),
``ROPEARM_MAX_BODY_BYTES`` (request bodies, 2e6), ``ROPEARM_SNAPSHOT_S`` (how often a running
job writes its samples so far, 2 s), ``ROPEARM_MAX_SWEEP_TASKS`` (tasks per sweep, 1e4),
``ROPEARM_SWEEP_WORKERS`` (local Dask worker processes of a sweep, default the CPU count),
``ROPEARM_DASK_SCHEDULER`` (run sweeps on this Dask scheduler instead).
"""

from __future__ import annotations

import gc
import hmac
import io
import json
import os
import threading
import time
import uuid
from contextlib import asynccontextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np
from fastapi import FastAPI, Header, HTTPException, Query, Request
from fastapi.openapi.utils import get_openapi
from fastapi.responses import FileResponse, JSONResponse, Response

import ropearm
from ropearm.model import ModelError, preset
from ropearm.model.presets import PRESETS
from ropearm.sim.result import json_safe

from .executor import Executor
from .jobs import (
    AnalysisSpec,
    JobList,
    JobView,
    SimulationSpec,
    Status,
    build_model,
    check_simulation,
    description_of,
)
from .model_schema import openapi_components
from .store import STATUSES, JobStore
from .sweeps import SweepBody, SweepList, SweepView, check_sweep, sweep_dir


def env_number(name: str, default: float | None, lo: float, hi: float, integer: bool = True):
    """The number in environment variable ``name`` (``default`` when unset or empty), checked
    to lie in [lo, hi]; a ValueError naming the variable otherwise."""
    text = os.environ.get(name, "")
    if not text.strip():
        return default
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not lo <= value <= hi or (integer and value != int(value)):
        kind = "an integer" if integer else "a number"
        raise ValueError(f"{name}: must be {kind} in [{lo:g}, {hi:g}], got {text!r}")
    return int(value) if integer else value


def _env(name: str, default: float | None, lo: float, hi: float, integer: bool = True):
    return field(default_factory=lambda: env_number(name, default, lo, hi, integer))


@dataclass
class Settings:
    """The service's configuration, from the environment (see the module docstring)."""

    data_dir: Path = field(
        default_factory=lambda: Path(os.environ.get("ROPEARM_DATA_DIR", "ropearm-data"))
    )
    token: str | None = field(default_factory=lambda: os.environ.get("ROPEARM_API_TOKEN") or None)
    workers: int = _env("ROPEARM_WORKERS", os.cpu_count() or 1, 1, 1024)
    max_queue: int = _env("ROPEARM_MAX_QUEUE", 64, 1, 10**6)
    max_steps: int = _env("ROPEARM_MAX_STEPS", 10**7, 1, 10**12)
    max_output_bytes: int = _env("ROPEARM_MAX_OUTPUT_BYTES", 2 * 10**8, 1, 10**13)
    max_wall_s: float = _env("ROPEARM_MAX_WALL_S", 3600.0, 0.001, 1e9, integer=False)
    max_sweep_tasks: int = _env("ROPEARM_MAX_SWEEP_TASKS", 10_000, 1, 10**6)
    sweep_workers: int | None = _env("ROPEARM_SWEEP_WORKERS", None, 1, 512)
    snapshot_s: float = _env("ROPEARM_SNAPSHOT_S", 2.0, 0.0, 1e6, integer=False)
    max_body_bytes: int = _env("ROPEARM_MAX_BODY_BYTES", 2 * 10**6, 1, 10**10)


JOB_ID_PARAMETER = {
    "name": "job_id",
    "in": "path",
    "required": True,
    "description": "the job's UUID",
    "schema": {"type": "string"},
}


def negotiated(request: Request, media: dict[str, str]) -> str:
    """The result format named by the first of ``media`` (media type -> format) that the
    ``Accept`` header mentions; JSON otherwise."""
    accept = request.headers.get("accept", "")
    return next((fmt for kind, fmt in media.items() if kind in accept), "json")


def _error(status: int, field_: str, message: str) -> JSONResponse:
    return JSONResponse(
        status_code=status,
        content={
            "detail": [
                {"loc": ["body", *field_.split(".")], "msg": message, "type": "value_error"}
            ],
            "field": field_,
            "message": message,
        },
    )


class BodyLimit:
    """Pure ASGI middleware: 413 for a declared body over ``max_bytes``, and for a streamed
    one as soon as it exceeds it (Starlette's ``BaseHTTPMiddleware`` costs a task per request,
    which showed in the status latency under load)."""

    def __init__(self, app, max_bytes: int) -> None:
        self.app, self.max_bytes = app, max_bytes

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        for name, value in scope["headers"]:
            if name == b"content-length":
                if not value.isdigit() or int(value) > self.max_bytes:
                    return await self._reject(scope, receive, send)
                break
        seen = 0

        async def limited_receive():
            nonlocal seen
            message = await receive()
            seen += len(message.get("body", b""))
            if seen > self.max_bytes:
                raise HTTPException(413, f"request body over {self.max_bytes} bytes")
            return message

        return await self.app(scope, limited_receive, send)

    async def _reject(self, scope, receive, send):
        response = _error(413, "body", f"request body over {self.max_bytes} bytes")
        await response(scope, receive, send)


class BearerAuth:
    """Pure ASGI middleware: every path but ``open_paths`` needs ``Authorization: Bearer
    <token>`` (compared in constant time); 401 with ``WWW-Authenticate`` otherwise."""

    def __init__(self, app, token: str, open_paths: tuple[str, ...]) -> None:
        self.app, self.open_paths = app, open_paths
        self.expected = f"Bearer {token}".encode()

    async def __call__(self, scope, receive, send):
        if scope["type"] == "http" and scope["path"] not in self.open_paths:
            given = next((v for k, v in scope["headers"] if k == b"authorization"), b"")
            if not hmac.compare_digest(given, self.expected):
                response = JSONResponse(
                    status_code=401,
                    content={"detail": "missing or wrong bearer token"},
                    headers={"WWW-Authenticate": "Bearer"},
                )
                return await response(scope, receive, send)
        return await self.app(scope, receive, send)


def _openapi_with_bearer(app: FastAPI) -> dict:
    """The OpenAPI document, declaring the bearer scheme that ``BearerAuth`` enforces."""
    if app.openapi_schema is None:
        schema = get_openapi(
            title=app.title,
            version=app.version,
            description=app.description,
            routes=app.routes,
        )
        schema.setdefault("components", {})["securitySchemes"] = {
            "bearer": {
                "type": "http",
                "scheme": "bearer",
                "description": "required on every route but /healthz when the server has "
                "ROPEARM_API_TOKEN set",
            }
        }
        model_ref, components = openapi_components()
        schema["components"]["schemas"].update(components)
        for spec in ("SimulationSpec", "AnalysisSpec"):
            prop = schema["components"]["schemas"][spec]["properties"]["model"]
            prop["anyOf"] = [model_ref, {"type": "null"}]
        for path, ops in schema["paths"].items():
            if path != "/healthz":
                for op in ops.values():
                    op["security"] = [{"bearer": []}]
        app.openapi_schema = schema
    return app.openapi_schema


def create_app(settings: Settings | None = None) -> FastAPI:
    settings = settings or Settings()
    store = JobStore(settings.data_dir)
    limits = {
        "max_steps": settings.max_steps,
        "max_output_bytes": settings.max_output_bytes,
        "max_wall_s": settings.max_wall_s,
        "snapshot_s": settings.snapshot_s,
        "sweep_workers": settings.sweep_workers,
    }
    executor = Executor(store, settings.workers, limits)
    fmu_lock = threading.Lock()

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        store.recover()
        executor.start()
        # the imports and app objects never become garbage: keep them out of the collector's
        # full passes, which otherwise show as latency spikes under load
        gc.freeze()
        yield
        executor.stop()

    app = FastAPI(
        title="ropearm",
        version=ropearm.__version__,
        lifespan=lifespan,
        description="Simulation, vibration and step-size analyses and FMUs of "
        "rope-driven hyper-redundant space manipulators. SI units.",
    )
    app.state.store, app.state.executor, app.state.settings = store, executor, settings

    app.add_middleware(BodyLimit, max_bytes=settings.max_body_bytes)
    if settings.token is not None:
        app.add_middleware(BearerAuth, token=settings.token, open_paths=("/healthz",))
    app.openapi = lambda: _openapi_with_bearer(app)

    @app.exception_handler(ModelError)
    async def model_error(request: Request, exc: ModelError):
        return _error(422, exc.field or "body", exc.reason)

    @app.exception_handler(ValueError)
    async def value_error(request: Request, exc: ValueError):
        # ropearm's ValueErrors read "field: what is wrong"
        text = str(exc)
        name, _, msg = text.partition(": ")
        if not msg or " " in name:
            name, msg = "body", text
        return _error(422, name, msg)

    def job_view(job: dict, request: Request) -> dict:
        progress = float(job["progress"])
        eta = None
        if job["status"] == "running" and job["started"] and progress > 0:
            elapsed = time.time() - job["started"]
            eta = elapsed / progress - elapsed
        return {
            "id": job["id"],
            "kind": job["kind"],
            "status": job["status"],
            "progress": progress,
            "sim_time_s": job["sim_time"],
            "t_end_s": job["t_end"],
            "eta_s": eta,
            "error": job["error"],
            "created": job["created"],
            "started": job["started"],
            "finished": job["finished"],
            "summary": job["summary"],  # stored JSON-safe
            "url": f"{str(request.base_url).rstrip('/')}/v1/simulations/{job['id']}",
        }

    @app.get("/healthz", tags=["service"])
    def healthz() -> dict:
        return {
            "status": "ok",
            "version": ropearm.__version__,
            "running": executor.running,
            "queued": store.count("queued"),
        }

    def codes(*extra: int) -> dict:
        """Documented error responses (every error body is JSON with a ``detail``)."""
        texts = {
            400: "unreadable request body",
            401: "missing or wrong bearer token",
            404: "no such job or preset",
            409: "the job is not in a state for this",
            413: "request body too large",
            422: "invalid field (named in detail)",
            429: "job queue full (see Retry-After)",
        }
        return {c: {"description": texts[c]} for c in (400, 401, 413, 422, *extra)}

    def submitted(view_model, kind: str) -> dict:
        """The documented answers of a submission route."""
        existing = {"description": f"the existing {kind} of this Idempotency-Key"}
        return {200: {**existing, "model": view_model}, **codes(409, 429)}

    def listing(kind: str, status, offset: int, limit: int, request: Request) -> dict:
        jobs, total = store.list(status, offset, limit, kind=kind)
        items = [VIEWS[kind](j, request) for j in jobs]
        return {"total": total, "offset": offset, "limit": limit, "items": items}

    def cancelled(kind: str, job_id: str, request: Request) -> dict:
        """Cancel a queued or running job of ``kind`` (409 otherwise); its view after."""
        job = _job(job_id, kind)
        if job["status"] not in ("queued", "running"):
            raise HTTPException(409, f"{kind} is {job['status']}, nothing to cancel")
        executor.cancel(job_id)
        return VIEWS[kind](_job(job_id, kind), request)

    @app.post(
        "/v1/simulations",
        status_code=202,
        tags=["simulations"],
        response_model=JobView,
        responses=submitted(JobView, "simulation"),
    )
    def submit(
        spec: SimulationSpec,
        request: Request,
        idempotency_key: str | None = Header(None, max_length=200),
    ) -> JSONResponse:
        normalised = check_simulation(spec, settings.max_steps)
        return enqueue("simulation", normalised, spec.t_end, idempotency_key, request)

    def enqueue(kind: str, spec: dict, size: float, key: str | None, request: Request):
        """Queue a job (202), or answer the job of this Idempotency-Key (200), or 429."""
        if store.count("queued") >= settings.max_queue:
            return JSONResponse(
                status_code=429,
                headers={"Retry-After": "5"},
                content={"detail": "the job queue is full, retry later"},
            )
        job, new = store.create(kind, spec, size, key)
        if job["kind"] != kind:
            raise HTTPException(409, f"Idempotency-Key already names a {job['kind']} job")
        executor.notify()
        view = VIEWS[kind](job, request)
        return JSONResponse(
            status_code=202 if new else 200, content=view, headers={"Location": view["url"]}
        )

    @app.get("/v1/simulations", tags=["simulations"], response_model=JobList, responses=codes())
    def list_simulations(
        request: Request,
        status: Status | None = None,
        offset: int = Query(0, ge=0, le=10**9),
        limit: int = Query(50, ge=1, le=500),
    ):
        return listing("simulation", status, offset, limit, request)

    def _job(job_id: str, kind: str = "simulation", with_spec: bool = False) -> dict:
        try:
            uuid.UUID(job_id)
        except ValueError:
            raise HTTPException(404, f"no such {kind} job") from None
        job = store.get(job_id, with_spec=with_spec)
        if job is None or job["kind"] != kind:
            raise HTTPException(404, f"no such {kind} job")
        return job

    @app.get(
        "/v1/simulations/{job_id}",
        tags=["simulations"],
        response_model=JobView,
        responses=codes(404),
        openapi_extra={"parameters": [JOB_ID_PARAMETER]},
    )
    async def get_simulation(request: Request):
        job_id = request.path_params["job_id"]
        # the polled route: async (one indexed SQLite read, no thread hop) and answered with
        # ready JSON bytes, skipping the response model's validation and encoding
        return Response(json.dumps(job_view(_job(job_id), request)), media_type="application/json")

    @app.delete(
        "/v1/simulations/{job_id}",
        tags=["simulations"],
        response_model=JobView,
        responses=codes(404, 409),
    )
    def cancel(job_id: str, request: Request) -> dict:
        return cancelled("simulation", job_id, request)

    @app.get(
        "/v1/simulations/{job_id}/result",
        tags=["simulations"],
        responses={
            200: {
                "description": "the result as JSON, CSV or NPZ",
                "content": {"application/json": {}, "text/csv": {}, "application/octet-stream": {}},
            },
            **codes(404, 409),
        },
    )
    def result(
        job_id: str,
        request: Request,
        format: Literal["json", "csv", "npz"] | None = None,
        decimation: int = Query(1, ge=1, le=10**6),
    ):
        job = _job(job_id)
        path = store.result_path(job_id)
        if job["status"] not in ("succeeded", "failed") or not path.is_file():
            raise HTTPException(409, f"job is {job['status']}; no result")
        if format is None:
            format = negotiated(request, {"text/csv": "csv", "application/octet-stream": "npz"})
        if format == "npz" and decimation == 1:
            return FileResponse(
                path, media_type="application/octet-stream", filename=f"{job_id}.npz"
            )
        res = ropearm.SimulationResult.load(path)
        sel = slice(None, None, decimation)
        if format == "npz":
            buf = io.BytesIO()
            np.savez_compressed(
                buf,
                times=res.times[sel],
                states=res.states[sel],
                outputs=res.outputs[sel],
                metadata=np.array(json.dumps(res.metadata)),
            )
            return Response(buf.getvalue(), media_type="application/octet-stream")
        if format == "csv":
            import tempfile

            with tempfile.TemporaryDirectory() as tmp:
                sub = ropearm.SimulationResult(
                    res.times[sel], res.states[sel], res.outputs[sel], res.metadata
                )
                text = sub.to_csv(Path(tmp) / "r.csv").read_text()
            return Response(text, media_type="text/csv")
        names = [n for n, _ in res.layouts()[1].blocks]
        return json_safe(
            {
                "times_s": res.times[sel].tolist(),
                "states": {n: res.state(n)[sel].tolist() for n, _ in res.layouts()[0].blocks},
                "outputs": {n: np.asarray(res.output(n))[sel].tolist() for n in names},
                "summary": res.summary(),
                "metadata": res.metadata,
            }
        )

    def sweep_view(job: dict, request: Request) -> dict:
        view = job_view(job, request)
        for key in ("sim_time_s", "t_end_s"):
            view.pop(key)
        view.update(
            tasks_done=int(job["sim_time"]),
            tasks_total=int(job["t_end"]),
            url=view["url"].replace("/v1/simulations/", "/v1/sweeps/"),
        )
        return view

    VIEWS = {"simulation": job_view, "sweep": sweep_view}

    @app.post(
        "/v1/sweeps",
        status_code=202,
        tags=["sweeps"],
        response_model=SweepView,
        responses=submitted(SweepView, "sweep"),
    )
    def submit_sweep(
        body: SweepBody,
        request: Request,
        idempotency_key: str | None = Header(None, max_length=200),
    ) -> JSONResponse:
        """Validated in full before it is queued (422 naming the field); runs on a local Dask
        cluster, or on the scheduler at ROPEARM_DASK_SCHEDULER."""
        spec, n_tasks = check_sweep(body, settings.max_steps, settings.max_sweep_tasks)
        return enqueue("sweep", spec, n_tasks, idempotency_key, request)

    @app.get("/v1/sweeps", tags=["sweeps"], response_model=SweepList, responses=codes())
    def list_sweeps(
        request: Request,
        status: Status | None = None,
        offset: int = Query(0, ge=0, le=10**9),
        limit: int = Query(50, ge=1, le=500),
    ):
        return listing("sweep", status, offset, limit, request)

    @app.get("/v1/sweeps/{job_id}", tags=["sweeps"], response_model=SweepView, responses=codes(404))
    def get_sweep(job_id: str, request: Request) -> dict:
        return sweep_view(_job(job_id, "sweep"), request)

    @app.delete(
        "/v1/sweeps/{job_id}",
        tags=["sweeps"],
        response_model=SweepView,
        responses=codes(404, 409),
    )
    def cancel_sweep(job_id: str, request: Request) -> dict:
        """Stops the sweep and its local Dask workers; the rows done so far stay readable."""
        return cancelled("sweep", job_id, request)

    @app.get(
        "/v1/sweeps/{job_id}/result",
        tags=["sweeps"],
        responses={
            200: {
                "description": "the table: one row per task (parameters, figures, status, "
                "error), as JSON, CSV or Parquet; while the sweep runs, the rows done so far "
                "(JSON)",
                "content": {
                    "application/json": {},
                    "text/csv": {},
                    "application/vnd.apache.parquet": {},
                },
            },
            **codes(404, 409),
        },
    )
    def sweep_result(
        job_id: str, request: Request, format: Literal["json", "csv", "parquet"] | None = None
    ):
        """JSON at any time after the start (pending rows included); CSV and Parquet once
        the sweep has succeeded."""
        from ropearm.sweep import load_spec
        from ropearm.sweep.table import Journal, table_rows

        job = _job(job_id, "sweep", with_spec=True)
        out = sweep_dir(settings.data_dir, job_id)
        if format is None:
            format = negotiated(request, {"text/csv": "csv", "parquet": "parquet"})
        if format == "json" and job["status"] != "queued":
            spec = load_spec(job["spec"], task_limit=settings.max_sweep_tasks)
            rows = table_rows(spec, Journal(out / "journal.jsonl").read())
            done = sum(r["status"] != "pending" for r in rows)
            return json_safe({"rows": rows, "complete": done == len(rows)})
        table = out / ("table.parquet" if format == "parquet" else "table.csv")
        if job["status"] == "succeeded" and table.is_file():
            media = "text/csv" if format == "csv" else "application/vnd.apache.parquet"
            return FileResponse(table, media_type=media, filename=f"{job_id}.{format}")
        raise HTTPException(409, f"sweep is {job['status']}; no table yet")

    @app.post("/v1/modal", tags=["analyses"], responses=codes())
    def modal(spec: AnalysisSpec) -> dict:
        from ropearm.modal import modal_analysis

        model = build_model(spec.model_dump())  # validates the model (422 naming the field)
        res = modal_analysis(
            model,
            kc_scale=spec.kc_scale,
            kd_scale=spec.kd_scale,
            exact=spec.exact,
            variant=spec.variant,
        )
        return json_safe(res.summary())

    @app.post("/v1/stability", tags=["analyses"], responses=codes())
    def stability(spec: AnalysisSpec) -> dict:
        from ropearm.stability import stability_analysis

        model = build_model(spec.model_dump())  # validates the model (422 naming the field)
        res = stability_analysis(model, spec.method, measure=spec.measure, variant=spec.variant)
        return json_safe(res.summary())

    @app.get(
        "/v1/fmus",
        tags=["fmus"],
        responses={
            200: {"description": "the FMU (zip)", "content": {"application/octet-stream": {}}},
            **codes(),
        },
    )
    def fmu(
        preset_name: str = Query("paper", alias="preset"),
        variant: Literal["elastic", "rigid-connecting", "rigid"] = "elastic",
        fmi: Literal["2", "3"] = "2",
    ):
        from ropearm.fmu import build_fmu

        desc = description_of(AnalysisSpec(preset=preset_name))
        out = settings.data_dir / "fmus" / f"{desc.name}-{variant}-fmi{fmi}.fmu"
        out.parent.mkdir(parents=True, exist_ok=True)
        with fmu_lock:
            model = ropearm.Model(
                desc, variant=variant, capstan=True if variant == "elastic" else None
            )
            build_fmu(model, out, fmi=int(fmi))
        return FileResponse(out, media_type="application/octet-stream", filename=out.name)

    preset_list = {
        "presets": [
            {"name": n, "description": d.description, "links": d.n_links, "ropes": d.n_ropes}
            for n, d in ((n, preset(n)) for n in sorted(PRESETS))
        ]
    }

    @app.get("/v1/presets", tags=["presets"], responses=codes())
    def presets() -> dict:
        return preset_list

    @app.get("/v1/presets/{name}", tags=["presets"], responses=codes(404))
    def preset_detail(name: str) -> dict:
        if name not in PRESETS:
            raise HTTPException(404, f"unknown preset; known: {sorted(PRESETS)}")
        return preset(name).to_dict()

    app.state.statuses = STATUSES
    return app
