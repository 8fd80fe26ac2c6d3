"""One browser tab of the viewer (a Viser client): the run it shows, its scene, its playback
clock, the job list and the four GUI tabs (five while a plan is open).

The session owns what the tabs share: the run (:class:`~ropearm.web.run.LoadedRun`), the
scene handles (:class:`~ropearm.web.scene.ArmScene`), the
:class:`~ropearm.web.playback.PlaybackClock`, the camera and the frame update
(:meth:`Session.show`). Each tab's widgets and callbacks live in its own class
(:class:`~ropearm.web.playback_tab.PlaybackTab`, :class:`~ropearm.web.modes_tab.ModesTab`,
:class:`~ropearm.web.plots_tab.PlotsTab`, :class:`~ropearm.web.export_tab.ExportTab`), which
sees the session only as a :class:`~ropearm.web.tab.TabHost`. All state changes happen
under ``Session.lock``.

A plan (:class:`~ropearm.web.plan_run.PlanRun`) is shown as its plan replay (``run``: what
the four tabs see, the clock's frames) and its naive replay, a second, translucent arm
(:class:`~ropearm.web.plan_scene.NaiveArm`) set in every frame update to the naive frame of
the same simulated time, with the Plan tab (:class:`~ropearm.web.plan_tab.PlanTab`).
"""

from __future__ import annotations

import collections
import contextlib
import html
import threading
import time
from collections.abc import Iterator
from typing import Any, Protocol

from .camera import follow_pose, pose_around
from .export_tab import ExportTab
from .modes_tab import ModesTab
from .obstacles import ObstacleScene
from .plan_run import PlanRun
from .plan_scene import LAYOUTS, NaiveArm
from .plan_tab import PlanTab
from .playback import PlaybackClock
from .playback_tab import PlaybackTab
from .plots_tab import PlotsTab
from .run import LoadedRun
from .scene import ArmScene, add_reference
from .sources import FINISHED

ICON = {
    "Playback": "player-play",
    "Modes": "wave-sine",
    "Plots": "chart-line",
    "Export": "download",
}  # and "Plan" ("route"), added while a plan is shown
CAMERA_VIEWS = {"Side": "side", "Top": "top"}  # a camera button: its preset (else "iso")
NO_JOBS = "(no jobs yet)"


class SessionHost(Protocol):
    """The viewer as its sessions see it (implemented by :class:`~ropearm.web.app.Viewer`,
    which makes the sessions: this module never imports it).

    ``multi_job``: whether the page shows the job list (a source of several jobs).
    """

    multi_job: bool

    def job(self, job_id: str) -> dict[str, Any] | None:
        """The job ``job_id`` of the last job list (None if it is not there)."""
        ...

    def job_version(self, job: dict[str, Any] | None) -> tuple | None:
        """What changes while a job runs (status, progress, simulated time)."""
        ...

    def job_label(self, job: dict[str, Any]) -> str:
        """The job's entry in the job list."""
        ...

    def job_id_of_label(self, label: str) -> str | None:
        """The job of an entry of the job list."""
        ...

    def load_run(self, job_id: str) -> LoadedRun | PlanRun | None:
        """The loaded run of a job (None if it has none yet)."""
        ...

    def poll(self) -> None:
        """Read the job list again (and tell every session)."""
        ...


class Session:
    """One browser tab: its scene, GUI and playback clock (all calls under ``self.lock``)."""

    def __init__(self, viewer: SessionHost, client: Any) -> None:
        self.viewer = viewer
        self.client = client
        self.lock = threading.RLock()
        self.run: LoadedRun | None = None
        self.job_id: str | None = None
        self.job_status: str | None = None
        self.job_version: tuple | None = None
        self.scene: ArmScene | None = None
        self.obstacles: ObstacleScene | None = None
        self.plan: PlanRun | None = None  # the plan shown (``run`` is its plan replay)
        self.naive_scene: NaiveArm | None = None
        self.naive_layout = LAYOUTS[0]
        self.reference: list[Any] = []
        self.clock: PlaybackClock | None = None
        self.follow = False
        self.busy = False  # an export is driving the scene
        self.last_update_ms: collections.deque[float] = collections.deque(maxlen=30)
        self.closed = False
        self._build_gui()

    def _build_gui(self) -> None:
        gui = self.client.gui
        self.header = gui.add_markdown("**ropearm viewer**")
        self.job_dropdown = None
        if self.viewer.multi_job:
            with gui.add_folder("Jobs"):
                self.job_dropdown = gui.add_dropdown("Job", (NO_JOBS,))
                row = gui.add_button_group("Jobs", ("Open", "Refresh"))
                row.on_click(self._on_jobs_button)
                self.job_status_md = gui.add_markdown("")
        tab_group = gui.add_tab_group()
        self.tabs = {name: tab_group.add_tab(name, icon) for name, icon in ICON.items()}
        self.playback_tab = PlaybackTab(self, self.tabs["Playback"])
        self.modes_tab = ModesTab(self, self.tabs["Modes"])
        self.plots_tab = PlotsTab(self, self.tabs["Plots"])
        self.export_tab = ExportTab(self, self.tabs["Export"])
        self.plan_tab = PlanTab(self, tab_group)  # its tab is added with a plan

    # ------------------------------------------------------------------ runs
    def open_job(self, job_id: str, keep_time: bool = False) -> None:
        """Load job ``job_id`` from the source and show it (errors go to the GUI)."""
        job = self.viewer.job(job_id)
        status = job.get("status") if job else None
        try:
            run = self.viewer.load_run(job_id)
        except Exception as exc:
            self._notify("Cannot open the run", f"{job_id}: {exc}", color="red")
            return
        with self.lock:
            self.job_id, self.job_status = job_id, status
            self.job_version = self.viewer.job_version(job)
            if run is None:
                self._clear_run()
                self._set_job_status(f"Job `{job_id[:8]}` ({status}): no result yet")
                return
            self._set_run(run, keep_time=keep_time)
            kind = " (plan and naive replays)" if isinstance(run, PlanRun) else ""
            self._set_job_status(
                f"Job `{job_id[:8]}`: {status}, {run.n_frames} frames{kind}, "
                f"t = {run.times[-1]:.4g} s{'' if run.complete else ' so far'}"
            )

    def _set_job_status(self, text: str) -> None:
        if self.viewer.multi_job:
            self.job_status_md.content = text

    def _remove_scene(self) -> None:
        if self.scene is not None:
            self.scene.remove()
        if self.obstacles is not None:
            self.obstacles.remove()
        self.obstacles = None
        if self.naive_scene is not None:
            self.naive_scene.remove()
        for h in self.reference:
            h.remove()
        self.scene, self.naive_scene, self.reference = None, None, []

    def _clear_run(self) -> None:
        self._remove_scene()
        self.plots_tab.cleared()
        self.plan_tab.cleared()
        self.run, self.plan, self.clock = None, None, None
        self.playback_tab.cleared()

    def _set_run(self, shown: LoadedRun | PlanRun, keep_time: bool = False) -> None:
        """Show a run, or a plan (its plan replay as the run, its naive replay beside)."""
        plan = shown if isinstance(shown, PlanRun) else None
        run = plan.plan if plan is not None else shown
        old_clock = self.clock
        plan_changed = (plan is None) != (self.plan is None)  # one arm to two, or back
        same_model = (
            self.run is not None
            and self.scene is not None
            and self.run.description == run.description
        )
        if same_model and self.scene is not None:
            self.scene.run = run  # same handles, new frames
            if self.obstacles is not None:
                self.obstacles.set_run(run)
        else:
            self._remove_scene()
            self.scene = ArmScene(self.client.scene, run)
            if run.description.obstacles:
                self.obstacles = ObstacleScene(self.client.scene, run, "/environment")
            self.reference = add_reference(self.client.scene, run)
        self._set_plan(plan)
        self.plots_tab.run_loaded(run)
        first = self.run is None or not same_model
        self.run = run
        self.clock = self._new_clock(run, old_clock, keep_time)
        self.playback_tab.run_loaded(run)
        self.header.content = self._header(run) + (
            "  \nplan replay, and the naive schedule's as the magenta arm (Plan tab)"
            if plan is not None
            else ""
        )
        if first or (plan_changed and not self.follow):
            self.set_camera("Reset")
        if first:
            self.modes_tab.model_loaded(run)
        self.show(self.clock.frame, force_plots=True)

    def _set_plan(self, plan: PlanRun | None) -> None:
        """The naive arm and the Plan tab of ``plan`` (None: neither)."""
        self.plan = plan
        if plan is None:
            if self.naive_scene is not None:
                self.naive_scene.remove()
            self.naive_scene = None
            self.plan_tab.cleared()
            return
        naive = self.naive_scene
        if naive is not None and naive.run.description == plan.naive.description:
            naive.set_run(plan.naive)  # same handles, new frames
        else:
            if naive is not None:
                naive.remove()
            self.naive_scene = NaiveArm(self.client.scene, plan.naive, plan.plan)
            self.naive_scene.set_layout(self.naive_layout)
        self.plan_tab.plan_loaded(plan, self.naive_layout)

    @property
    def naive(self) -> LoadedRun | None:
        """The naive replay of the plan shown (None without a plan)."""
        return self.plan.naive if self.plan is not None else None

    @staticmethod
    def _new_clock(run: LoadedRun, old: PlaybackClock | None, keep_time: bool) -> PlaybackClock:
        """A clock over ``run`` with the settings of ``old`` (and, with ``keep_time``, its
        simulated time and play state: a growing job reloaded)."""
        clock = PlaybackClock(run.times)
        if old is not None:
            clock.speed, clock.loop = old.speed, old.loop
            if keep_time:
                clock.seek_time(old.t)
                clock.playing = old.playing
        return clock

    @staticmethod
    def _header(run: LoadedRun) -> str:
        s = run.summary
        model = html.escape(str(run.description.name))
        return (
            f"**{html.escape(run.label)}**  \nmodel `{model}`, {run.geometry.n_links} links, "
            f"{run.geometry.n_ropes} ropes, {run.n_frames} frames"
            + (f", stride {run.stride}" if run.stride > 1 else "")
            + (f"  \n{html.escape(str(s.get('message')))}" if s.get("message") else "")
        )

    # ------------------------------------------------------------------ frames
    @contextlib.contextmanager
    def frame_update(self) -> Iterator[None]:
        """One atomic group of messages to the browser, its duration kept in
        ``last_update_ms`` (ms, the last 30)."""
        t0 = time.perf_counter()
        with self.client.atomic():
            yield
        self.last_update_ms.append(1e3 * (time.perf_counter() - t0))

    def show(self, frame: int, force_plots: bool = False) -> None:
        """Push frame ``frame`` of the run to this tab (one atomic group of messages)."""
        run, scene, clock = self.run, self.scene, self.clock
        if run is None or scene is None or clock is None:
            return
        force = force_plots or not clock.playing
        with self.frame_update():
            scene.show_frame(frame)
            if self.obstacles is not None:
                self.obstacles.show_frame(frame)
            if self.naive_scene is not None and self.plan is not None:
                self.naive_scene.show_frame(int(self.plan.naive_frame[frame]))
            self.playback_tab.frame_shown(frame)
            self.plots_tab.update(frame, force=force)
            self.plan_tab.update(frame, force=force)
            if self.follow:
                pos, look = follow_pose(run, frame, self.client.camera.fov)
                self.client.camera.position = pos  # then look_at: it keeps the position
                self.client.camera.look_at = look

    def tick(self, wall_dt: float) -> None:
        """Called by the ticker thread every ``wall_dt`` s; never blocks on a busy session."""
        if self.closed or not self.lock.acquire(blocking=False):
            return
        try:
            if self.busy:
                return
            if not self.modes_tab.tick(wall_dt):
                self.playback_tab.tick(wall_dt)
        finally:
            self.lock.release()

    # ------------------------------------------------------------------ for the tabs
    @property
    def following(self) -> bool:
        """Whether the camera follows the tip."""
        return self.follow

    def pause(self, refresh: bool = False) -> None:
        """Pause the playback (with ``refresh``, redraw the frame with every plot)."""
        self.playback_tab.pause(refresh=refresh)

    def stop_mode(self) -> None:
        """Leave the mode animation, back to the run's current frame."""
        self.modes_tab.stop()

    def set_camera(self, view: str) -> None:
        """Move the camera (world frame): ``"Side"``, ``"Top"``, ``"Reset"`` (the initial
        three-quarter view of the whole run) or ``"Follow tip"`` (then kept on the tip)."""
        run = self.run
        if run is None:
            return
        cam = self.client.camera
        if view == "Follow tip":
            self.follow = True
            frame = self.clock.frame if self.clock else 0
            pos, look = follow_pose(run, frame, cam.fov)
        else:
            self.follow = False
            centre, radius = run.centre_and_radius()
            if self.naive_scene is not None:  # both arms when side by side
                centre, radius = self.naive_scene.framing(centre, radius)
            pos, look = pose_around(centre, radius, CAMERA_VIEWS.get(view, "iso"), cam.fov)
        with self.client.atomic():
            cam.up_direction = (0.0, 0.0, 1.0)
            cam.position = pos  # position moves look_at along: set look_at after it
            cam.look_at = look

    def set_naive_layout(self, layout: str) -> None:
        """Where the naive arm of a plan is drawn (one of
        :data:`~ropearm.web.plan_scene.LAYOUTS`); the camera preset follows a change to or
        from side by side (unless it follows the tip)."""
        if layout not in LAYOUTS:
            raise ValueError(f"layout: must be one of {LAYOUTS}, got {layout!r}")
        with self.lock:
            self.naive_layout = layout
            naive = self.naive_scene
            if naive is None or naive.layout == layout:
                return
            was_side = naive.layout == "side by side"
            with self.client.atomic():
                naive.set_layout(layout)
            if (layout == "side by side") != was_side and not self.follow:
                self.set_camera("Reset")
            self.plan_tab.layout_shown(layout)

    # ------------------------------------------------------------------ jobs
    def _on_jobs_button(self, event: Any) -> None:
        if event.target.value == "Refresh":
            self.viewer.poll()
            return
        job_id = self.viewer.job_id_of_label(self.job_dropdown.value)
        if job_id is not None:
            self.open_job(job_id)

    def jobs_changed(self, jobs: list[dict[str, Any]]) -> None:
        """The poller saw a new job list: refresh the dropdown, reload a growing job."""
        if self.job_dropdown is None or self.closed:
            return
        labels = tuple(self.viewer.job_label(j) for j in jobs) or (NO_JOBS,)
        with self.lock:
            current = self.job_dropdown.value
            if tuple(self.job_dropdown.options) != labels:
                self.job_dropdown.options = labels
                keep = self.job_id and next(
                    (lb for lb, j in zip(labels, jobs, strict=True) if j["id"] == self.job_id), None
                )
                self.job_dropdown.value = keep or (current if current in labels else labels[0])
            if self.job_id is None:
                first = first_playable(jobs)
                if first is not None:
                    self.open_job(first["id"])
                return
            job = next((j for j in jobs if j["id"] == self.job_id), None)
            if job is None:
                return
            version = self.viewer.job_version(job)
            if version != self.job_version and (
                job["status"] == "running" or self.job_status not in FINISHED
            ):
                self.open_job(self.job_id, keep_time=True)

    # ------------------------------------------------------------------ misc
    def _notify(self, title: str, body: str, color: str | None = None) -> None:
        with contextlib.suppress(Exception):  # the tab may have gone
            self.client.add_notification(title, body, auto_close_seconds=8.0, color=color)

    def close(self) -> None:
        """The browser tab has gone: the ticker and the mode thread leave it alone."""
        with self.lock:
            self.closed = True


def first_playable(jobs: list[dict[str, Any]]) -> dict[str, Any] | None:
    """The first (newest) job with something to show: succeeded or running."""
    return next((j for j in jobs if j["status"] in ("succeeded", "running")), None)
