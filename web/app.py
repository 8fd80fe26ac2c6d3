"""The Viser app: a server, one session per browser tab, a ticker and a job poller.

Architecture:

* :class:`~ropearm.web.run.LoadedRun` holds a run's precomputed frames (no Viser in it);
  loaded runs are cached by the viewer and shared by all sessions.
* :class:`Session` is one browser tab (a Viser client): its own scene nodes
  (``client.scene``), its own GUI (``client.gui``) and its own
  :class:`~ropearm.web.playback.PlaybackClock`, so tabs play independently.
* One :class:`~ropearm.web.playback.Ticker` thread advances every playing session at
  30 Hz; a second, slow one polls the job source. ``Viewer.stop()`` stops both and then
  the server; nothing is left running.

A frame update (:meth:`Session.show`) touches only a few handles (links, joints, platform,
axes, ropes, the time slider and readout, the profile plot and, throttled, the time-series
plots), all inside the client's ``atomic()`` block.
"""

from __future__ import annotations

import collections
import contextlib
import html
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from ropearm.sim.result import SimulationResult

from . import modes as modes_mod
from .playback import SPEEDS, PlaybackClock, Ticker
from .plots import RunPlots
from .run import LoadedRun, colormap_css
from .scene import ArmScene, add_reference
from .sources import FINISHED, POLL_S, FileSource, JobSource

ICON = {
    "Playback": "player-play",
    "Modes": "wave-sine",
    "Plots": "chart-line",
    "Export": "download",
}
CAMERA_DIRECTIONS = {
    "iso": np.array([1.0, -1.0, 0.6]),
    "side": np.array([0.0, -1.0, 0.05]),
    "top": np.array([0.001, -0.02, 1.0]),
}


def _speed_label(s: float) -> str:
    return f"{s:g}x"


class MemorySource:
    """A :class:`JobSource` of results held in memory (``start_viewer(result)``)."""

    def __init__(self, results: dict[str, SimulationResult]) -> None:
        self.results = dict(results)

    def list_jobs(self) -> list[dict[str, Any]]:
        return [{"id": k, "status": "succeeded", "progress": 1.0, "label": k} for k in self.results]

    def load(self, job_id: str) -> SimulationResult | None:
        return self.results.get(job_id)


def camera_pose(run: LoadedRun, view: str, fov_rad: float) -> tuple[np.ndarray, np.ndarray]:
    """(position, look_at) in the world frame (m) of a preset view of the whole run."""
    centre, radius = run.centre_and_radius()
    dist = 1.25 * radius / np.sin(0.5 * fov_rad)
    d = CAMERA_DIRECTIONS[view]
    return centre + dist * d / np.linalg.norm(d), centre


def follow_pose(run: LoadedRun, frame: int, fov_rad: float) -> tuple[np.ndarray, np.ndarray]:
    """(position, look_at) following the tip at ``frame``: the tip in the centre, at a third
    of the whole-run distance."""
    _, radius = run.centre_and_radius()
    tip = run.ball_pos[frame, -1].astype(float)
    d = CAMERA_DIRECTIONS["iso"]
    dist = 0.4 * radius / np.sin(0.5 * fov_rad)
    return tip + dist * d / np.linalg.norm(d), tip


class Session:
    """One browser tab: its scene, GUI and playback clock (all calls under ``self.lock``)."""

    def __init__(self, viewer: Viewer, client: Any) -> None:
        self.viewer = viewer
        self.client = client
        self.lock = threading.RLock()
        self.run: LoadedRun | None = None
        self.job_id: str | None = None
        self.job_status: str | None = None
        self.job_version: tuple | None = None
        self.scene: ArmScene | None = None
        self.reference: list[Any] = []
        self.plots: RunPlots | None = None
        self.plots_folder: Any = None
        self.clock: PlaybackClock | None = None
        self.follow = False
        self.busy = False  # an export is driving the scene
        self.mode: modes_mod.Mode | None = None
        self.mode_frames: modes_mod.ModeFrames | None = None
        self.mode_phase = 0.0
        self.mode_list: list[modes_mod.Mode] = []
        self.last_update_ms: collections.deque[float] = collections.deque(maxlen=30)
        self.closed = False
        self._build_gui()

    # ------------------------------------------------------------------ GUI
    def _build_gui(self) -> None:
        gui = self.client.gui
        self.header = gui.add_markdown("**ropearm viewer**")
        self.job_dropdown = None
        if self.viewer.multi_job:
            with gui.add_folder("Jobs"):
                self.job_dropdown = gui.add_dropdown("Job", ("(no jobs yet)",))
                row = gui.add_button_group("Jobs", ("Open", "Refresh"))
                row.on_click(self._on_jobs_button)
                self.job_status_md = gui.add_markdown("")
        tabs = gui.add_tab_group()
        self.tabs = {name: tabs.add_tab(name, ICON[name]) for name in ICON}
        with self.tabs["Playback"]:
            self.readout = gui.add_markdown("t = -")
            self.play = gui.add_button("Play", icon="player-play")
            self.play.on_click(lambda _e: self._toggle_play())
            self.stepper = gui.add_button_group("Step", ("-1 frame", "+1 frame"))
            self.stepper.on_click(lambda e: self._step(-1 if e.target.value == "-1 frame" else 1))
            self.slider = gui.add_slider("Frame", min=0, max=1, step=1, initial_value=0)
            self.slider.on_update(self._on_slider)
            self.speed = gui.add_dropdown(
                "Speed", tuple(_speed_label(s) for s in SPEEDS), initial_value="1x"
            )
            self.speed.on_update(lambda _e: self._on_speed())
            self.loop = gui.add_checkbox("Loop", initial_value=True)
            self.loop.on_update(lambda _e: self._on_loop())
            self.camera = gui.add_button_group("Camera", ("Side", "Top", "Follow tip", "Reset"))
            self.camera.on_click(lambda e: self._on_camera(e.target.value))
            self.show_axes = gui.add_checkbox("Body frames", initial_value=True)
            self.show_axes.on_update(lambda _e: self._on_axes())
            self.legend = gui.add_html("")
        with self.tabs["Modes"]:
            self.modes_status = gui.add_markdown("Mode shapes: computing ...")
            self.mode_dropdown = gui.add_dropdown("Mode", ("(computing)",))
            self.mode_dropdown.on_update(self._on_mode_selected)
            self.amplitude = gui.add_slider(
                "Amplitude (deg)", min=0.5, max=20.0, step=0.5, initial_value=3.0
            )
            self.amplitude.on_update(lambda _e: self._on_amplitude())
            self.animate = gui.add_checkbox("Animate mode", initial_value=False)
            self.animate.on_update(self._on_animate)
            self.ghost = gui.add_checkbox("Ghost of the rest shape", initial_value=True)
            self.ghost.on_update(lambda _e: self._apply_ghost())
            self.mode_info = gui.add_markdown("")
        with self.tabs["Export"]:
            gui.add_markdown(
                "Standalone HTML playback (works offline), a PNG of this view, or an "
                "animated GIF of the playback rendered by this browser."
            )
            self.gif_frames = gui.add_slider("GIF frames", min=5, max=120, step=1, initial_value=30)
            self.gif_fps = gui.add_slider("GIF fps", min=2, max=30, step=1, initial_value=10)
            b = gui.add_button("Download HTML playback", icon="file-code")
            b.on_click(lambda _e: self._export_html())
            b = gui.add_button("Download PNG of this view", icon="photo")
            b.on_click(lambda _e: self._export_png())
            b = gui.add_button("Download GIF of the playback", icon="movie")
            b.on_click(lambda _e: self._export_gif())
            self.export_status = gui.add_markdown("")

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
            self._set_job_status(
                f"Job `{job_id[:8]}`: {status}, {run.n_frames} frames, "
                f"t = {run.times[-1]:.4g} s{'' if run.complete else ' so far'}"
            )

    def _set_job_status(self, text: str) -> None:
        if self.viewer.multi_job:
            self.job_status_md.content = text

    def _clear_run(self) -> None:
        if self.scene is not None:
            self.scene.remove()
        for h in self.reference:
            h.remove()
        if self.plots_folder is not None:
            self.plots_folder.remove()
        self.scene, self.reference, self.plots, self.plots_folder = None, [], None, None
        self.run, self.clock = None, None
        self.readout.content = "t = -"

    def _set_run(self, run: LoadedRun, keep_time: bool = False) -> None:
        old_clock = self.clock
        same_model = (
            self.run is not None
            and self.scene is not None
            and self.run.description == run.description
        )
        if same_model and self.scene is not None:
            self.scene.run = run  # same handles, new frames
        else:
            if self.scene is not None:
                self.scene.remove()
            for h in self.reference:
                h.remove()
            self.scene = ArmScene(self.client.scene, run)
            self.reference = add_reference(self.client.scene, run)
        if self.plots_folder is not None:
            self.plots_folder.remove()
        with self.tabs["Plots"]:
            self.plots_folder = self.client.gui.add_folder("Charts")
            with self.plots_folder:
                self.plots = RunPlots(self.client.gui, run)
        first = self.run is None or not same_model
        self.run = run
        clock = PlaybackClock(run.times)
        if old_clock is not None:
            clock.speed, clock.loop = old_clock.speed, old_clock.loop
            if keep_time:
                clock.seek_time(old_clock.t)
                clock.playing = old_clock.playing
        self.clock = clock
        self.play.label, self.play.icon = (
            ("Pause", "player-pause") if clock.playing else ("Play", "player-play")
        )
        self.slider.max = max(run.n_frames - 1, 1)
        self.slider.disabled = run.n_frames < 2
        lo, hi = run.tension_range
        self.legend.content = (
            '<div style="font-size:0.8em;padding:0 0.5em">Rope tension (N)'
            f'<div style="height:0.9em;border-radius:3px;background:{colormap_css()}"></div>'
            '<div style="display:flex;justify-content:space-between">'
            f"<span>{lo:.4g}</span><span>{0.5 * (lo + hi):.4g}</span><span>{hi:.4g}</span>"
            "</div>slack: grey</div>"
        )
        s = run.summary
        model = html.escape(str(run.description.name))
        self.header.content = (
            f"**{html.escape(run.label)}**  \nmodel `{model}`, {run.geometry.n_links} links, "
            f"{run.geometry.n_ropes} ropes, {run.n_frames} frames"
            + (f", stride {run.stride}" if run.stride > 1 else "")
            + (f"  \n{html.escape(str(s.get('message')))}" if s.get("message") else "")
        )
        if first:
            self._on_camera("Reset")
            self._start_modes(run)
        self.show(self.clock.frame, force_plots=True)

    # ------------------------------------------------------------------ frames
    def show(self, frame: int, force_plots: bool = False) -> None:
        """Push frame ``frame`` of the run to this tab (one atomic group of messages)."""
        run, scene, clock = self.run, self.scene, self.clock
        if run is None or scene is None or clock is None:
            return
        t0 = time.perf_counter()
        with self.client.atomic():
            scene.show_frame(frame)
            self.slider.value = frame
            self._update_readout()
            if self.plots is not None:
                self.plots.update(frame, force=force_plots or not clock.playing)
            if self.follow:
                pos, look = follow_pose(run, frame, self.client.camera.fov)
                self.client.camera.position = pos  # then look_at: it keeps the position
                self.client.camera.look_at = look
        self.last_update_ms.append(1e3 * (time.perf_counter() - t0))

    def _update_readout(self) -> None:
        run, clock = self.run, self.clock
        if run is None or clock is None:
            return
        rate = clock.real_time_rate()
        rate_text = f"{rate:.2f}x" if rate is not None else ("-" if clock.playing else "paused")
        self.readout.content = (
            f"**t = {run.times[clock.frame]:.4f} s** of {run.times[-1]:.4f} s  \n"
            f"frame {clock.frame} / {run.n_frames - 1}, real-time rate {rate_text} "
            f"(set {clock.speed:g}x)"
        )

    def tick(self, wall_dt: float) -> None:
        """Called by the ticker thread; never blocks on a busy session."""
        if self.closed or not self.lock.acquire(blocking=False):
            return
        try:
            if self.busy:
                return
            if self.mode_frames is not None and self.animate.value:
                self.mode_phase = (self.mode_phase + wall_dt / modes_mod.SHOW_PERIOD_S) % 1.0
                self._show_mode_frame()
                return
            clock = self.clock
            if clock is None or not clock.playing:
                return
            changed = clock.advance(wall_dt)
            if changed:
                self.show(clock.frame)
            else:
                self._update_readout()
            if not clock.playing:  # reached the end without looping
                self.play.label, self.play.icon = "Play", "player-play"
                self.show(clock.frame, force_plots=True)
        finally:
            self.lock.release()

    # ------------------------------------------------------------------ playback GUI
    def _toggle_play(self) -> None:
        with self.lock:
            if self.clock is None:
                return
            if self.clock.playing:
                self.clock.pause()
                self.play.label, self.play.icon = "Play", "player-play"
                self.show(self.clock.frame, force_plots=True)
            else:
                self._stop_mode()
                self.clock.play()
                self.play.label, self.play.icon = "Pause", "player-pause"
                self._update_readout()

    def _step(self, n: int) -> None:
        with self.lock:
            if self.clock is None:
                return
            self._stop_mode()
            self.clock.step(n)
            self.play.label, self.play.icon = "Play", "player-play"
            self.show(self.clock.frame, force_plots=True)

    def _on_slider(self, event: Any) -> None:
        if event.client is None:  # our own assignment during playback
            return
        with self.lock:
            if self.clock is None:
                return
            self._stop_mode()
            self.clock.seek_frame(int(self.slider.value))
            self.show(self.clock.frame, force_plots=True)

    def _on_speed(self) -> None:
        with self.lock:
            if self.clock is not None:
                self.clock.speed = float(self.speed.value.rstrip("x"))
                self.clock.seek_time(self.clock.t)  # restart the rate window
                self._update_readout()

    def _on_loop(self) -> None:
        with self.lock:
            if self.clock is not None:
                self.clock.loop = bool(self.loop.value)

    def _on_axes(self) -> None:
        with self.lock:
            if self.scene is not None:
                self.scene.set_axes_visible(bool(self.show_axes.value))

    def _on_camera(self, which: str) -> None:
        run = self.run
        if run is None:
            return
        cam = self.client.camera
        if which == "Follow tip":
            self.follow = True
            frame = self.clock.frame if self.clock else 0
            pos, look = follow_pose(run, frame, cam.fov)
        else:
            self.follow = False
            pos, look = camera_pose(run, {"Side": "side", "Top": "top"}.get(which, "iso"), cam.fov)
        with self.client.atomic():
            cam.up_direction = (0.0, 0.0, 1.0)
            cam.position = pos  # position moves look_at along: set look_at after it
            cam.look_at = look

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
        labels = tuple(self.viewer.job_label(j) for j in jobs) or ("(no jobs yet)",)
        with self.lock:
            current = self.job_dropdown.value
            if tuple(self.job_dropdown.options) != labels:
                self.job_dropdown.options = labels
                keep = self.job_id and next(
                    (lb for lb, j in zip(labels, jobs, strict=True) if j["id"] == self.job_id), None
                )
                self.job_dropdown.value = keep or (current if current in labels else labels[0])
            if self.job_id is None:
                first = next((j for j in jobs if j["status"] in ("succeeded", "running")), None)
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

    # ------------------------------------------------------------------ modes
    def _start_modes(self, run: LoadedRun) -> None:
        self.mode, self.mode_frames, self.mode_list = None, None, []
        self.modes_status.content = "Mode shapes: computing ..."
        self.mode_dropdown.options = ("(computing)",)
        fut = run.modes()
        fut.add_done_callback(lambda f: self._modes_ready(run, f))

    def _modes_ready(self, run: LoadedRun, fut: Any) -> None:
        with self.lock:
            stale = run is not self.run and (
                self.run is None or self.run.description != run.description
            )
            if self.closed or stale:
                return
            exc = fut.exception()
            if exc is not None:
                self.modes_status.content = f"Mode shapes unavailable: {html.escape(str(exc))}"
                self.mode_dropdown.options = ("(none)",)
                return
            self.mode_list = fut.result()
            n_e = sum(m.variant == "elastic" for m in self.mode_list)
            self.modes_status.content = (
                f"{n_e} elastic and {len(self.mode_list) - n_e} rigid-connecting modes at the "
                "straight arm at rest; pick one to animate it (display period "
                f"{modes_mod.SHOW_PERIOD_S:g} s, whatever its frequency)."
            )
            self.mode_dropdown.options = tuple(m.label for m in self.mode_list)

    def _on_mode_selected(self, event: Any) -> None:
        with self.lock:
            mode = next((m for m in self.mode_list if m.label == self.mode_dropdown.value), None)
            if mode is None or self.run is None:
                return
            self.mode = mode
            self._compute_mode_frames()
            self._show_mode_info()
            if event.client is not None:
                if self.clock is not None and self.clock.playing:
                    self._toggle_play()
                self.animate.value = True  # callback: starts the animation

    def _compute_mode_frames(self) -> None:
        if self.mode is None or self.run is None:
            self.mode_frames = None
            return
        self.mode_frames = modes_mod.mode_frames(
            self.run.geometry, self.mode, np.radians(float(self.amplitude.value))
        )
        self._rest = modes_mod.frames_of(
            self.run.geometry, modes_mod.rest_configuration(self.run.geometry.n_links)[None]
        )

    def _show_mode_info(self) -> None:
        m = self.mode
        if m is None:
            self.mode_info.content = ""
            return
        rows = "".join(
            f"<tr><td style='white-space:nowrap'>group {g}</td><td style='width:100%'>"
            f"<div style='background:#4a78b4;height:0.8em;width:{100 * p:.0f}%'></div></td>"
            f"<td>{100 * p:.0f}%</td></tr>"
            for g, p in enumerate(m.participation)
        )
        period = f"{1e3 / m.frequency_hz:.4g} ms" if m.frequency_hz > 1e-6 else "-"
        self.mode_info.content = (
            f"**{m.variant} mode {m.number}**: **{m.frequency_hz:.5g} Hz** (period {period})"
            + ("  \nrigid-body mode: no group participation" if m.rigid_body else "")
            + f"\n\n<table style='width:100%;font-size:0.85em'>{rows}</table>"
        )

    def _on_amplitude(self) -> None:
        with self.lock:
            if self.mode is not None:
                self._compute_mode_frames()

    def _on_animate(self, event: Any) -> None:
        with self.lock:
            if self.animate.value and self.mode_frames is not None:
                if self.clock is not None and self.clock.playing:
                    self.clock.pause()
                    self.play.label, self.play.icon = "Play", "player-play"
                self.mode_phase = 0.0
                if self.follow:  # the mode is at the rest pose: a whole-arm view
                    self._on_camera("Reset")
                self._apply_ghost()
                self._show_mode_frame()
            elif not self.animate.value:
                self._leave_mode_view()

    def _apply_ghost(self) -> None:
        if self.scene is None:
            return
        if self.ghost.value and self.animate.value and self.mode_frames is not None:
            self.scene.show_ghost(self._rest.body_wxyz[0], self._rest.body_pos[0])
        else:
            self.scene.show_ghost(None, None)

    def _show_mode_frame(self) -> None:
        mf, scene = self.mode_frames, self.scene
        if mf is None or scene is None:
            return
        k = int(self.mode_phase * mf.body_pos.shape[0]) % mf.body_pos.shape[0]
        t0 = time.perf_counter()
        with self.client.atomic():
            scene.show_pose(mf.body_wxyz[k], mf.body_pos[k], mf.ball_pos[k], None, mf.segments[k])
        self.last_update_ms.append(1e3 * (time.perf_counter() - t0))

    def _stop_mode(self) -> None:
        if self.animate.value:
            self.animate.value = False  # callback: leaves the mode view

    def _leave_mode_view(self) -> None:
        if self.scene is not None:
            self.scene.show_ghost(None, None)
        if self.clock is not None:
            self.show(self.clock.frame, force_plots=True)

    # ------------------------------------------------------------------ exports
    def _export_html(self) -> None:
        from .export import export_html

        run = self.run
        if run is None:
            return
        self.export_status.content = "Writing the HTML playback ..."
        try:
            text = export_html(run)
        except Exception as exc:
            self.export_status.content = f"HTML export failed: {html.escape(str(exc))}"
            return
        self.client.send_file_download(
            f"{_stem(run.label)}.html", text.encode(), save_immediately=True
        )
        self.export_status.content = f"HTML playback: {len(text) / 1e6:.1f} MB"

    def _export_png(self) -> None:
        from .export import encode_png

        cam = self.client.camera
        h = max(64, min(int(cam.image_height or 720), 2160))
        w = max(64, min(int(cam.image_width or 960), 3840))
        try:
            img = self.client.get_render(h, w, transport_format="png", timeout=30.0)
        except Exception as exc:
            self.export_status.content = f"PNG export failed: {html.escape(str(exc))}"
            return
        stem = _stem(self.run.label if self.run else "view")
        self.client.send_file_download(f"{stem}.png", encode_png(img), save_immediately=True)
        self.export_status.content = f"PNG: {w} x {h}"

    def _export_gif(self) -> None:
        from .export import encode_gif

        run = self.run
        if run is None or self.clock is None:
            return
        n = int(self.gif_frames.value)
        fps = float(self.gif_fps.value)
        frames = np.unique(np.round(np.linspace(0, run.n_frames - 1, n)).astype(int))
        cam = self.client.camera
        h = max(64, min(int(cam.image_height or 480), 720))
        w = max(64, min(int(cam.image_width or 640), 960))
        scale = min(1.0, 640.0 / w)
        h, w = int(h * scale), int(w * scale)
        images = []
        with self.lock:
            self._stop_mode()
            self.clock.pause()
            self.play.label, self.play.icon = "Play", "player-play"
            self.busy = True
        try:
            for k, i in enumerate(frames):
                with self.lock:
                    self.clock.seek_frame(int(i))
                    self.show(int(i), force_plots=False)
                images.append(self.client.get_render(h, w, timeout=30.0))
                self.export_status.content = f"GIF: frame {k + 1} / {len(frames)}"
        except Exception as exc:
            self.export_status.content = f"GIF export failed: {html.escape(str(exc))}"
            return
        finally:
            self.busy = False
        data = encode_gif(images, fps)
        self.client.send_file_download(f"{_stem(run.label)}.gif", data, save_immediately=True)
        self.export_status.content = f"GIF: {len(images)} frames, {len(data) / 1e6:.1f} MB"

    # ------------------------------------------------------------------ misc
    def _notify(self, title: str, body: str, color: str | None = None) -> None:
        with contextlib.suppress(Exception):  # the tab may have gone
            self.client.add_notification(title, body, auto_close_seconds=8.0, color=color)

    def close(self) -> None:
        with self.lock:
            self.closed = True


@contextlib.contextmanager
def _quiet(on: bool = True) -> Iterator[None]:
    """Silence ``rich`` (Viser's console output) inside the block."""
    import rich

    console = rich.get_console()
    old = console.quiet
    console.quiet = on or old
    try:
        yield
    finally:
        console.quiet = old


def _stem(label: str) -> str:
    stem = Path(label).stem or "ropearm"
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in stem)[:80]


class Viewer:
    """The viewer's server: sessions, run cache, ticker and job poller."""

    def __init__(
        self,
        source: JobSource,
        *,
        host: str = "127.0.0.1",
        port: int = 8080,
        label: str | None = None,
        verbose: bool = False,
    ) -> None:
        import viser

        self.source = source
        self.multi_job = not isinstance(source, FileSource | MemorySource) or (
            len(source.list_jobs()) > 1
        )
        self._lock = threading.Lock()
        self._runs: collections.OrderedDict[str, tuple[SimulationResult, LoadedRun]] = (
            collections.OrderedDict()
        )
        self.sessions: dict[int, Session] = {}
        self.jobs: list[dict[str, Any]] = self._list_jobs()
        self.verbose = verbose
        with _quiet(not verbose):  # Viser's URL panel: the CLI prints its own line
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

    def load_run(self, job_id: str) -> LoadedRun | None:
        """The loaded run of a job (cached per result object), or None if it has none."""
        res = self.source.load(job_id)
        if res is None:
            return None
        with self._lock:
            hit = self._runs.get(job_id)
            if hit is not None and hit[0] is res:
                self._runs.move_to_end(job_id)
                return hit[1]
        job = self.job(job_id)
        complete = not res.metadata.get("partial") and (
            job is None or job.get("status") in FINISHED
        )
        label = (job or {}).get("label") or job_id
        if isinstance(self.source, FileSource):
            label = self.source.path.name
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
            first = next((j for j in jobs if j["status"] in ("succeeded", "running")), None)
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
        return f"http://{self.host}:{self.port}/"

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
        with _quiet(not self.verbose):  # "(viser) Server stopped"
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


def check_bindable(host: str, port: int, names: tuple[str, str] = ("host", "port")) -> None:
    """Raise :class:`ValueError` naming ``host`` or ``port`` if a server cannot listen on
    ``host:port`` (Viser would wait forever on an address of another machine, and would
    silently move to the next port when this one is taken)."""
    import errno
    import socket

    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)
    except (socket.gaierror, UnicodeError) as exc:
        raise ValueError(f"{names[0]}: cannot resolve {host!r}: {exc}") from None
    family, kind, proto, _, addr = infos[0]
    with socket.socket(family, kind, proto) as sock:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            sock.bind(addr)
        except OSError as exc:
            if exc.errno == errno.EADDRINUSE:
                raise ValueError(f"{names[1]}: {host}:{port} is already in use") from None
            raise ValueError(
                f"{names[0]}: cannot listen on {host}:{port}: {exc.strerror}"
            ) from None


def start_viewer(
    source: JobSource | SimulationResult | str | Path,
    *,
    host: str = "127.0.0.1",
    port: int = 8080,
    label: str | None = "ropearm",
    verbose: bool = False,
) -> ViewerHandle:
    """Start the viewer in background threads and return at once.

    ``source``: a :class:`~ropearm.web.sources.JobSource` (for example the service's job
    store wrapped in :class:`~ropearm.web.sources.StoreJobSource`), a result file path or a
    :class:`~ropearm.SimulationResult`. Binds ``host`` (loopback by default) and ``port``
    (``port=0``: any free one, see ``handle.port``); an address that cannot be bound is a
    :class:`ValueError` naming ``host`` or ``port``.
    """
    check_bindable(host, port)
    if isinstance(source, SimulationResult):
        source = MemorySource({"result": source})
    elif isinstance(source, str | Path):
        source = FileSource(source)
    elif not isinstance(source, JobSource):
        raise TypeError(
            "source: must be a JobSource (list_jobs, load), a SimulationResult or a path"
        )
    return ViewerHandle(Viewer(source, host=host, port=port, label=label, verbose=verbose))
