"""The Modes tab: the natural modes of the run's model (:mod:`ropearm.web.modes`), one
animated at a time with an amplitude (deg) and a ghost of the rest shape."""

from __future__ import annotations

import html
from typing import Any

import numpy as np

from ropearm.enums import VARIANTS

from . import modes as modes_mod
from .run import LoadedRun
from .tab import TabHost


def mode_info(m: modes_mod.Mode) -> str:
    """Markdown (with an HTML table) of a mode: frequency (Hz), period (ms) and the
    participation of every group."""
    rows = "".join(
        f"<tr><td style='white-space:nowrap'>group {g}</td><td style='width:100%'>"
        f"<div style='background:#4a78b4;height:0.8em;width:{100 * p:.0f}%'></div></td>"
        f"<td>{100 * p:.0f}%</td></tr>"
        for g, p in enumerate(m.participation)
    )
    period = f"{1e3 / m.frequency_hz:.4g} ms" if m.frequency_hz > 1e-6 else "-"
    return (
        f"**{m.variant} mode {m.number}**: **{m.frequency_hz:.5g} Hz** (period {period})"
        + ("  \nrigid-body mode: no group participation" if m.rigid_body else "")
        + f"\n\n<table style='width:100%;font-size:0.85em'>{rows}</table>"
    )


SS_FORMATS = (".mat", ".npz", ".json")


def state_space_file(description: Any, variant: str, suffix: str) -> bytes:
    """The linearization (:func:`ropearm.linearize`) of ``description`` as ``variant`` at the
    straight arm at rest, as the bytes of a ``suffix`` file (.mat, .npz or .json)."""
    import tempfile
    from pathlib import Path

    import ropearm

    ss = ropearm.linearize(ropearm.Model(description, variant=variant))
    with tempfile.TemporaryDirectory() as tmp:
        path = ss.save(Path(tmp) / f"state_space{suffix}")
        return path.read_bytes()


class ModesTab:
    """The widgets of the Modes tab, the selected mode and its animation phase."""

    def __init__(self, host: TabHost, tab: Any) -> None:
        self.host = host
        self.mode: modes_mod.Mode | None = None
        self.mode_frames: modes_mod.ModeFrames | None = None
        self.mode_list: list[modes_mod.Mode] = []
        self.phase = 0.0  # of the display period, in [0, 1)
        self._rest: modes_mod.ModeFrames | None = None
        gui = host.client.gui
        with tab:
            self.status = gui.add_markdown("Mode shapes: computing ...")
            self.dropdown = gui.add_dropdown("Mode", ("(computing)",))
            self.dropdown.on_update(self._on_mode_selected)
            self.amplitude = gui.add_slider(
                "Amplitude (deg)", min=0.5, max=20.0, step=0.5, initial_value=3.0
            )
            self.amplitude.on_update(lambda _e: self._on_amplitude())
            self.animate = gui.add_checkbox("Animate mode", initial_value=False)
            self.animate.on_update(self._on_animate)
            self.ghost = gui.add_checkbox("Ghost of the rest shape", initial_value=True)
            self.ghost.on_update(lambda _e: self._apply_ghost())
            self.info = gui.add_markdown("")
            gui.add_markdown(
                "**State space** (A, B, C, D at the straight arm at rest, exact, with the "
                "names and units of every state, input and output)"
            )
            self.ss_variant = gui.add_dropdown("Variant", VARIANTS, initial_value="elastic")
            self.ss_format = gui.add_dropdown("Format", SS_FORMATS, initial_value=".mat")
            button = gui.add_button("Download state space", icon="download")
            button.on_click(lambda _e: self._download_state_space())
            self.ss_status = gui.add_markdown("")

    # ------------------------------------------------------------------ from the session
    def model_loaded(self, run: LoadedRun) -> None:
        """A run of a new model is shown: compute its modes in the background."""
        self.mode, self.mode_frames, self.mode_list = None, None, []
        self.status.content = "Mode shapes: computing ..."
        self.dropdown.options = ("(computing)",)
        fut = run.modes()
        fut.add_done_callback(lambda f: self._modes_ready(run, f))

    def _download_state_space(self) -> None:
        run = self.host.run
        if run is None:
            return
        variant, suffix = str(self.ss_variant.value), str(self.ss_format.value)
        self.ss_status.content = f"Linearizing the {variant} model ..."
        try:
            data = state_space_file(run.description, variant, suffix)
        except Exception as exc:  # shown in the GUI, never raised into Viser
            self.ss_status.content = f"State space failed: {html.escape(str(exc))}"
            return
        name = f"{run.description.name}-{variant}-state-space{suffix}"
        self.host.client.send_file_download(name, data, save_immediately=True)
        self.ss_status.content = f"State space: {name}, {len(data) / 1e3:.0f} kB"

    @property
    def animating(self) -> bool:
        """Whether a mode is being animated (instead of the run)."""
        return self.mode_frames is not None and bool(self.animate.value)

    def tick(self, wall_dt: float) -> bool:
        """Advance the animation by ``wall_dt`` (s of wall time); False when not animating.
        Under ``host.lock``."""
        if not self.animating:
            return False
        self.phase = (self.phase + wall_dt / modes_mod.SHOW_PERIOD_S) % 1.0
        self._show_mode_frame()
        return True

    def stop(self) -> None:
        """Leave the animation (its checkbox's callback goes back to the run's frame)."""
        if self.animate.value:
            self.animate.value = False

    # ------------------------------------------------------------------ internals
    def _modes_ready(self, run: LoadedRun, fut: Any) -> None:
        host = self.host
        with host.lock:
            stale = run is not host.run and (
                host.run is None or host.run.description != run.description
            )
            if host.closed or stale:
                return
            exc = fut.exception()
            if exc is not None:
                self.status.content = f"Mode shapes unavailable: {html.escape(str(exc))}"
                self.dropdown.options = ("(none)",)
                return
            self.mode_list = fut.result()
            n_e = sum(m.variant == "elastic" for m in self.mode_list)
            self.status.content = (
                f"{n_e} elastic and {len(self.mode_list) - n_e} rigid-connecting modes at the "
                "straight arm at rest; pick one to animate it (display period "
                f"{modes_mod.SHOW_PERIOD_S:g} s, whatever its frequency)."
            )
            self.dropdown.options = tuple(m.label for m in self.mode_list)

    def _on_mode_selected(self, event: Any) -> None:
        host = self.host
        with host.lock:
            mode = next((m for m in self.mode_list if m.label == self.dropdown.value), None)
            if mode is None or host.run is None:
                return
            self.mode = mode
            self._compute_mode_frames()
            self.info.content = mode_info(mode)
            if event.client is not None:
                if host.clock is not None and host.clock.playing:
                    host.pause(refresh=True)
                self.animate.value = True  # callback: starts the animation

    def _compute_mode_frames(self) -> None:
        run = self.host.run
        if self.mode is None or run is None:
            self.mode_frames = None
            return
        self.mode_frames = modes_mod.mode_frames(
            run.geometry, self.mode, np.radians(float(self.amplitude.value))
        )
        self._rest = modes_mod.frames_of(
            run.geometry, modes_mod.rest_configuration(run.geometry.n_links)[None]
        )

    def _on_amplitude(self) -> None:
        with self.host.lock:
            if self.mode is not None:
                self._compute_mode_frames()

    def _on_animate(self, event: Any) -> None:
        host = self.host
        with host.lock:
            if self.animate.value and self.mode_frames is not None:
                if host.clock is not None and host.clock.playing:
                    host.pause()
                self.phase = 0.0
                if host.following:  # the mode is at the rest pose: a whole-arm view
                    host.set_camera("Reset")
                self._apply_ghost()
                self._show_mode_frame()
            elif not self.animate.value:
                self._leave_mode_view()

    def _apply_ghost(self) -> None:
        scene = self.host.scene
        if scene is None:
            return
        if self.ghost.value and self.animating and self._rest is not None:
            scene.show_ghost(self._rest.body_wxyz[0], self._rest.body_pos[0])
        else:
            scene.show_ghost(None, None)

    def _show_mode_frame(self) -> None:
        mf, scene = self.mode_frames, self.host.scene
        if mf is None or scene is None:
            return
        k = int(self.phase * mf.body_pos.shape[0]) % mf.body_pos.shape[0]
        with self.host.frame_update():
            scene.show_pose(mf.body_wxyz[k], mf.body_pos[k], mf.ball_pos[k], None, mf.segments[k])

    def _leave_mode_view(self) -> None:
        host = self.host
        if host.scene is not None:
            host.scene.show_ghost(None, None)
        if host.clock is not None:
            host.show(host.clock.frame, force_plots=True)
