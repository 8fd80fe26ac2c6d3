"""The values every job kind shares: limits, the checked job, what a run gave, and what a
run is handed (progress, snapshots, limits, output path, front-end options)."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

#: ``progress(stage, fraction, done)``: stage ``build``, ``simulate``, ``tasks``, ``fmu``;
#: fraction of that stage in [0, 1]; done: simulated time (s) or tasks done, else None
ProgressFn = Callable[[str, float, float | None], None]


@dataclass(frozen=True)
class JobLimits:
    """What one job may use; checked before a job is accepted (and again when it runs).
    The model-size limits (None: none) are checked before any code is generated: the
    generated code, its compile time and the compiler's memory grow with them."""

    max_steps: int = 10**7  # steps of one simulation
    max_output_bytes: int = 2 * 10**8  # samples x (states + outputs) x 8 bytes
    max_sweep_tasks: int = 100_000
    snapshot_s: float = 2.0  # how often a running simulation reports its samples so far (s)
    max_links: int | None = None  # links of the chain
    max_ropes: int | None = None  # driving ropes
    max_rope_divisions: int | None = None  # straight divisions of all driving ropes
    max_plan_points: int = 20_000  # collocation points x group coordinates of one plan


@dataclass(frozen=True)
class CheckedJob:
    """A job that passed :func:`ropearm.jobs.check`: its normalised dict (defaults filled
    in) and its size (simulated time in s of a simulation, tasks of a sweep, else 0)."""

    spec: dict[str, Any]
    size: float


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


@dataclass(frozen=True)
class RunContext:
    """What a kind's run is handed: ``progress`` (:data:`ProgressFn`), ``snapshot`` (the
    partial result of a running simulation, every ``limits.snapshot_s`` seconds), the
    ``limits``, ``out`` (where a kind whose run writes its own result puts it: an FMU's
    file, a sweep's folder) and the front end's ``options`` (a sweep's scheduler, workers,
    resume, cancel, ...; a kind ignores what it does not know)."""

    progress: ProgressFn | None = None
    snapshot: Callable[[Any], None] | None = None
    limits: JobLimits = field(default_factory=JobLimits)
    out: Path | None = None
    options: Mapping[str, Any] = field(default_factory=dict)

    def stage_progress(self, prefix: str) -> Callable[[str, float], None] | None:
        """A ``(stage, fraction)`` callback reporting as ``prefix: stage`` (None without
        progress)."""
        progress = self.progress
        if progress is None:
            return None

        def report(stage: str, fraction: float) -> None:
            progress(f"{prefix}: {stage}", fraction, None)

        return report
