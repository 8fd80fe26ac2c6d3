"""The Playback tab: play / pause, step, the timeline, speed, loop, camera presets, body
frames, the time readout and the rope-tension legend."""

from __future__ import annotations

from typing import Any

from .playback import SPEEDS
from .run import LoadedRun, colormap_css
from .tab import TabHost

CAMERA_BUTTONS = ("Side", "Top", "Follow tip", "Reset")


def speed_label(speed: float) -> str:
    """The dropdown label of a playback speed (x real time), for example ``"0.25x"``."""
    return f"{speed:g}x"


def tension_legend(run: LoadedRun) -> str:
    """HTML of the colour bar of the rope tensions (N) over the run's range."""
    lo, hi = run.tension_range
    return (
        '<div style="font-size:0.8em;padding:0 0.5em">Rope tension (N)'
        f'<div style="height:0.9em;border-radius:3px;background:{colormap_css()}"></div>'
        '<div style="display:flex;justify-content:space-between">'
        f"<span>{lo:.4g}</span><span>{0.5 * (lo + hi):.4g}</span><span>{hi:.4g}</span>"
        "</div>slack: grey</div>"
    )


class PlaybackTab:
    """The widgets of the Playback tab and their callbacks; drives ``host.clock``."""

    def __init__(self, host: TabHost, tab: Any) -> None:
        self.host = host
        gui = host.client.gui
        with tab:
            self.readout = gui.add_markdown("t = -")
            self.play = gui.add_button("Play", icon="player-play")
            self.play.on_click(lambda _e: self.toggle_play())
            self.stepper = gui.add_button_group("Step", ("-1 frame", "+1 frame"))
            self.stepper.on_click(lambda e: self.step(-1 if e.target.value == "-1 frame" else 1))
            self.slider = gui.add_slider("Frame", min=0, max=1, step=1, initial_value=0)
            self.slider.on_update(self._on_slider)
            self.speed = gui.add_dropdown(
                "Speed", tuple(speed_label(s) for s in SPEEDS), initial_value="1x"
            )
            self.speed.on_update(lambda _e: self._on_speed())
            self.loop = gui.add_checkbox("Loop", initial_value=True)
            self.loop.on_update(lambda _e: self._on_loop())
            self.camera = gui.add_button_group("Camera", CAMERA_BUTTONS)
            self.camera.on_click(lambda e: host.set_camera(e.target.value))
            self.show_axes = gui.add_checkbox("Body frames", initial_value=True)
            self.show_axes.on_update(lambda _e: self._on_axes())
            self.legend = gui.add_html("")

    # ------------------------------------------------------------------ from the session
    def run_loaded(self, run: LoadedRun) -> None:
        """A run (or a new version of it) is shown with ``host.clock``: timeline, button
        and legend follow it."""
        clock = self.host.clock
        self.set_playing(clock is not None and clock.playing)
        self.slider.max = max(run.n_frames - 1, 1)
        self.slider.disabled = run.n_frames < 2
        self.legend.content = tension_legend(run)

    def cleared(self) -> None:
        """No run is shown any more."""
        self.readout.content = "t = -"

    def frame_shown(self, frame: int) -> None:
        """Inside the session's frame update: move the timeline and the readout."""
        self.slider.value = frame
        self.update_readout()

    def update_readout(self) -> None:
        """Simulated time (s), frame and measured real-time rate of the playback."""
        run, clock = self.host.run, self.host.clock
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
        """Advance a playing clock by ``wall_dt`` (s of wall time); under ``host.lock``."""
        host, clock = self.host, self.host.clock
        if clock is None or not clock.playing:
            return
        if clock.advance(wall_dt):
            host.show(clock.frame)
        else:
            self.update_readout()
        if not clock.playing:  # reached the end without looping
            self.set_playing(False)
            host.show(clock.frame, force_plots=True)

    def set_playing(self, playing: bool) -> None:
        """The Play / Pause button's label and icon."""
        self.play.label, self.play.icon = (
            ("Pause", "player-pause") if playing else ("Play", "player-play")
        )

    def pause(self, refresh: bool = False) -> None:
        """Pause the clock; with ``refresh``, redraw its frame with every plot."""
        clock = self.host.clock
        if clock is None:
            return
        clock.pause()
        self.set_playing(False)
        if refresh:
            self.host.show(clock.frame, force_plots=True)

    # ------------------------------------------------------------------ callbacks
    def toggle_play(self) -> None:
        """The Play / Pause button."""
        host = self.host
        with host.lock:
            if host.clock is None:
                return
            if host.clock.playing:
                self.pause(refresh=True)
            else:
                host.stop_mode()
                host.clock.play()
                self.set_playing(True)
                self.update_readout()

    def step(self, n: int) -> None:
        """Move ``n`` frames (negative: back) and pause."""
        host = self.host
        with host.lock:
            if host.clock is None:
                return
            host.stop_mode()
            host.clock.step(n)
            self.set_playing(False)
            host.show(host.clock.frame, force_plots=True)

    def _on_slider(self, event: Any) -> None:
        if event.client is None:  # our own assignment during playback
            return
        host = self.host
        with host.lock:
            if host.clock is None:
                return
            host.stop_mode()
            host.clock.seek_frame(int(self.slider.value))
            host.show(host.clock.frame, force_plots=True)

    def _on_speed(self) -> None:
        with self.host.lock:
            clock = self.host.clock
            if clock is not None:
                clock.speed = float(self.speed.value.rstrip("x"))
                clock.seek_time(clock.t)  # restart the rate window
                self.update_readout()

    def _on_loop(self) -> None:
        with self.host.lock:
            if self.host.clock is not None:
                self.host.clock.loop = bool(self.loop.value)

    def _on_axes(self) -> None:
        with self.host.lock:
            if self.host.scene is not None:
                self.host.scene.set_axes_visible(bool(self.show_axes.value))
