"""The Export tab: download a standalone HTML playback (:func:`ropearm.web.export.export_html`),
a PNG of the current view or an animated GIF of the playback, both rendered by the browser
(``client.get_render``). For a plan, every export shows both arms (the HTML with the naive
arm as the overlaid ghost; PNG and GIF as the browser draws them)."""

from __future__ import annotations

import html
from pathlib import Path
from typing import Any

import numpy as np

from .tab import TabHost

PNG_MAX = (3840, 2160)  # width, height (pixels)
GIF_MAX = (960, 720)
GIF_WIDTH = 640.0  # GIF frames are scaled down to this width (pixels)


def file_stem(label: str) -> str:
    """A safe file name stem (at most 80 characters) for the downloads of run ``label``."""
    stem = Path(label).stem or "ropearm"
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in stem)[:80]


def _render_size(camera: Any, default: tuple[int, int], limit: tuple[int, int]) -> tuple[int, int]:
    """(height, width) in pixels of the browser's view, within [64, limit]."""
    h = max(64, min(int(camera.image_height or default[1]), limit[1]))
    w = max(64, min(int(camera.image_width or default[0]), limit[0]))
    return h, w


class ExportTab:
    """The widgets of the Export tab and the three downloads."""

    def __init__(self, host: TabHost, tab: Any) -> None:
        self.host = host
        gui = host.client.gui
        with tab:
            gui.add_markdown(
                "Standalone HTML playback (works offline), a PNG of this view, or an "
                "animated GIF of the playback rendered by this browser."
            )
            self.gif_frames = gui.add_slider("GIF frames", min=5, max=120, step=1, initial_value=30)
            self.gif_fps = gui.add_slider("GIF fps", min=2, max=30, step=1, initial_value=10)
            b = gui.add_button("Download HTML playback", icon="file-code")
            b.on_click(lambda _e: self.export_html())
            b = gui.add_button("Download PNG of this view", icon="photo")
            b.on_click(lambda _e: self.export_png())
            b = gui.add_button("Download GIF of the playback", icon="movie")
            b.on_click(lambda _e: self.export_gif())
            self.status = gui.add_markdown("")

    def export_html(self) -> None:
        """Download the run as a standalone HTML playback."""
        from .export import export_html

        run = self.host.run
        if run is None:
            return
        self.status.content = "Writing the HTML playback ..."
        try:
            text = export_html(run, ghost=self.host.naive)
        except Exception as exc:
            self.status.content = f"HTML export failed: {html.escape(str(exc))}"
            return
        self.host.client.send_file_download(
            f"{file_stem(run.label)}.html", text.encode(), save_immediately=True
        )
        self.status.content = f"HTML playback: {len(text) / 1e6:.1f} MB"

    def export_png(self) -> None:
        """Download a PNG of the browser's current view (its size, at most 3840 x 2160)."""
        from .export import encode_png

        client = self.host.client
        h, w = _render_size(client.camera, (960, 720), PNG_MAX)
        try:
            img = client.get_render(h, w, transport_format="png", timeout=30.0)
        except Exception as exc:
            self.status.content = f"PNG export failed: {html.escape(str(exc))}"
            return
        run = self.host.run
        stem = file_stem(run.label if run else "view")
        client.send_file_download(f"{stem}.png", encode_png(img), save_immediately=True)
        self.status.content = f"PNG: {w} x {h}"

    def export_gif(self) -> None:
        """Download a GIF of the playback: ``GIF frames`` frames evenly over the run, each
        rendered by the browser (at most 640 pixels wide), at ``GIF fps``."""
        from .export import encode_gif

        host = self.host
        run, client = host.run, host.client
        if run is None or host.clock is None:
            return
        n = int(self.gif_frames.value)
        fps = float(self.gif_fps.value)
        frames = np.unique(np.round(np.linspace(0, run.n_frames - 1, n)).astype(int))
        h, w = _render_size(client.camera, (640, 480), GIF_MAX)
        scale = min(1.0, GIF_WIDTH / w)
        h, w = int(h * scale), int(w * scale)
        images = []
        with host.lock:
            host.stop_mode()
            host.pause()
            host.busy = True
        try:
            for k, i in enumerate(frames):
                with host.lock:
                    host.clock.seek_frame(int(i))
                    host.show(int(i), force_plots=False)
                images.append(client.get_render(h, w, timeout=30.0))
                self.status.content = f"GIF: frame {k + 1} / {len(frames)}"
        except Exception as exc:
            self.status.content = f"GIF export failed: {html.escape(str(exc))}"
            return
        finally:
            host.busy = False
        data = encode_gif(images, fps)
        client.send_file_download(f"{file_stem(run.label)}.gif", data, save_immediately=True)
        self.status.content = f"GIF: {len(images)} frames, {len(data) / 1e6:.1f} MB"
