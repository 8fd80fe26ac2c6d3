"""Run a sweep: serially, on a local Dask cluster (the default) or on an existing one.

:func:`run_sweep` validates the spec, builds the compiled model once in this process (into
the shared cache directory, which the workers are told about, so that no worker generates
code), then sends batches of tasks to the executor and appends every finished row to the
journal as it arrives. Failed tasks are retried; a worker that dies has its tasks
rescheduled by Dask; in the end every task of the sweep is a row of the table, with its
status. An interrupted sweep continues with ``resume=True``: only the tasks the journal does
not hold run again.

Executors: ``scheduler=None`` starts a :class:`distributed.LocalCluster` of ``workers``
processes (one thread each) on 127.0.0.1, no dashboard, and closes it afterwards;
``scheduler="tcp://host:port"`` submits to that scheduler's workers (they need the same
ropearm version; their tasks load the compiled library from this machine's cache directory
when they see it, for example on a shared file system, else build it once per process);
``scheduler="serial"`` runs the tasks in this process (debugging, and the reference of the
tests); ``client=`` reuses a :class:`distributed.Client` the caller owns.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import logging
import math
import os
import time
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .. import __version__
from ..fileio import atomic_write
from ..jobs import registry
from ..sim.result import json_safe
from . import table as tb
from .spec import STATUSES, SweepSpec, Task, load_spec
from .tasks import encode_base, model_options, run_batch, worker_info

ProgressFn = Callable[[int, int], None]  # (tasks done, tasks in the sweep)
CancelFn = Callable[[], bool]

#: largest automatic batch of tasks per Dask task (amortises the scheduling overhead)
MAX_AUTO_BATCH = 16
#: batches per worker the automatic batch size aims at (load balance)
BATCHES_PER_WORKER = 8
#: how long to wait for a worker to join an external scheduler (s)
WAIT_FOR_WORKERS_S = 60.0
#: a worker that dies while running a task makes Dask reschedule it; after this many deaths
#: with the same task, Dask gives up on it (``KilledWorker``), and the row records that
ALLOWED_FAILURES = 3
POLL_S = 0.02
#: Dask settings of the local cluster: the workers' statistical profiler (a stack sample
#: every 10 ms) took a fifth of their CPU on modal tasks, and the event-loop ticks and system
#: monitor wake every process tens of times a second; independent tasks need no work
#: stealing (the scheduler queues them). Worth setting on a dedicated cluster too.
LOCAL_CLUSTER_CONFIG = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "500ms",
    "distributed.admin.system-monitor.interval": "2s",
    "distributed.scheduler.work-stealing": False,
}

log = logging.getLogger("ropearm.sweep")


@dataclass
class SweepResult:
    """What :func:`run_sweep` did and where the results are.

    ``counts``: rows by status over the whole sweep (``pending``: not run yet);
    ``executed``: tasks this call ran (rows it appended to the journal); ``resumed``: rows
    the journal held already; ``complete``: every task has a row; ``cancelled``: stopped by
    the ``cancel`` callback; ``workers``: per worker process, models loaded and libraries
    compiled (best effort).
    """

    out_dir: Path
    csv: Path
    parquet: Path | None
    journal: Path
    total: int
    counts: dict[str, int]
    executed: int
    resumed: int
    complete: bool
    cancelled: bool
    wall_s: float
    executor: str
    workers: dict[str, dict] = field(default_factory=dict)

    @property
    def tables(self) -> list[Path]:
        return [p for p in (self.csv, self.parquet) if p is not None]

    def rows(self) -> list[dict]:
        """The table's rows, typed."""
        return tb.read_table(self.parquet or self.csv)

    def to_dict(self) -> dict:
        return {
            "out_dir": str(self.out_dir),
            "csv": str(self.csv),
            "parquet": str(self.parquet) if self.parquet else None,
            "journal": str(self.journal),
            "total": self.total,
            "counts": self.counts,
            "executed": self.executed,
            "resumed": self.resumed,
            "complete": self.complete,
            "cancelled": self.cancelled,
            "wall_s": self.wall_s,
            "executor": self.executor,
            "workers": self.workers,
        }


_PREPARED: dict[tuple, Any] = {}


def prepare(spec: SweepSpec) -> Any:
    """Build (or find in the cache) the compiled model of the sweep's topology, and the
    vibration analysis functions, in this process; the base :class:`~ropearm.Model`.

    Remembered per process (by the model, its options and the cache directory), so a
    long-lived caller pays for it once."""
    from ..codegen.cache import cache_dir
    from ..compiled import Model
    from ..modal import analysis_functions
    from ..model.description import ModelDescription

    opts = model_options(spec.kind, spec.job)
    analyses = registry.get(spec.kind).sweep.uses_analyses(spec.job)
    key = (
        json.dumps(spec.model, sort_keys=True),
        spec.capstan,
        json.dumps(opts, sort_keys=True),
        analyses,
        str(cache_dir()),
    )
    model = _PREPARED.get(key)
    if model is not None and model.built.path.is_file():
        return model
    model = Model(ModelDescription.from_dict(spec.model), capstan=spec.capstan, **opts)
    if analyses:  # serialised beside the library: the workers load them
        analysis_functions(model if model.variant == "elastic" else model.with_variant("elastic"))
    if len(_PREPARED) >= 8:
        _PREPARED.clear()
    _PREPARED[key] = model
    return model


def _auto_batch(n_tasks: int, n_workers: int) -> int:
    return max(1, min(MAX_AUTO_BATCH, math.ceil(n_tasks / (n_workers * BATCHES_PER_WORKER))))


@contextlib.contextmanager
def _locked(out: Path):
    out.mkdir(parents=True, exist_ok=True)
    with open(out / ".lock", "w") as fh:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise ValueError(f"out: another sweep is running in {out}") from None
        yield


class _Engine:
    """Retries, journal and progress, common to every executor."""

    def __init__(self, spec, journal, done, progress, cancel, retries) -> None:
        self.spec = spec
        self.journal = journal
        self.done = done
        self.progress = progress
        self.cancel = cancel
        self.retries = retries
        self.executed = 0
        self.cancelled = False

    def should_stop(self) -> bool:
        if self.cancel is not None and self.cancel():
            self.cancelled = True
        return self.cancelled

    def rows_done(self, rows: Sequence[dict]) -> list[tuple]:
        """Record the final rows; the tasks to run again (failed with attempts left)."""
        again, final = [], []
        for row in rows:
            if row["status"] == "failed" and row["attempts"] < 1 + self.retries:
                log.info("task %s failed (attempt %d), retrying: %s", row["task_id"],
                         row["attempts"], row["error"])  # fmt: skip
                again.append((row["index"], row["task_id"], row["params"], row["attempts"] + 1))
            else:
                final.append(row)
        self._record(final)
        return again

    def batch_failed(self, batch: Sequence[tuple], exc: BaseException) -> list[tuple]:
        """A whole batch raised (a worker died, the task was lost): retry or record."""
        killed = type(exc).__name__ == "KilledWorker"
        if killed and len(batch) > 1:
            # one task of the batch may crash its worker: run each on its own
            return [tuple(t) for t in batch]
        text = f"{type(exc).__name__}: {exc}"
        if killed:  # Dask rescheduled it after each worker death, then gave up
            text += (
                " (the workers running this task died too often, see "
                "distributed.scheduler.allowed-failures: a crash in the task, or lost workers)"
            )
        again, final = [], []
        for index, tid, params, attempt in batch:
            # retried after KilledWorker too: a task merely queued on a dying worker counts
            # as suspect as well, and the innocent one succeeds on its next attempt
            if attempt < 1 + self.retries:
                log.info("task %s lost (attempt %d), retrying: %s", tid, attempt, text)
                again.append((index, tid, params, attempt + 1))
            else:
                final.append(_failed_row(self.spec, index, tid, params, attempt, text))
        self._record(final)
        return again

    def _record(self, rows: Sequence[dict]) -> None:
        if not rows:
            return
        self.journal.append(rows)
        for r in rows:
            self.done[r["task_id"]] = r
        self.executed += len(rows)
        if self.progress is not None:
            self.progress(len(self.done), self.spec.n_tasks)


def _failed_row(spec, index, tid, params, attempt, error) -> dict:
    return {
        "task_id": tid,
        "index": index,
        "params": params,
        "figures": {f: None for f in spec.figures},
        "status": "failed",
        "error": error,
        "attempts": attempt,
        "wall_s": None,
        "worker": "",
    }


def _batches(tasks: Sequence[Task], size: int | None, n_workers: int = 1) -> list[list[tuple]]:
    """Batches of ``size`` tasks; without a size, guided: each batch an eighth of the tasks
    left per worker (at most :data:`MAX_AUTO_BATCH`), so the batches shrink towards the end
    and the workers finish together."""
    items = [(t.index, t.task_id, t.params, 1) for t in tasks]
    out, k = [], 0
    while k < len(items):
        n = size or _auto_batch(len(items) - k, n_workers)
        out.append(items[k : k + n])
        k += n
    return out


def _run_serial(engine: _Engine, blob: bytes, batches: list[list[tuple]]) -> None:
    queue = deque(batches)
    while queue and not engine.should_stop():
        batch = queue.popleft()
        again = engine.rows_done(run_batch(blob, batch))
        queue.extend([t] for t in again)


def _run_dask(engine: _Engine, client, blob: bytes, batches: list[list[tuple]]) -> None:
    from distributed import as_completed

    live: dict[str, tuple[Any, list[tuple]]] = {}

    def submit(batch: list[tuple]):
        fut = client.submit(run_batch, blob, batch, pure=False)
        live[fut.key] = (fut, batch)
        return fut

    ac = as_completed([submit(b) for b in batches], loop=client.loop)
    no_workers_since: float | None = None
    next_check = time.monotonic() + 1.0
    try:
        while live:
            if engine.should_stop():
                return
            if not ac.has_ready():
                now = time.monotonic()
                if now >= next_check:  # every worker gone and none coming back: stop
                    next_check = now + 1.0
                    if client.nthreads():
                        no_workers_since = None
                    elif no_workers_since is None:
                        no_workers_since = now
                    elif now - no_workers_since > WAIT_FOR_WORKERS_S:
                        raise RuntimeError(
                            f"no Dask workers for {WAIT_FOR_WORKERS_S:g} s; the finished "
                            "rows are in the journal: resume the sweep when workers are back"
                        )
                time.sleep(POLL_S)
                continue
            for fut in ac.next_batch(block=False):
                if fut.status in ("pending", "lost"):
                    # its result was on a worker that died before we fetched it: Dask
                    # computes it again; wait for it once more
                    ac.add(fut)
                    continue
                _, batch = live.pop(fut.key)
                if fut.status == "finished":
                    again = engine.rows_done(fut.result())
                else:
                    try:
                        exc = fut.exception()
                    except BaseException as e:  # a cancelled future raises here
                        exc = e
                    again = engine.batch_failed(batch, exc)
                fut.release()
                for t in again:
                    ac.add(submit([t]))
    finally:
        if live:
            client.cancel([f for f, _ in live.values()])


@contextlib.contextmanager
def _dask_client(scheduler: str | None, workers: int, env: dict[str, str]):
    import dask
    from distributed import Client, LocalCluster

    config = {
        "distributed.scheduler.allowed-failures": ALLOWED_FAILURES,
        "distributed.worker.daemon": True,
        "logging.distributed": "error",
        # no dashboard and no HTTP routes (their servers listen on random loopback ports)
        "distributed.scheduler.http.routes": [],
        "distributed.worker.http.routes": [],
    }
    if scheduler is None:  # our own cluster: less housekeeping, more CPU for the tasks
        config.update(LOCAL_CLUSTER_CONFIG)
    with dask.config.set(config):
        if scheduler is None:
            import multiprocessing

            if multiprocessing.current_process().daemon:
                raise RuntimeError(
                    "workers: a local cluster cannot start inside a daemonic process "
                    "(multiprocessing gives them no children); run the sweep in a non-daemonic "
                    "process, or give scheduler='tcp://...', client= or scheduler='serial'"
                )
            cluster = LocalCluster(
                n_workers=workers,
                threads_per_worker=1,
                processes=True,
                host="127.0.0.1",
                scheduler_port=0,
                dashboard_address=None,
                worker_dashboard_address=None,
                scheduler_kwargs={"dashboard": False, "dashboard_address": "127.0.0.1:0"},
                protocol="tcp",
                silence_logs=logging.ERROR,
                env=env,
            )
            try:
                client = Client(cluster, set_as_default=False)
                try:
                    yield client, f"local cluster, {workers} worker processes"
                finally:
                    client.close()
            finally:
                cluster.close()
        else:
            try:
                client = Client(scheduler, set_as_default=False, timeout="30s")
            except (OSError, TimeoutError) as exc:
                raise ValueError(f"scheduler: cannot connect to {scheduler}: {exc}") from None
            try:
                try:
                    client.wait_for_workers(1, timeout=WAIT_FOR_WORKERS_S)
                except TimeoutError:
                    raise ValueError(
                        f"scheduler: no worker joined {scheduler} within {WAIT_FOR_WORKERS_S:g} s"
                    ) from None
                yield client, f"scheduler {scheduler}"
            finally:
                client.close()


def _dask_sweep(engine: _Engine, client, blob: bytes, todo, size: int | None) -> dict:
    _check_workers(client)
    slots = max(1, sum(client.nthreads().values()))
    _run_dask(engine, client, blob, _batches(todo, size, slots))
    return _worker_stats(client)


def _check_workers(client) -> None:
    infos = client.run(worker_info)
    for address, info in infos.items():
        if info["ropearm"] != __version__:
            raise ValueError(
                f"scheduler: worker {address} runs ropearm {info['ropearm']}, this client "
                f"{__version__}; install the same version on the workers"
            )


def _worker_stats(client) -> dict[str, dict]:
    try:
        return client.run(worker_info)
    except Exception as exc:  # best effort: the cluster may be going away
        log.debug("worker stats unavailable: %s", exc)
        return {}


def sweep_status(out_dir: str | Path) -> dict:
    """Progress of the sweep in ``out_dir`` from its files (any process may ask, also while
    it runs): ``total``, ``done``, ``counts`` by status, ``complete``."""
    out = Path(out_dir)
    meta = json.loads((out / tb.SPEC).read_text())
    ids = set(meta["task_ids"])
    rows = {k: v for k, v in tb.Journal(out / tb.JOURNAL).read().items() if k in ids}
    counts = dict.fromkeys(STATUSES, 0)
    for r in rows.values():
        counts[r["status"]] = counts.get(r["status"], 0) + 1
    counts["pending"] = len(ids) - len(rows)
    return {
        "name": meta["spec"]["name"],
        "digest": meta["digest"],
        "total": len(ids),
        "done": len(rows),
        "counts": counts,
        "complete": counts["pending"] == 0,
    }


def run_sweep(
    spec: SweepSpec | Mapping[str, Any] | str,
    out_dir: str | Path,
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    client: Any = None,
    resume: bool = False,
    overwrite: bool = False,
    retry_failed: bool = False,
    progress: ProgressFn | None = None,
    cancel: CancelFn | None = None,
    max_tasks: int | None = None,
    batch_size: int | None = None,
    retries: int | None = None,
) -> SweepResult:
    """Run the sweep ``spec`` (validated first if it is a dict or JSON text) into ``out_dir``.

    ``scheduler``: None (a local Dask cluster of ``workers`` processes, default the CPU
    count), ``"serial"`` (this process) or a Dask scheduler address (``tcp://host:port``);
    ``client``: an existing ``distributed.Client`` instead. ``resume``: continue the sweep
    ``out_dir`` holds (the same spec, checked by digest), running only the tasks its journal
    lacks (with ``retry_failed`` also those that failed); without it, an ``out_dir`` holding
    results is refused unless ``overwrite``. ``progress(done, total)`` is called as rows
    arrive (counting rows done before a resume); ``cancel()`` is polled and stops the sweep
    when it returns True (finished rows stay; the rest are ``pending``). ``max_tasks``: run
    at most this many tasks, then stop. ``batch_size`` (tasks per Dask task; default
    automatic, at most 16) and ``retries`` (default the spec's) override the spec.

    Writes ``spec.json``, ``journal.jsonl``, ``table.csv``, ``table.parquet`` (if pyarrow is
    importable) and ``summary.json`` in ``out_dir``; returns a :class:`SweepResult`.
    """
    t0 = time.perf_counter()
    if not isinstance(spec, SweepSpec):
        spec = load_spec(spec)
    if client is not None and scheduler is not None:
        raise ValueError("scheduler: give either scheduler or client, not both")
    if workers is not None:
        if scheduler is not None or client is not None:
            raise ValueError("workers: only for the local cluster (no scheduler, no client)")
        if isinstance(workers, bool) or not isinstance(workers, int) or not 1 <= workers <= 512:
            raise ValueError(f"workers: must be an integer in [1, 512], got {workers!r}")
    if max_tasks is not None and (isinstance(max_tasks, bool) or max_tasks < 0):
        raise ValueError(f"max_tasks: must be >= 0, got {max_tasks!r}")
    if batch_size is not None and not 1 <= batch_size <= 10_000:
        raise ValueError(f"batch_size: must be in [1, 10000], got {batch_size!r}")
    if retries is not None and not 0 <= retries <= 10:
        raise ValueError(f"retries: must be in [0, 10], got {retries!r}")
    retries = spec.retries if retries is None else retries
    out = Path(out_dir)
    with _locked(out):
        journal = tb.Journal(out / tb.JOURNAL)
        _check_out_dir(out, spec, journal, resume, overwrite)
        _write_spec(out, spec)
        ids = {t.task_id for t in spec.tasks}
        done = {k: v for k, v in journal.read().items() if k in ids}
        if retry_failed:
            done = {k: v for k, v in done.items() if v["status"] != "failed"}
        resumed = len(done)
        todo = [t for t in spec.tasks if t.task_id not in done]
        if max_tasks is not None:
            todo = todo[:max_tasks]
        if progress is not None:
            progress(len(done), spec.n_tasks)
        engine = _Engine(spec, journal, done, progress, cancel, retries)
        executor = "serial" if scheduler == "serial" else "dask"
        stats: dict[str, dict] = {}
        journal.open()
        try:
            if todo and not engine.should_stop():
                from ..codegen.cache import cache_dir

                prepare(spec)
                cache = str(cache_dir().resolve())
                blob = encode_base(spec, cache)
                size = batch_size or spec.batch_size
                if scheduler == "serial":
                    _run_serial(engine, blob, _batches(todo, size))
                    executor = "serial"
                elif client is not None:
                    executor = "dask client"
                    stats = _dask_sweep(engine, client, blob, todo, size)
                else:
                    n = workers or os.cpu_count() or 1
                    if scheduler is None:  # no more processes than batches
                        n = min(n, len(_batches(todo, size, n)))
                    env = {"ROPEARM_CACHE_DIR": cache}
                    with _dask_client(scheduler, n, env) as (dc, executor):
                        stats = _dask_sweep(engine, dc, blob, todo, size)
        finally:
            journal.close()
            rows = tb.table_rows(spec, done)
            result = _write_tables(out, spec, rows, engine, resumed, t0, executor, stats)
    return result


def _check_out_dir(out: Path, spec: SweepSpec, journal, resume: bool, overwrite: bool) -> None:
    meta_path = out / tb.SPEC
    if overwrite:
        for name in (tb.JOURNAL, tb.TABLE_CSV, tb.TABLE_PARQUET, tb.SUMMARY, tb.SPEC):
            (out / name).unlink(missing_ok=True)
        return
    n = journal.lines()
    if meta_path.is_file():
        try:
            old = json.loads(meta_path.read_text())["digest"]
        except (OSError, ValueError, KeyError):
            old = None
        if old != spec.digest and (resume or n):
            raise ValueError(
                f"resume: {out} holds another sweep (digest {old}, this spec {spec.digest}); "
                "choose another output directory or overwrite"
            )
    if n and not resume:
        raise ValueError(
            f"out: {out} already holds a sweep with {n} finished tasks; resume it "
            "(--resume) or start again (--overwrite)"
        )


def _write_spec(out: Path, spec: SweepSpec) -> None:
    meta = {
        "format": "ropearm.sweep.output/1",
        "ropearm_version": __version__,
        "digest": spec.digest,
        "n_tasks": spec.n_tasks,
        "duplicates_dropped": spec.duplicates,
        "columns": spec.columns,
        "column_types": spec.column_types(),
        "spec": spec.to_dict(),
        "task_ids": [t.task_id for t in spec.tasks],
    }
    text = json.dumps(meta, separators=(",", ":"))  # the C encoder: fast for big models
    atomic_write(out / tb.SPEC, lambda tmp: Path(tmp).write_text(text))


def _write_tables(out, spec, rows, engine, resumed, t0, executor, stats) -> SweepResult:
    columns, types = spec.columns, spec.column_types()
    csv = tb.write_csv(out / tb.TABLE_CSV, columns, rows)
    parquet = None
    if tb.have_pyarrow():
        parquet = tb.write_parquet(out / tb.TABLE_PARQUET, columns, types, rows)
    counts = dict.fromkeys(STATUSES, 0)
    for r in rows:
        counts[r["status"]] += 1
    result = SweepResult(
        out_dir=out,
        csv=csv,
        parquet=parquet,
        journal=out / tb.JOURNAL,
        total=spec.n_tasks,
        counts=counts,
        executed=engine.executed,
        resumed=resumed,
        complete=counts["pending"] == 0,
        cancelled=engine.cancelled,
        wall_s=time.perf_counter() - t0,
        executor=executor,
        workers=stats,
    )
    text = json.dumps(json_safe(result.to_dict()), indent=1)
    atomic_write(out / tb.SUMMARY, lambda tmp: Path(tmp).write_text(text))
    return result
