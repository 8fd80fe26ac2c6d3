"""Exports: a standalone HTML playback, a PNG frame, an animated GIF.

* **HTML** (:func:`export_html`): the run's frames recorded with Viser's scene serializer
  and embedded into Viser's client build (one self-contained file: the client's JavaScript,
  the recording as base64; nothing is fetched from the network). It plays in any browser,
  offline, with Viser's playback bar (play/pause, timeline, speed).
* **PNG / GIF from the command line** (:func:`export_png`, :func:`export_gif`): rendered
  with matplotlib (Agg, no display, no browser): platform box, links, joints, tip and the
  ropes coloured by tension with a colour bar. This keeps the CLI exports independent of a
  browser (none is needed on a headless machine) at the cost of a simpler look than the
  WebGL view; GIFs are written by Pillow (a matplotlib dependency).
* **PNG / GIF from the GUI**: rendered by the user's browser (``client.get_render``), see
  :class:`ropearm.web.export_tab.ExportTab`; :func:`encode_png` and :func:`encode_gif` encode
  them.

Every export checks its arguments (frame rate, speed, frame count, size, time, the output
path) before it renders anything or starts the private server of the HTML recording.

Every export takes an optional ``ghost``: a second run drawn translucent magenta at the
frame of the same simulated time, beside the first (for a plan, its naive replay beside the
plan's replay, as in the viewer's default "side by side" layout,
:mod:`ropearm.web.plan_scene`; ``ropearm view PLAN_DIR --export-...`` does this).

MP4 is not offered: it needs an ffmpeg binary, which ropearm does not depend on.
"""

from __future__ import annotations

import io
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .camera import pose_around
from .console import quiet
from .run import LoadedRun

HTML_FPS = 30.0
HTML_MAX_FRAMES = 900
GIF_FPS = 15.0
GIF_MAX_FRAMES = 150
SIZE_RANGE = (64, 4096)  # pixels, width and height of a PNG / GIF


# ---------------------------------------------------------------------- arguments
def _positive(value: object, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not value > 0:
        raise ValueError(f"{name}: must be a positive number, got {value!r}")
    if not math.isfinite(value):
        raise ValueError(f"{name}: must be finite, got {value!r}")
    return float(value)


def check_playback(fps: object, speed: object, max_frames: object) -> None:
    """Raise :class:`ValueError` naming ``fps`` (frames per second of playback), ``speed``
    (x real time) or ``max_frames`` (an integer >= 2) if it is out of range."""
    _positive(fps, "fps")
    _positive(speed, "speed")
    if isinstance(max_frames, bool) or not isinstance(max_frames, int) or max_frames < 2:
        raise ValueError(f"max_frames: must be an integer >= 2, got {max_frames!r}")


def check_size(size: object) -> tuple[int, int]:
    """``size`` (width, height in pixels, each in [64, 4096]) as ints, else a
    :class:`ValueError` naming ``size``."""
    lo, hi = SIZE_RANGE
    try:
        w, h = size
        ok = all(not isinstance(v, bool) and int(v) == v and lo <= v <= hi for v in (w, h))
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise ValueError(f"size: must be (width, height) in pixels in [{lo}, {hi}], got {size!r}")
    return int(w), int(h)


def check_out_path(path: str | Path, what: str = "path") -> Path:
    """``path`` as a :class:`~pathlib.Path` if a file can be written there (its directory
    exists, it is not a directory), else a :class:`ValueError` naming ``what``."""
    p = Path(path)
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise ValueError(f"{what}: directory {str(parent)!r} does not exist")
    if p.is_dir():
        raise ValueError(f"{what}: {str(path)!r} is a directory")
    return p


def playback_frames(run: LoadedRun, fps: float, speed: float, max_frames: int) -> np.ndarray:
    """Frame indices sampled at ``fps`` over the run played at ``speed`` (at most
    ``max_frames``; a longer playback is sampled more coarsely)."""
    if run.n_frames < 2 or run.duration <= 0:
        return np.zeros(1, dtype=int)
    n = int(np.floor(run.duration / speed * fps)) + 1
    n = max(2, min(n, max_frames))
    ts = run.times[0] + np.linspace(0.0, run.duration, n)
    return np.array([run.frame_at(t) for t in ts], dtype=int)


def export_html(
    run: LoadedRun,
    path: str | Path | None = None,
    *,
    fps: float = HTML_FPS,
    speed: float = 1.0,
    max_frames: int = HTML_MAX_FRAMES,
    ghost: LoadedRun | None = None,
) -> str:
    """A standalone HTML playback of ``run`` at ``speed`` x real time (``fps`` frames per
    second of playback, at most ``max_frames``), with ``ghost`` (module docstring); written
    to ``path`` if given. The arguments are checked (:class:`ValueError` naming one) before
    the recording server starts."""
    check_playback(fps, speed, max_frames)
    out = None if path is None else check_out_path(path)
    import viser

    from .plan_scene import NaiveArm
    from .scene import ArmScene, add_reference

    frames = playback_frames(run, fps, speed, max_frames)
    step_s = run.duration / speed / max(len(frames) - 1, 1)
    with quiet():  # no URL panel: nobody connects to this server
        server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        server.gui.configure_theme(show_share_button=False)
        scene = ArmScene(server.scene, run)
        second = NaiveArm(server.scene, ghost, run) if ghost is not None else None
        add_reference(server.scene, run)
        centre, radius = run.centre_and_radius()
        if second is not None:  # side by side: frame both
            centre, radius = second.framing(centre, radius)
        pos, look = pose_around(centre, radius, "iso", np.radians(75.0))
        server.initial_camera.position = tuple(float(v) for v in pos)
        server.initial_camera.look_at = tuple(float(v) for v in look)
        serializer = server.get_scene_serializer()
        for k, i in enumerate(frames):
            if k:
                serializer.insert_sleep(step_s)
            with server.atomic():
                scene.show_frame(int(i))
                if second is not None:
                    second.show_frame(ghost.frame_at(float(run.times[i])))
        text = serializer.as_html()
    finally:
        with quiet():  # "(viser) Server stopped"
            server.stop()
    if out is not None:
        out.write_text(text, encoding="utf-8")
    return text


# ---------------------------------------------------------------------- encoding
def encode_png(image: np.ndarray) -> bytes:
    """PNG bytes of an (H, W, 3|4) uint8 image."""
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(np.asarray(image, dtype=np.uint8)).save(buf, format="PNG")
    return buf.getvalue()


def encode_gif(images: Sequence[np.ndarray], fps: float) -> bytes:
    """An animated, looping GIF of (H, W, 3|4) uint8 images at ``fps``."""
    from PIL import Image

    frames = [Image.fromarray(np.asarray(im, dtype=np.uint8)[..., :3]) for im in images]
    pal = [f.convert("P", palette=Image.Palette.ADAPTIVE, colors=255) for f in frames]
    buf = io.BytesIO()
    pal[0].save(
        buf,
        format="GIF",
        save_all=True,
        append_images=pal[1:],
        duration=max(20, round(1000.0 / fps)),
        loop=0,
        disposal=1,
    )
    return buf.getvalue()


# ---------------------------------------------------------------------- matplotlib
class MatplotlibRenderer:
    """An offscreen (Agg) 3D drawing of a run, redrawn per frame (for PNG and GIF); with
    ``ghost``, that run's links and joints too, translucent magenta, beside it (along x by
    :func:`~ropearm.web.plan_scene.side_offset`)."""

    def __init__(
        self,
        run: LoadedRun,
        size: tuple[int, int] = (960, 720),
        ghost: LoadedRun | None = None,
    ) -> None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.cm import ScalarMappable
        from matplotlib.colors import Normalize
        from matplotlib.figure import Figure
        from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection

        from .plan_scene import NAIVE_RGB, side_offset
        from .scene import GROUP_RGB, box_mesh

        self.run = run
        self.ghost = ghost
        self.ghost_offset = side_offset(run, ghost) if ghost is not None else np.zeros(3)
        dpi = 100
        self.fig = Figure(figsize=(size[0] / dpi, size[1] / dpi), dpi=dpi)
        self.canvas = FigureCanvasAgg(self.fig)
        ax = self.fig.add_subplot(projection="3d")
        self.ax = ax
        geom = run.geometry
        lo = np.minimum(run.bounds[0], run.platform_bounds[0] - 0.5 * geom.platform_box)
        hi = np.maximum(run.bounds[1], run.platform_bounds[1] + 0.5 * geom.platform_box)
        if ghost is not None:
            g_lo, g_hi = (b + self.ghost_offset for b in ghost.bounds)
            lo, hi = np.minimum(lo, g_lo), np.maximum(hi, g_hi)
        centre, radius = 0.5 * (lo + hi), 0.5 * float(np.max(hi - lo))
        for set_lim, c in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), centre, strict=True):
            set_lim(c - radius, c + radius)
        ax.set_box_aspect((1, 1, 1))
        ax.view_init(elev=22, azim=-50)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_zlabel("z (m)")
        ax.computed_zorder = False  # platform, then links, then ropes and joints on top
        v, _ = box_mesh(geom.platform_box, geom.platform_com)
        self._box_local = v  # 6 faces x 4 corners, in order
        seg0 = np.zeros((1, 2, 3))
        self.platform = Poly3DCollection(
            v.reshape(6, 4, 3),
            zorder=1,
            facecolor=(0.62, 0.64, 0.68, 0.35),
            edgecolor=(0.3, 0.3, 0.3, 0.6),
            linewidth=0.5,
        )
        ax.add_collection3d(self.platform, autolim=False)
        link_rgb = GROUP_RGB[geom.link_group % len(GROUP_RGB)] / 255.0
        self.links = Line3DCollection(
            np.repeat(seg0, geom.n_links, 0), colors=link_rgb, linewidths=4.0, zorder=2
        )
        ax.add_collection3d(self.links, autolim=False)
        lo, hi = run.tension_range
        self.ropes = Line3DCollection(seg0, linewidths=1.0, zorder=3)
        ax.add_collection3d(self.ropes, autolim=False)
        (self.joints,) = ax.plot([], [], [], "o", color="0.25", markersize=2.5, zorder=4)
        (self.tip,) = ax.plot([], [], [], "o", color="tab:red", markersize=5, zorder=5)
        self.ghost_links = self.ghost_joints = None
        if ghost is not None:
            tint = (*(np.array(NAIVE_RGB) / 255.0), 0.55)
            self.ghost_links = Line3DCollection(seg0, colors=[tint], linewidths=4.0, zorder=2)
            ax.add_collection3d(self.ghost_links, autolim=False)
            (self.ghost_joints,) = ax.plot(
                [], [], [], "o", color=tint, markersize=3, zorder=4, label="naive"
            )
        mappable = ScalarMappable(norm=Normalize(lo, hi), cmap="viridis")
        self.fig.colorbar(mappable, ax=ax, shrink=0.6, pad=0.1, label="rope tension (N)")
        self.title = ax.set_title("")

    def draw(self, frame: int) -> np.ndarray:
        """The RGB image (H, W, 3) uint8 of ``frame``."""
        from .kinematics import quat_to_matrix_batch

        run = self.run
        pos = run.body_pos[frame].astype(float)
        rot0 = quat_to_matrix_batch(run.body_wxyz[frame, 0].astype(float))
        box = self._box_local @ rot0.T + pos[0]
        self.platform.set_verts(box.reshape(6, 4, 3))
        ends = np.concatenate([pos[1:], run.ball_pos[frame, -1:].astype(float)])
        self.links.set_segments(np.stack([ends[:-1], ends[1:]], axis=1))
        if run.segments.shape[1]:
            self.ropes.set_segments(run.segments[frame].astype(float))
            self.ropes.set_color(run.segment_rgb[frame, :, 0] / 255.0)
        j = pos[1:]
        self.joints.set_data_3d(j[:, 0], j[:, 1], j[:, 2])
        tip = run.ball_pos[frame, -1].astype(float)
        self.tip.set_data_3d([tip[0]], [tip[1]], [tip[2]])
        title = f"{run.label}   t = {run.times[frame]:.4f} s"
        if self.ghost is not None:
            g = self.ghost.frame_at(float(run.times[frame]))
            ghost_pts = [self.ghost.body_pos[g, 1:], self.ghost.ball_pos[g, -1:]]
            ends = np.concatenate(ghost_pts).astype(float) + self.ghost_offset
            self.ghost_links.set_segments(np.stack([ends[:-1], ends[1:]], axis=1))
            self.ghost_joints.set_data_3d(ends[:, 0], ends[:, 1], ends[:, 2])
            title += "\n(magenta, beside it: the naive schedule)"
        self.title.set_text(title)
        self.canvas.draw()
        return np.asarray(self.canvas.buffer_rgba())[..., :3].copy()


def export_png(
    run: LoadedRun,
    path: str | Path,
    *,
    t: float | None = None,
    size: tuple[int, int] = (960, 720),
    ghost: LoadedRun | None = None,
) -> Path:
    """A PNG of the run at simulated time ``t`` (s; default: the last frame), ``size``
    (width, height) in pixels, with ``ghost`` (module docstring)."""
    if t is not None and (isinstance(t, bool) or not isinstance(t, int | float)):
        raise ValueError(f"t: must be a time in s or None, got {t!r}")
    if t is not None and not math.isfinite(t):
        raise ValueError(f"t: must be finite, got {t!r}")
    size = check_size(size)
    path = check_out_path(path)
    frame = run.n_frames - 1 if t is None else run.frame_at(t)
    image = MatplotlibRenderer(run, size, ghost).draw(frame)
    path.write_bytes(encode_png(image))
    return path


def export_gif(
    run: LoadedRun,
    path: str | Path,
    *,
    fps: float = GIF_FPS,
    speed: float = 1.0,
    max_frames: int = GIF_MAX_FRAMES,
    size: tuple[int, int] = (640, 480),
    ghost: LoadedRun | None = None,
) -> Path:
    """An animated GIF of the playback at ``speed`` x real time, ``fps`` frames per second
    (at most ``max_frames``; a longer playback is sampled more coarsely), ``size`` (width,
    height) in pixels, with ``ghost`` (module docstring)."""
    check_playback(fps, speed, max_frames)
    size = check_size(size)
    path = check_out_path(path)
    frames = playback_frames(run, fps, speed, max_frames)
    step_s = run.duration / speed / max(len(frames) - 1, 1)
    renderer = MatplotlibRenderer(run, size, ghost)
    images = [renderer.draw(int(i)) for i in frames]
    path.write_bytes(encode_gif(images, 1.0 / step_s if step_s > 0 else fps))
    return path
