"""The service's configuration, from the environment (pydantic-settings).

Every variable is ``ROPEARM_<FIELD>`` (``ROPEARM_DATA_DIR``, ``ROPEARM_API_TOKEN``,
``ROPEARM_WORKERS``, ...); an empty value means the default. A value out of its range stops
the server before it starts, with a message naming the variable and the range
(:func:`settings_error`), and ``ropearm serve`` exits with status 2.
"""

from __future__ import annotations

import os
from pathlib import Path

from pydantic import Field, ValidationError
from pydantic_settings import BaseSettings, SettingsConfigDict

from ropearm.jobs import JobLimits

ENV_PREFIX = "ROPEARM_"


class Settings(BaseSettings):
    """Limits and places of the service. Sizes in bytes, times in seconds."""

    model_config = SettingsConfigDict(
        env_prefix=ENV_PREFIX, env_ignore_empty=True, extra="ignore", allow_inf_nan=False
    )

    data_dir: Path = Field(Path("ropearm-data"), description="jobs database and results")
    api_token: str | None = Field(
        None, description="bearer token required on every route but /healthz when set"
    )
    workers: int = Field(
        default_factory=lambda: os.cpu_count() or 1, ge=1, le=1024, description="job processes"
    )
    max_queue: int = Field(64, ge=1, le=10**6, description="queued jobs before 429")
    max_steps: int = Field(10**7, ge=1, le=10**12, description="steps per simulation")
    max_output_bytes: int = Field(2 * 10**8, ge=1, le=10**13, description="per result")
    max_wall_s: float = Field(3600.0, ge=0.001, le=1e9, description="wall time per job")
    max_body_bytes: int = Field(2 * 10**6, ge=1, le=10**10, description="request bodies")
    max_json_result_bytes: int = Field(
        5 * 10**8, ge=1, le=10**13, description="a result as JSON (larger: NPZ or decimation)"
    )
    snapshot_s: float = Field(2.0, ge=0.0, le=1e6, description="partial results every (s)")
    max_sweep_tasks: int = Field(10_000, ge=1, le=10**6, description="tasks per sweep")
    max_links: int = Field(128, ge=1, le=10**6, description="links of a job's model")
    max_ropes: int = Field(64, ge=0, le=10**6, description="driving ropes of a job's model")
    max_rope_divisions: int = Field(
        4096, ge=0, le=10**8, description="straight divisions of all driving ropes of a model"
    )
    max_job_memory_bytes: int = Field(
        8 * 2**30,
        ge=2**27,
        le=2**50,
        description="address space of a job process and its compiler (setrlimit RLIMIT_AS)",
    )
    sweep_workers: int | None = Field(
        None, ge=1, le=512, description="local Dask worker processes of a sweep (CPU count)"
    )
    dask_scheduler: str | None = Field(
        None, description="run sweeps on this Dask scheduler (tcp://host:port) instead"
    )
    max_age_s: float | None = Field(
        None, gt=0.0, le=1e12, description="delete finished jobs (and their files) this old"
    )
    allowed_hosts: str = Field(
        "",
        description="host names the API answers to besides the loopback names (comma "
        "separated; `ropearm serve --host` adds its address)",
    )

    def host_names(self) -> tuple[str, ...]:
        return tuple(h.strip() for h in self.allowed_hosts.split(",") if h.strip())

    def job_limits(self) -> JobLimits:
        """The job core's limits of one job."""
        return JobLimits(
            max_steps=self.max_steps,
            max_output_bytes=self.max_output_bytes,
            max_sweep_tasks=self.max_sweep_tasks,
            snapshot_s=self.snapshot_s,
            max_links=self.max_links,
            max_ropes=self.max_ropes,
            max_rope_divisions=self.max_rope_divisions,
        )


def settings_error(exc: ValidationError) -> str:
    """``ROPEARM_X: must be an integer in [lo, hi], got 'v'`` for the first bad variable."""
    err = exc.errors()[0]
    name = str(err["loc"][0]) if err.get("loc") else "?"
    info = Settings.model_fields.get(name)
    kind = "an integer" if info is not None and info.annotation in (int, int | None) else "a number"
    lo = hi = None
    for meta in info.metadata if info is not None else ():
        lo = getattr(meta, "ge", lo)
        hi = getattr(meta, "le", hi)
    rng = f" in [{lo:g}, {hi:g}]" if lo is not None and hi is not None else ""
    return f"{ENV_PREFIX}{name.upper()}: must be {kind}{rng}, got {err.get('input')!r}"


def load_settings() -> Settings:
    """The settings from the environment; ValueError naming the variable if one is bad."""
    try:
        return Settings()
    except ValidationError as exc:
        raise ValueError(settings_error(exc)) from None
