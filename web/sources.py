"""Where the viewer's runs come from: one result file, one plan, or a job list (the HTTP
service).

A source is anything with the two methods of :class:`JobSource`. The viewer calls
``list_jobs()`` every ``POLL_S`` seconds (from one poller thread, never from a frame
update) and ``load(job_id)`` when a job is opened, and again while a job that is running
shows more progress (a partial result, if the source can give one). A job's ``load`` gives
a :class:`~ropearm.sim.result.SimulationResult`, or for a plan a
:class:`~ropearm.web.plan_files.PlanReplays` (its document and both replays), which the
viewer shows as two arms.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

from ropearm.sim.result import SimulationResult

from .plan_files import PlanReplays, check_plan, load_plan, plan_files, plan_stamp
from .result_files import check_result_file, load_result

POLL_S = 2.0
FINISHED = ("succeeded", "failed", "cancelled")


@runtime_checkable
class JobSource(Protocol):
    """The interface the viewer needs from a job list.

    ``list_jobs()`` returns dicts with at least ``id`` (str) and ``status`` (``queued``,
    ``running``, ``succeeded``, ``failed``, ``cancelled``), and optionally ``progress``
    (0..1), ``sim_time`` (s), ``t_end`` (s) and ``label`` (str), newest first.
    ``load(job_id)`` returns the job's result, for a running job its partial result so far,
    for a plan its :class:`~ropearm.web.plan_files.PlanReplays`, or None when there is none
    (yet); it may raise for an unreadable file (shown in the GUI).
    """

    def list_jobs(self) -> list[dict[str, Any]]: ...

    def load(self, job_id: str) -> SimulationResult | PlanReplays | None: ...


class FileSource:
    """A single saved result (``ropearm view RESULT.npz``); re-read when the file changes."""

    def __init__(self, path: str | Path) -> None:
        self.path = check_result_file(path)
        self._lock = threading.Lock()
        self._cache: tuple[float, SimulationResult] | None = None

    @property
    def job_id(self) -> str:
        return self.path.name

    def list_jobs(self) -> list[dict[str, Any]]:
        return [
            {"id": self.job_id, "status": "succeeded", "progress": 1.0, "label": str(self.path)}
        ]

    def load(self, job_id: str) -> SimulationResult | None:
        if job_id != self.job_id:
            return None
        with self._lock:
            mtime = self.path.stat().st_mtime
            if self._cache is None or self._cache[0] != mtime:
                self._cache = (mtime, load_result(self.path))
            return self._cache[1]


class PlanSource:
    """A single plan (``ropearm view PLAN_DIR``, or its ``plan.json``): its document and
    both replays (:class:`~ropearm.web.plan_files.PlanReplays`), re-read when a file
    changes. The plan is checked when the source is made (:class:`ValueError` naming
    ``what`` and the path)."""

    def __init__(self, path: str | Path, what: str = "PLAN") -> None:
        directory, _doc = check_plan(path, what)
        self.path = directory.resolve()
        self.document = plan_files(path, what)[1].resolve()  # plan.json, or as given
        self.what = what
        self._lock = threading.Lock()
        self._cache: tuple[Any, PlanReplays] | None = None

    @property
    def job_id(self) -> str:
        return self.path.name or str(self.path)  # "/" has no name

    def list_jobs(self) -> list[dict[str, Any]]:
        return [
            {
                "id": self.job_id,
                "status": "succeeded",
                "progress": 1.0,
                "label": str(self.path),
                "kind": "plan",
            }
        ]

    def load(self, job_id: str) -> PlanReplays | None:
        if job_id != self.job_id:
            return None
        with self._lock:
            stamp = plan_stamp(self.path, self.document)
            if self._cache is None or stamp is None or self._cache[0] != stamp:
                self._cache = (stamp, load_plan(self.document, self.what))
            return self._cache[1]


class ResultFilesSource:
    """A :class:`JobSource` of result files: ``list_jobs()`` is given, and ``paths(job_id)``
    names the files that may hold a job's result, best first (for a job of the HTTP
    service: the finished result, then the partial result a running job rewrites
    atomically); ``load`` reads the first that exists, cached while its file is unchanged.

    ``plan_dir(job_id)`` (optional) names the directory of a plan job (None for a job that
    is not a plan): once its three files are there (:func:`~ropearm.web.plan_files.plan_stamp`)
    ``load`` gives its :class:`~ropearm.web.plan_files.PlanReplays`, before any file of
    ``paths``; None while the plan is being written.

    The viewer knows nothing else of where the jobs come from: ``ropearm serve`` builds one
    of these over its job store (``ropearm.service.viewer_source``)."""

    def __init__(
        self,
        list_jobs: Callable[[], list[dict[str, Any]]],
        paths: Callable[[str], list[Path]],
        cache_size: int = 8,
        plan_dir: Callable[[str], Path | None] | None = None,
    ) -> None:
        self._list, self._paths, self._plan_dir = list_jobs, paths, plan_dir
        self.cache_size = cache_size
        self._lock = threading.Lock()
        self._cache: dict[Path, tuple[Any, Any]] = {}

    def list_jobs(self) -> list[dict[str, Any]]:
        return list(self._list())

    def _cached(self, key: Path, stamp: Any) -> Any:
        with self._lock:
            hit = self._cache.get(key)
            return hit[1] if hit is not None and hit[0] == stamp else None

    def _keep(self, key: Path, stamp: Any, value: Any) -> Any:
        with self._lock:
            self._cache[key] = (stamp, value)
            while len(self._cache) > self.cache_size:  # the oldest go
                self._cache.pop(next(iter(self._cache)))
        return value

    def load(self, job_id: str) -> SimulationResult | PlanReplays | None:
        directory = self._plan_dir(job_id) if self._plan_dir is not None else None
        if directory is not None and Path(directory).is_dir():
            return self._load_plan(Path(directory))
        for path in self._paths(job_id):
            try:
                mtime = path.stat().st_mtime
            except FileNotFoundError:
                continue
            hit = self._cached(path, mtime)
            if hit is not None:
                return hit
            try:
                res = SimulationResult.load(path)
            except FileNotFoundError:  # renamed between stat and open: the final one exists
                continue
            return self._keep(path, mtime, res)
        return None

    def _load_plan(self, directory: Path) -> PlanReplays | None:
        stamp = plan_stamp(directory)
        if stamp is None:
            return None  # not all written yet
        hit = self._cached(directory, stamp)
        if hit is not None:
            return hit
        try:
            replays = load_plan(directory, f"plan {directory.name}")
        except ValueError:
            if plan_stamp(directory) != stamp:  # rewritten while read: next time
                return None
            raise
        return self._keep(directory, stamp, replays)


class CallableJobSource:
    """A :class:`JobSource` from two callables (``list_jobs``, ``load``)."""

    def __init__(self, list_jobs, load) -> None:
        self._list, self._load = list_jobs, load

    def list_jobs(self) -> list[dict[str, Any]]:
        return list(self._list())

    def load(self, job_id: str) -> SimulationResult | PlanReplays | None:
        return self._load(job_id)
