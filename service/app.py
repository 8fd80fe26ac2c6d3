"""The ropearm HTTP API (FastAPI), versioned under /v1: the app from its parts.

Routers (``api/routes/``, one file per resource) call the job core (``ropearm.jobs``) to
check jobs and the executor to run them in job processes; settings come from the
environment (``settings.py``, every variable ``ROPEARM_*``).
"""

from __future__ import annotations

import gc
import sys
from contextlib import asynccontextmanager
from dataclasses import asdict

from fastapi import FastAPI

import ropearm
from ropearm.jobs import registry

from .api.context import ServiceContext, status_answer
from .api.routes import routers
from .errors import install_handlers
from .executor import Executor
from .middleware import AcceptCheck, BearerAuth, BodyLimit, HostCheck, StatusFastPath
from .openapi import openapi_document
from .settings import Settings, load_settings
from .store import STATUSES, JobStore

SWITCH_INTERVAL_S = 1e-3


def executor_limits(settings: Settings) -> dict:
    """What the executor and its job processes need of the settings (picklable)."""
    return {
        "job": asdict(settings.job_limits()),
        "max_wall_s": settings.max_wall_s,
        "max_job_memory_bytes": settings.max_job_memory_bytes,
        "max_age_s": settings.max_age_s,
        "sweep_workers": settings.sweep_workers,
        "dask_scheduler": settings.dask_scheduler,
    }


def clean_leftovers(store: JobStore) -> None:
    """At start: partial results and unfinished writes of the jobs that are gone, and the
    build folders of compilers that were killed midway (model libraries, FMUs)."""
    from ropearm.codegen.cache import cache_dir
    from ropearm.codegen.scratch import clean_abandoned

    store.clean_leftovers()
    clean_abandoned(cache_dir())
    clean_abandoned(cache_dir() / "fmu")


def create_app(settings: Settings | None = None) -> FastAPI:
    """The app on ``settings`` (default: from the environment, see ``settings.py``)."""
    settings = settings or load_settings()
    registry.load_plugins()  # the job kinds of one's own (ROPEARM_JOB_KINDS)
    store = JobStore(settings.data_dir)
    executor = Executor(store, settings.workers, executor_limits(settings))

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        store.recover()
        clean_leftovers(store)
        executor.start()
        # the imports and app objects never become garbage: keep them out of the collector's
        # full passes, which otherwise show as latency spikes under load
        gc.freeze()
        # threads that stream large results hand the interpreter back to the event loop
        # every millisecond (default 5 ms), so status polls are not queued behind them
        sys.setswitchinterval(SWITCH_INTERVAL_S)
        yield
        executor.stop()

    app = FastAPI(
        title="ropearm",
        version=ropearm.__version__,
        lifespan=lifespan,
        description="Simulation, vibration and step-size analyses, planned manoeuvres and "
        "FMUs of rope-driven hyper-redundant space manipulators. SI units.",
    )
    app.state.ctx = ServiceContext(settings, store, executor)
    app.state.store, app.state.executor, app.state.settings = store, executor, settings
    app.state.statuses = STATUSES
    ctx = app.state.ctx
    app.add_middleware(
        StatusFastPath, answer=lambda kind, job_id, base: status_answer(ctx, kind, job_id, base)
    )
    app.add_middleware(AcceptCheck)
    app.add_middleware(BodyLimit, max_bytes=settings.max_body_bytes)
    if settings.api_token is not None:
        app.add_middleware(BearerAuth, token=settings.api_token, open_paths=("/healthz",))
    app.add_middleware(HostCheck, allowed=settings.host_names())  # outermost: first
    app.openapi = lambda: openapi_document(app)
    install_handlers(app)
    for router in routers():
        app.include_router(router)
    return app
