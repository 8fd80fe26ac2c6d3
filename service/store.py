"""Job store: SQLite (WAL) for jobs and their metadata, result files beside it.

Every write is a short transaction, so the API process and the job processes can share the
database. Result files are written to a temporary name and renamed into place, so a result
that exists is complete. After a restart, simulations (and plans) that were ``running`` are
marked ``failed`` with the reason ``interrupted by restart``, sweeps that were running are queued
again (they resume from their journal), and ``queued`` jobs stay queued (they run again);
finished jobs and their results are untouched.
"""

from __future__ import annotations

import json
import shutil
import sqlite3
import threading
import time
import uuid
from pathlib import Path
from typing import Any

from ropearm.jobs import registry
from ropearm.sim.result import json_safe

STATUSES = ("queued", "running", "succeeded", "failed", "cancelled")
SCHEMA = """
CREATE TABLE IF NOT EXISTS jobs (
    id TEXT PRIMARY KEY,
    kind TEXT NOT NULL,
    status TEXT NOT NULL,
    spec TEXT NOT NULL,
    idempotency_key TEXT UNIQUE,
    created REAL NOT NULL,
    started REAL,
    finished REAL,
    progress REAL NOT NULL DEFAULT 0,
    sim_time REAL NOT NULL DEFAULT 0,
    t_end REAL NOT NULL DEFAULT 0,
    error TEXT,
    summary TEXT,
    label TEXT NOT NULL DEFAULT '',
    detail TEXT
);
CREATE INDEX IF NOT EXISTS jobs_status ON jobs(status, created);
"""
#: columns added after the first release, for databases made before them
MIGRATIONS = {
    "label": "ALTER TABLE jobs ADD COLUMN label TEXT NOT NULL DEFAULT ''",
    "detail": "ALTER TABLE jobs ADD COLUMN detail TEXT",
}
# every column but the spec: what status views and lists read
VIEW_COLUMNS = (
    "id, kind, status, idempotency_key, created, started, finished, progress, sim_time, "
    "t_end, error, summary, label, detail"
)


class JobStore:
    def __init__(self, data_dir: Path) -> None:
        self._local = threading.local()
        self.data_dir = Path(data_dir)
        self.results = self.data_dir / "results"
        self.results.mkdir(parents=True, exist_ok=True)
        self.path = self.data_dir / "jobs.sqlite"
        with self._connect() as db:
            db.executescript(SCHEMA)
            have = {r[1] for r in db.execute("PRAGMA table_info(jobs)")}
            for column, statement in MIGRATIONS.items():
                if column not in have:
                    db.execute(statement)

    def _connect(self) -> sqlite3.Connection:
        """One connection per thread (autocommit: every statement is its own transaction)."""
        db = getattr(self._local, "db", None)
        if db is None:
            db = sqlite3.connect(self.path, timeout=30.0, isolation_level=None)
            db.execute("PRAGMA journal_mode=WAL")
            db.execute("PRAGMA synchronous=NORMAL")
            db.row_factory = sqlite3.Row
            self._local.db = db
        return db

    # ------------------------------------------------------------------ jobs
    def create(
        self,
        kind: str,
        spec: dict,
        t_end: float,
        idempotency_key: str | None = None,
        label: str = "",
    ) -> tuple[dict, bool]:
        """A new queued job, or the existing one with the same idempotency key. ``label``
        is a short human description (model, variant, main setting) for job lists."""
        with self._connect() as db:
            if idempotency_key:
                row = db.execute(
                    "SELECT * FROM jobs WHERE idempotency_key = ?", (idempotency_key,)
                ).fetchone()
                if row:
                    return self._row(row), False
            job_id = str(uuid.uuid4())
            try:
                db.execute(
                    "INSERT INTO jobs (id, kind, status, spec, idempotency_key, "
                    "created, t_end, label) VALUES (?, ?, 'queued', ?, ?, ?, ?, ?)",
                    (job_id, kind, json.dumps(spec), idempotency_key, time.time(), t_end, label),
                )
            except sqlite3.IntegrityError:  # the same key submitted concurrently
                row = db.execute(
                    "SELECT * FROM jobs WHERE idempotency_key = ?", (idempotency_key,)
                ).fetchone()
                return self._row(row), False
            return self.get(job_id, with_spec=True), True

    def get(self, job_id: str, *, with_spec: bool = False) -> dict | None:
        """A job's row; its ``spec`` (which may hold a whole model description) only when
        asked, since status polls never need it."""
        cols = "*" if with_spec else VIEW_COLUMNS
        with self._connect() as db:
            row = db.execute(f"SELECT {cols} FROM jobs WHERE id = ?", (job_id,)).fetchone()
        return self._row(row) if row else None

    def by_key(self, idempotency_key: str) -> dict | None:
        """The job an idempotency key names (with its spec), if any."""
        with self._connect() as db:
            row = db.execute(
                "SELECT * FROM jobs WHERE idempotency_key = ?", (idempotency_key,)
            ).fetchone()
        return self._row(row) if row else None

    def release_key(self, idempotency_key: str) -> None:
        """Forget an idempotency key (its job stays), so that the key names a new job."""
        with self._connect() as db:
            db.execute(
                "UPDATE jobs SET idempotency_key = NULL WHERE idempotency_key = ?",
                (idempotency_key,),
            )

    def list(
        self,
        status: str | None,
        offset: int,
        limit: int,
        kind: str | tuple[str, ...] | None = "simulation",
    ) -> tuple[list[dict], int]:
        """Jobs of ``kind`` (a tuple: of any of those kinds; None: every kind), newest first,
        optionally of one status; and how many match."""
        conds, args = [], []
        if isinstance(kind, tuple):
            conds, args = [f"kind IN ({','.join('?' * len(kind))})"], list(kind)
        elif kind is not None:
            conds, args = ["kind = ?"], [kind]
        if status:
            conds, args = [*conds, "status = ?"], [*args, status]
        where = ("WHERE " + " AND ".join(conds)) if conds else ""
        with self._connect() as db:
            total = db.execute(f"SELECT COUNT(*) FROM jobs {where}", args).fetchone()[0]
            rows = db.execute(
                f"SELECT {VIEW_COLUMNS} FROM jobs {where} ORDER BY created DESC LIMIT ? OFFSET ?",
                [*args, limit, offset],
            ).fetchall()
        return [self._row(r) for r in rows], total  # without their specs

    def count(self, status: str) -> int:
        with self._connect() as db:
            return db.execute("SELECT COUNT(*) FROM jobs WHERE status = ?", (status,)).fetchone()[0]

    def next_queued(self) -> dict | None:
        """The next job to run: the oldest queued one of the kinds a client waits for
        (analyses, FMU builds), else the oldest queued job."""
        waited = [k.name for k in registry.kinds() if k.waited]
        with self._connect() as db:
            row = db.execute(
                "SELECT * FROM jobs WHERE status = 'queued' "
                f"ORDER BY kind IN ({','.join('?' * len(waited))}) DESC, created LIMIT 1",
                waited,
            ).fetchone()
        return self._row(row) if row else None

    def set_status(
        self,
        job_id: str,
        status: str,
        *,
        only_if: tuple[str, ...] | None = None,
        error: str | None = None,
        summary: dict | None = None,
    ) -> bool:
        now = time.time()
        fields = ["status = ?"]
        args: list[Any] = [status]
        if status == "running":
            fields.append("started = ?")
            args.append(now)
        if status in ("succeeded", "failed", "cancelled"):
            fields.append("finished = ?")
            args.append(now)
        if status == "succeeded":
            fields.append("progress = 1")
        if error is not None:
            fields.append("error = ?")
            args.append(error)
        if summary is not None:
            fields.append("summary = ?")
            args.append(json.dumps(json_safe(summary)))
        cond = ""
        if only_if:
            cond = f" AND status IN ({','.join('?' * len(only_if))})"
            args_cond = list(only_if)
        else:
            args_cond = []
        with self._connect() as db:
            cur = db.execute(
                f"UPDATE jobs SET {', '.join(fields)} WHERE id = ?{cond}",
                [*args, job_id, *args_cond],
            )
            return cur.rowcount == 1

    def set_progress(
        self,
        job_id: str,
        fraction: float,
        sim_time: float | None = None,
        detail: dict | None = None,
    ) -> None:
        """A running job's progress: ``fraction`` done, and (each when given) ``sim_time``
        (simulated time, or a sweep's tasks done) and ``detail`` (a JSON object: what a
        plan job reports of its stage, e.g. the IPOPT iteration)."""
        fields, args = ["progress = ?"], [fraction]
        if sim_time is not None:
            fields.append("sim_time = ?")
            args.append(sim_time)
        if detail is not None:
            fields.append("detail = ?")
            args.append(json.dumps(json_safe(detail)))
        with self._connect() as db:
            db.execute(
                f"UPDATE jobs SET {', '.join(fields)} WHERE id = ? AND status = 'running'",
                [*args, job_id],
            )

    def recover(self) -> int:
        """After a restart: running simulations cannot be resumed; they fail with a clear
        reason. Running jobs of a resumable kind (sweeps) are queued again (they resume from
        their journal)."""
        resumable = [k.name for k in registry.kinds() if k.resumable]
        with self._connect() as db:
            db.execute(
                "UPDATE jobs SET status = 'queued', started = NULL "
                f"WHERE status = 'running' AND kind IN ({','.join('?' * len(resumable))})",
                resumable,
            )
            cur = db.execute(
                "UPDATE jobs SET status = 'failed', finished = ?, error = "
                "'interrupted by restart' WHERE status = 'running'",
                (time.time(),),
            )
            return cur.rowcount

    def files_of(self, job_id: str) -> list[Path]:
        """Every file or folder a job may leave: the result of every kind (a file or a
        folder, :meth:`result_location`) and a partial result."""
        where = {self.result_location(kind, job_id) for kind in registry.kinds()}
        return [*sorted(where), self.partial_path(job_id)]

    def remove_files(self, job_id: str) -> None:
        for path in self.files_of(job_id):
            if path.is_dir():
                shutil.rmtree(path, ignore_errors=True)
            else:
                path.unlink(missing_ok=True)

    def delete(self, job_id: str) -> bool:
        """Remove a finished job: its row and its files; False if it is not finished."""
        with self._connect() as db:
            cur = db.execute(
                "DELETE FROM jobs WHERE id = ? AND status IN ('succeeded', 'failed', 'cancelled')",
                (job_id,),
            )
        if cur.rowcount != 1:
            return False
        self.remove_files(job_id)
        return True

    def purge_older_than(self, max_age_s: float) -> int:
        """Delete the finished jobs that ended more than ``max_age_s`` seconds ago."""
        cutoff = time.time() - max_age_s
        with self._connect() as db:
            ids = [
                r[0]
                for r in db.execute(
                    "SELECT id FROM jobs WHERE finished IS NOT NULL AND finished < ? AND "
                    "status IN ('succeeded', 'failed', 'cancelled')",
                    (cutoff,),
                )
            ]
        return sum(self.delete(i) for i in ids)

    def clean_leftovers(self) -> int:
        """At start (no job running): the partial results of jobs that are not running and
        the temporary files of writes that never finished; how many were removed."""
        running = {r["id"] for r in self.list("running", 0, 10**6, kind=None)[0]}
        removed = 0
        for path in self.results.iterdir():
            stem = path.name.split(".")[0]
            leftover = path.name.endswith(".tmp") or (
                path.name.endswith(".partial.npz") and stem not in running
            )
            if leftover:
                path.unlink(missing_ok=True)
                removed += 1
        return removed

    @staticmethod
    def location(data_dir: str | Path, kind: registry.JobKind, job_id: str) -> Path:
        """Where a job of ``kind`` keeps its result under ``data_dir``: the folder
        ``<folder>/<id>`` or the file ``results/<id><suffix>`` (its kind's ResultFiles)."""
        files = kind.result
        if files.folder is not None:
            return Path(data_dir) / files.folder / job_id
        return Path(data_dir) / "results" / f"{job_id}{files.suffix}"

    def result_location(self, kind: registry.JobKind, job_id: str) -> Path:
        """Where a job of ``kind`` keeps its result (:meth:`location`)."""
        return self.location(self.data_dir, kind, job_id)

    def result_path(self, job_id: str) -> Path:
        """The result file of a simulation job (a SimulationResult, ``.npz``)."""
        return self.result_location(registry.get("simulation"), job_id)

    def partial_path(self, job_id: str) -> Path:
        """The samples so far of a running job (rewritten atomically every few seconds)."""
        return self.results / f"{job_id}.partial.npz"

    @staticmethod
    def _row(row: sqlite3.Row) -> dict:
        d = dict(row)
        if "spec" in d:
            d["spec"] = json.loads(d["spec"])
        d["summary"] = json.loads(d["summary"]) if d["summary"] else None
        if "detail" in d:
            d["detail"] = json.loads(d["detail"]) if d["detail"] else None
        return d
