"""The Viser app: a server, one session per browser tab, a ticker and a job poller.

Architecture:

* :class:`~ropearm.web.run.LoadedRun` holds a run's precomputed frames (no Viser in it);
  loaded runs are cached by the viewer and shared by all sessions.
* :class:`~ropearm.web.session.Session` is one browser tab (a Viser client): its own scene
  nodes (``client.scene``), its own GUI (``client.gui``, one class per GUI tab) and its own
  :class:`~ropearm.web.playback.PlaybackClock`, so tabs play independently.
* One :class:`~ropearm.web.playback.Ticker` thread advances every playing session at
  30 Hz; a second, slow one polls the job source. ``Viewer.stop()`` stops both and then
  the server; nothing is left running.

Every entry point checks all its arguments (the source, the host and port values, the
options) before it binds anything, so a bad argument is reported as such even when the
port is taken.

A frame update (:meth:`Session.show`) touches only a few handles (links, joints, platform,
axes, ropes, the time slider and readout, the profile plot and, throttled, the time-series
plots), all inside the client's ``atomic()`` block.
"""

from __future__ import annotations

import collections
import threading
from pathlib import Path
from typing import Any

from ropearm.net import is_loopback
from ropearm.sim.result import SimulationResult

from .address import check_bindable, check_host, check_port
from .camera import CAMERA_DIRECTIONS, camera_pose, follow_pose
from .console import quiet
from .guard import ViewerGuard, guarded_viser
from .plan_files import PlanReplays, is_plan_path
from .plan_run import PlanRun
from .playback import Ticker
from .run import LoadedRun
from .session import Session, first_playable
from .sources import FINISHED, POLL_S, FileSource, JobSource, PlanSource

__all__ = [
    "CAMERA_DIRECTIONS",
    "MemorySource",
    "Session",
    "Viewer",
    "ViewerHandle",
    "camera_pose",
    "check_bindable",
    "follow_pose",
    "start_viewer",
]


class MemorySource:
    """A :class:`JobSource` of results (or plans) held in memory (``start_viewer(result)``)."""

    def __init__(self, results: dict[str, SimulationResult | PlanReplays]) -> None:
        self.results = dict(results)

    def list_jobs(self) -> list[dict[str, Any]]:
        return [{"id": k, "status": "succeeded", "progress": 1.0, "label": k} for k in self.results]

    def load(self, job_id: str) -> SimulationResult | PlanReplays | None:
        return self.results.get(job_id)


def as_source(source: Any) -> JobSource:
    """``source`` as a :class:`JobSource`: a result path (checked to be a readable ropearm
    result, :class:`ValueError` otherwise), a plan directory or its ``plan.json`` (checked
    likewise, :func:`~ropearm.web.plan_files.check_plan`), a
    :class:`~ropearm.SimulationResult`, a :class:`~ropearm.web.plan_files.PlanReplays` or a
    :class:`JobSource` itself; anything else is a :class:`TypeError` naming ``source``."""
    if isinstance(source, SimulationResult):
        return MemorySource({"result": source})
    if isinstance(source, PlanReplays):
        return MemorySource({source.path.name or "plan": source})
    if isinstance(source, str | Path):
        return PlanSource(source) if is_plan_path(source) else FileSource(source)
    if not isinstance(source, JobSource):
        raise TypeError(
            "source: must be a JobSource (list_jobs, load), a SimulationResult, a plan or a path"
        )
    return source


def check_options(label: object, verbose: object) -> None:
    """Raise :class:`TypeError` naming ``label`` (the page title: str or None) or
    ``verbose`` (a bool)."""
    if label is not None and not isinstance(label, str):
        raise TypeError(f"label: must be a string or None, got {type(label).__name__}")
    if not isinstance(verbose, bool):
        raise TypeError(f"verbose: must be a bool, got {type(verbose).__name__}")


class Viewer:
    """The viewer's server: sessions, run cache, ticker and job poller.

    ``source`` must be a :class:`JobSource` (see :func:`as_source`); ``host``, ``port``,
    ``label`` and ``verbose`` as in :func:`start_viewer`. All of them are checked, and the
    address tried (:func:`~ropearm.web.address.check_bindable`), before the server binds.
    """

    def __init__(
        self,
        source: JobSource,
        *,
        host: str = "127.0.0.1",
        port: int = 8080,
        label: str | None = None,
        verbose: bool = False,
        token: str | None = None,
    ) -> None:
        if not isinstance(source, JobSource):
            raise TypeError("source: must be a JobSource (list_jobs, load); see as_source()")
        check_host(host)
        check_port(port)
        check_options(label, verbose)
        check_token(host, token)
        import viser

        self.source = source
        self.multi_job = not isinstance(source, FileSource | PlanSource | MemorySource) or (
            len(source.list_jobs()) > 1
        )
        self._lock = threading.Lock()
        self._runs: collections.OrderedDict[str, tuple[Any, LoadedRun | PlanRun]] = (
            collections.OrderedDict()
        )
        self.sessions: dict[int, Session] = {}
        self.jobs: list[dict[str, Any]] = self._list_jobs()
        self.verbose = verbose
        check_bindable(host, port)  # last: every argument is checked before anything binds
        self.token = token
        # quiet: Viser's URL panel (the CLI prints its own line); guarded: token, Host and
        # Origin checked on every request (web/guard.py)
        with quiet(not verbose), guarded_viser(ViewerGuard(host, token)):
            self.server = viser.ViserServer(host=host, port=port, label=label, verbose=verbose)
        self.server.gui.configure_theme(
            control_width="large", show_share_button=False, show_logo=False
        )
        self.server.on_client_connect(self._connect)
        self.server.on_client_disconnect(self._disconnect)
        self._stopped = False
        self.ticker = Ticker(self._tick).start()
        self.poller = Ticker(lambda _dt: self.poll(), hz=1.0 / POLL_S).start()

    # ------------------------------------------------------------------ jobs
    def _list_jobs(self) -> list[dict[str, Any]]:
        try:
            return list(self.source.list_jobs())
        except Exception:
            import traceback

            traceback.print_exc()
            return []

    def poll(self) -> None:
        jobs = self._list_jobs()
        with self._lock:
            self.jobs = jobs
            sessions = list(self.sessions.values())
        for s in sessions:
            try:
                s.jobs_changed(jobs)
            except Exception:
                import traceback

                traceback.print_exc()

    def job(self, job_id: str) -> dict[str, Any] | None:
        with self._lock:
            return next((j for j in self.jobs if j["id"] == job_id), None)

    @staticmethod
    def job_version(job: dict[str, Any] | None) -> tuple | None:
        if job is None:
            return None
        return (job.get("status"), job.get("progress"), job.get("sim_time"))

    @staticmethod
    def job_label(job: dict[str, Any]) -> str:
        status = job.get("status", "?")
        if status == "running":
            status += f" {100 * float(job.get('progress') or 0):.0f}%"
        extra = job.get("label")
        return f"{str(job['id'])[:8]} - {status}" + (f" - {extra}" if extra else "")

    def job_id_of_label(self, label: str) -> str | None:
        with self._lock:
            return next((j["id"] for j in self.jobs if self.job_label(j) == label), None)

    def load_run(self, job_id: str) -> LoadedRun | PlanRun | None:
        """The loaded run of a job (cached per result object), or None if it has none; for
        a plan (the source gives its :class:`PlanReplays`), its :class:`PlanRun`."""
        res = self.source.load(job_id)
        if res is None:
            return None
        with self._lock:
            hit = self._runs.get(job_id)
            if hit is not None and hit[0] is res:
                self._runs.move_to_end(job_id)
                return hit[1]
        job = self.job(job_id)
        finished = job is None or job.get("status") in FINISHED
        label = (job or {}).get("label") or job_id
        if isinstance(self.source, FileSource | PlanSource):
            label = self.source.path.name
        if isinstance(res, PlanReplays):
            run: LoadedRun | PlanRun = PlanRun.from_replays(
                res, label=str(label), complete=finished
            )
        else:
            complete = not res.metadata.get("partial") and finished
            run = LoadedRun.from_result(res, label=str(label), complete=complete)
        with self._lock:
            self._runs[job_id] = (res, run)
            while len(self._runs) > 4:
                self._runs.popitem(last=False)
        return run

    # ------------------------------------------------------------------ clients
    def _connect(self, client: Any) -> None:
        session = Session(self, client)
        with self._lock:
            if self._stopped:
                return
            self.sessions[client.client_id] = session
            jobs = list(self.jobs)
        if session.job_dropdown is not None:
            session.jobs_changed(jobs)
        else:
            first = first_playable(jobs)
            if first is not None:
                session.open_job(first["id"])

    def _disconnect(self, client: Any) -> None:
        with self._lock:
            session = self.sessions.pop(client.client_id, None)
        if session is not None:
            session.close()

    def _tick(self, wall_dt: float) -> None:
        with self._lock:
            sessions = list(self.sessions.values())
        for s in sessions:
            s.tick(wall_dt)

    # ------------------------------------------------------------------ lifecycle
    @property
    def host(self) -> str:
        return self.server.get_host()

    @property
    def port(self) -> int:
        return self.server.get_port()

    @property
    def url(self) -> str:
        """The viewer's address; with the token when it needs one (the first visit trades
        it for a session cookie)."""
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"http://{host}:{self.port}/" + (f"?token={self.token}" if self.token else "")

    def stop(self) -> None:
        """Stop the ticker, the poller and the server (idempotent)."""
        with self._lock:
            if self._stopped:
                return
            self._stopped = True
            sessions = list(self.sessions.values())
            self.sessions.clear()
        for s in sessions:
            s.close()
        self.ticker.stop()
        self.poller.stop()
        with quiet(not self.verbose):  # "(viser) Server stopped"
            self.server.stop()


class ViewerHandle:
    """A running viewer: ``url``, ``port``, ``stop()``; a context manager."""

    def __init__(self, viewer: Viewer) -> None:
        self.viewer = viewer

    @property
    def url(self) -> str:
        return self.viewer.url

    @property
    def host(self) -> str:
        return self.viewer.host

    @property
    def port(self) -> int:
        return self.viewer.port

    def stop(self) -> None:
        self.viewer.stop()

    def __enter__(self) -> ViewerHandle:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


def start_viewer(
    source: JobSource | SimulationResult | PlanReplays | str | Path,
    *,
    host: str = "127.0.0.1",
    port: int = 8080,
    label: str | None = "ropearm",
    verbose: bool = False,
    token: str | None = None,
) -> ViewerHandle:
    """Start the viewer in background threads and return at once.

    ``token`` (the API's bearer token, when it has one): every request to the viewer then
    needs it (the first visit as ``?token=``, see ``handle.url``), and a non-loopback
    ``host`` is refused without one. Host and Origin are checked on every request whether
    or not there is a token (:mod:`ropearm.web.guard`).

    ``source``: a :class:`~ropearm.web.sources.JobSource` (for example the service's jobs,
    ``ropearm.service.viewer_source.viewer_source(store)``), a result file path, a plan
    (its directory, its ``plan.json`` or its :class:`~ropearm.web.plan_files.PlanReplays`:
    two arms, the plan's and the naive schedule's, and the Plan tab) or a
    :class:`~ropearm.SimulationResult`. Binds ``host`` (loopback by default) and ``port``
    (``port=0``: any free one, see ``handle.port``). Every argument is checked before
    anything is bound: a bad ``source`` is a :class:`TypeError` or :class:`ValueError`
    naming it, whether or not the port is free; an address that cannot be bound is a
    :class:`ValueError` naming ``host`` or ``port``.
    """
    source = as_source(source)
    return ViewerHandle(
        Viewer(source, host=host, port=port, label=label, verbose=verbose, token=token)
    )


def check_token(host: str, token: object) -> None:
    """``token`` must be None or a non-empty string; a non-loopback ``host`` needs one."""
    if token is not None and (not isinstance(token, str) or not token):
        raise TypeError("token: must be a non-empty string or None")
    if token is None and not is_loopback(host):
        raise ValueError(
            f"host: refusing to serve the viewer on {host!r} without a token (the API's "
            "ROPEARM_API_TOKEN); bind 127.0.0.1 or set a token"
        )
