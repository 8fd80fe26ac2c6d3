"""A loaded run: every array the viewer pushes, precomputed once for all frames.

:class:`LoadedRun` is independent of Viser and of any browser session: it turns a
:class:`ropearm.SimulationResult` into per-frame arrays (body poses as quaternions, rope
polylines with their tension colours, the plot series), so that showing frame ``i`` is only
indexing and handing arrays to the scene. Body poses come from the compiled outputs
(``body_position``, ``body_rotation``, ``tip_*``), which are exact; rope contact points
are the bodies' poses applied to the contact points' body-frame positions
(:mod:`ropearm.web.kinematics`).
"""

from __future__ import annotations

import threading
from concurrent.futures import Future
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ropearm.model import ModelDescription
from ropearm.sim.result import SimulationResult

from . import kinematics as kin

MAX_FRAMES = 4000  # longer runs are shown at a stride (every k-th sample)
PLOT_POINTS = 400  # time-series plots are sent with at most this many samples

# viridis, 9 anchors (perceptually uniform, readable on white and printed in grey)
_VIRIDIS = np.array(
    [
        [68, 1, 84], [71, 44, 122], [59, 81, 139], [44, 113, 142], [33, 144, 141],
        [39, 173, 129], [92, 200, 99], [170, 220, 50], [253, 231, 37],
    ],
    dtype=float,
)  # fmt: skip
SLACK_RGB = (170, 170, 170)  # a slack division (zero tension)


@dataclass(frozen=True)
class ContactFrames:
    """Per-frame contact outputs of a run (world frame): contact points (F, P, 3) m, forces
    on the arm (F, P, 3) N, the least clearance (F,) m, every capsule's least clearance
    (F, C) m and the largest normal force (F,) N; P capsule-obstacle pairs, C capsules (the
    links, then the tip)."""

    points: np.ndarray
    forces: np.ndarray
    min_clearance: np.ndarray
    body_clearance: np.ndarray
    max_force: np.ndarray

    @classmethod
    def of(cls, result, idx: np.ndarray) -> ContactFrames | None:
        """The contact frames of ``result`` at the samples ``idx`` (None: no obstacles)."""
        if not result.has_contact:
            return None
        return cls(
            points=result.output("contact_point")[idx].astype(np.float32),
            forces=result.output("contact_force")[idx].astype(np.float32),
            min_clearance=result.output("min_clearance")[idx],
            body_clearance=result.output("body_clearance")[idx],
            max_force=result.output("max_contact_force")[idx],
        )


def colormap(values: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """RGB uint8 (..., 3) of ``values`` on viridis over [lo, hi]; zero (slack) is grey."""
    v = np.asarray(values, dtype=float)
    span = hi - lo if hi > lo else 1.0
    s = np.clip((v - lo) / span, 0.0, 1.0) * (len(_VIRIDIS) - 1)
    i0 = np.minimum(np.floor(s).astype(int), len(_VIRIDIS) - 2)
    w = (s - i0)[..., None]
    rgb = _VIRIDIS[i0] * (1.0 - w) + _VIRIDIS[i0 + 1] * w
    rgb = np.where((v <= 0.0)[..., None], np.array(SLACK_RGB, dtype=float), rgb)
    return np.round(rgb).astype(np.uint8)


def colormap_css(n: int = 9) -> str:
    """A CSS ``linear-gradient`` of the tension colour map (left = low)."""
    stops = [f"rgb({r:.0f},{g:.0f},{b:.0f})" for r, g, b in _VIRIDIS[:: max(1, 9 // n)]]
    return "linear-gradient(to right, " + ", ".join(stops) + ")"


def _rel_error(series: np.ndarray) -> np.ndarray:
    """|s(t) - s(0)| / |s(0)| per sample (absolute when |s(0)| is zero)."""
    s = series.reshape(series.shape[0], -1)
    ref = float(np.linalg.norm(s[0])) if s.shape[0] else 0.0
    dev = np.linalg.norm(s - s[0], axis=1)
    return dev / ref if ref > 0 else dev


@dataclass
class LoadedRun:
    """Per-frame arrays of one run (world frame, SI units; angles of the plots in degrees).

    Shapes: F frames, N links, B = N + 1 bodies, S rope divisions, R ropes, G groups.
    """

    label: str
    description: ModelDescription
    geometry: kin.ArmGeometry
    times: np.ndarray  # (F,) s
    body_pos: np.ndarray  # (F, B, 3) float32, frame origins
    body_wxyz: np.ndarray  # (F, B, 4) float32, body to world
    ball_pos: np.ndarray  # (F, N + 1, 3) float32: joint centres 1..N and the tip origin
    tip_wxyz: np.ndarray  # (F, 4) float32
    segments: np.ndarray  # (F, S, 2, 3) float32, rope divisions from the motor
    segment_rgb: np.ndarray  # (F, S, 2, 3) uint8, coloured by tension
    tension: np.ndarray  # (F, S) N
    tension_range: tuple[float, float]  # N, over all frames and divisions
    motor_tension: np.ndarray  # (F, R) N, first division of every rope
    division_s: list[np.ndarray]  # per rope: arc length (m) of division midpoints at t0
    conservation: dict[str, np.ndarray]  # relative errors (F,)
    bending_deg: np.ndarray  # (F, G, 2) total bending (alpha, beta) per group
    bounds: tuple[np.ndarray, np.ndarray]  # world box (m) of the joints and the tip
    platform_bounds: tuple[np.ndarray, np.ndarray]  # world box (m) of the platform origin
    complete: bool = True  # False for the partial result of a running job
    summary: dict[str, Any] = field(default_factory=dict)
    #: (F, R) the commanded drive of every motor (N for rigid, mm of reel-in otherwise),
    #: when the result records it; the unit; the group bending target (deg, G x 2) of a
    #: feedback law on group_bending (its y_op), else None
    drive_command: np.ndarray | None = None
    drive_unit: str = ""
    bending_target_deg: np.ndarray | None = None
    stride: int = 1  # every stride-th sample of the result is a frame
    #: (F,) the result's sample index of every frame (a stride, less non-finite samples)
    samples: np.ndarray | None = None
    #: the contact outputs of every frame (None: the model has no obstacles)
    contact: ContactFrames | None = None
    _modes: Future | None = field(default=None, repr=False)
    _modes_lock: threading.Lock = field(default_factory=threading.Lock, repr=False)

    # ------------------------------------------------------------------ building
    @classmethod
    def from_result(
        cls,
        result: SimulationResult,
        label: str = "run",
        *,
        complete: bool = True,
        max_frames: int = MAX_FRAMES,
    ) -> LoadedRun:
        """Precompute every frame of ``result`` (at most ``max_frames``, by a stride)."""
        desc = result.model_description()
        geom = kin.ArmGeometry.from_description(desc)
        n_all = int(result.times.shape[0])
        if n_all == 0:
            raise ValueError(f"{label}: the result has no samples")
        stride = max(1, -(-n_all // max_frames))
        idx = np.arange(0, n_all, stride)
        if idx[-1] != n_all - 1:
            idx = np.append(idx, n_all - 1)
        nb = geom.n_bodies
        pos = result.output("body_position")[idx].reshape(-1, nb, 3)
        rot = result.output("body_rotation")[idx].reshape(-1, nb, 3, 3)
        tip = result.output("tip_position")[idx]
        tip_rot = result.output("tip_rotation")[idx].reshape(-1, 3, 3)
        tension = result.output("tension")[idx]
        times = result.times[idx]
        finite = (
            np.all(np.isfinite(pos.reshape(len(idx), -1)), axis=1)
            & np.all(np.isfinite(rot.reshape(len(idx), -1)), axis=1)
            & np.all(np.isfinite(tension), axis=1)
        )
        if not np.all(finite):  # a diverged run: show what is finite
            keep = np.flatnonzero(finite)
            if keep.size == 0:
                raise ValueError(f"{label}: no sample of the result is finite")
            idx, pos, rot, tip, tip_rot, tension, times = (
                a[keep] for a in (idx, pos, rot, tip, tip_rot, tension, times)
            )
        points = kin.rope_points(geom, pos, rot)
        segs = kin.rope_segments(geom, points)
        if tension.shape[1] != segs.shape[1]:
            raise ValueError(
                f"{label}: {tension.shape[1]} tensions for {segs.shape[1]} rope divisions"
            )
        lo = float(np.min(tension)) if tension.size else 0.0
        hi = float(np.max(tension)) if tension.size else 1.0
        lo = max(lo, 0.0)
        if hi - lo < 1e-9 * max(1.0, abs(hi)):
            lo, hi = lo - 0.5, hi + 0.5
        rgb = colormap(tension, lo, hi)
        seg_rgb = np.repeat(rgb[:, :, None, :], 2, axis=2)
        division_s = []
        for r in range(geom.n_ropes):
            pts = points[0, geom.rope_start[r] : geom.rope_start[r + 1]]
            lengths = np.linalg.norm(np.diff(pts, axis=0), axis=1)
            division_s.append(np.cumsum(lengths) - 0.5 * lengths)
        full = result.outputs[idx]
        sub = SimulationResult(times, result.states[idx], full, result.metadata)
        energy = sub.total_energy
        conservation = {
            "energy": _rel_error(energy[:, None]),
            "linear momentum": _rel_error(sub.output("linear_momentum")),
            "angular momentum": _rel_error(sub.output("angular_momentum")),
        }
        arm_pts = np.concatenate([pos[:, 1:].reshape(-1, 3), tip.reshape(-1, 3)])
        ball = np.concatenate([pos[:, 1:], tip[:, None, :]], axis=1)
        return cls(
            label=label,
            description=desc,
            geometry=geom,
            times=np.asarray(times, dtype=float),
            body_pos=pos.astype(np.float32),
            body_wxyz=kin.matrix_to_quat_batch(rot).astype(np.float32),
            ball_pos=ball.astype(np.float32),
            tip_wxyz=kin.matrix_to_quat_batch(tip_rot).astype(np.float32),
            segments=np.ascontiguousarray(segs, dtype=np.float32),
            segment_rgb=np.ascontiguousarray(seg_rgb),
            tension=tension,
            tension_range=(lo, hi),
            motor_tension=tension[:, geom.first_division] if geom.n_ropes else tension[:, :0],
            division_s=division_s,
            conservation=conservation,
            bending_deg=np.degrees(sub.output("group_bending")),
            bounds=(arm_pts.min(axis=0), arm_pts.max(axis=0)),
            platform_bounds=(pos[:, 0].min(axis=0), pos[:, 0].max(axis=0)),
            complete=complete,
            summary=_summary(result),
            stride=stride,
            samples=np.asarray(idx, dtype=int),
            contact=ContactFrames.of(result, idx),
            **_control(result, idx, geom),
        )

    # ------------------------------------------------------------------ access
    @property
    def n_frames(self) -> int:
        return int(self.times.shape[0])

    @property
    def duration(self) -> float:
        """Simulated time span (s) of the frames."""
        return float(self.times[-1] - self.times[0]) if self.n_frames else 0.0

    def frame_at(self, t: float) -> int:
        """The last frame at or before simulated time ``t`` (s), clipped to the run."""
        i = int(np.searchsorted(self.times, t, side="right")) - 1
        return min(max(i, 0), self.n_frames - 1)

    def plot_indices(self, n: int = PLOT_POINTS) -> np.ndarray:
        """At most ``n`` frame indices, evenly spread, first and last included."""
        if self.n_frames <= n:
            return np.arange(self.n_frames)
        return np.unique(np.round(np.linspace(0, self.n_frames - 1, n)).astype(int))

    def centre_and_radius(self) -> tuple[np.ndarray, float]:
        """Centre (world, m) and radius (m) of a sphere around the arm over the whole run
        (at least 0.6 arm lengths, so that the platform's top shows too)."""
        lo, hi = self.bounds
        arm = float(np.sum(self.geometry.link_lengths))
        return 0.5 * (lo + hi), max(float(0.5 * np.linalg.norm(hi - lo)), 0.6 * arm)

    # ------------------------------------------------------------------ modes
    def modes(self) -> Future:
        """The run's mode shapes (:func:`ropearm.web.modes.compute_modes`), computed once in
        a background thread; the future's result is a list of :class:`~.modes.Mode`."""
        with self._modes_lock:
            if self._modes is None:
                from .modes import compute_modes

                fut: Future = Future()
                self._modes = fut

                def work() -> None:
                    try:
                        fut.set_result(compute_modes(self.description))
                    except BaseException as exc:  # shown in the GUI, never raised
                        fut.set_exception(exc)

                threading.Thread(target=work, name="ropearm-modes", daemon=True).start()
            return self._modes


def _control(result: SimulationResult, idx: np.ndarray, geom: kin.ArmGeometry) -> dict:
    """The commanded drive of the frames and the bending target of a feedback law."""
    out: dict[str, Any] = {}
    rigid = result.metadata.get("settings", {}).get("variant") == "rigid"
    cmd = result.drive_command
    if cmd is not None and cmd.shape[0] == result.times.size:
        out["drive_command"] = np.asarray(cmd[idx], dtype=float) * (1.0 if rigid else 1e3)
        out["drive_unit"] = "N" if rigid else "mm"
    law = (result.metadata.get("settings", {}).get("inputs") or {}).get("feedback")
    if law and "group_bending" in law.get("sensors", []):
        n = 2 * len(geom.group_sizes)
        start = 0
        for name in law["sensors"]:  # the sensors' values are concatenated in order
            if name == "group_bending":
                break
            start += n if name.startswith("group_") else 2 * geom.n_links  # joint_*
        y_op = law.get("y_op")
        target = np.zeros(n) if y_op is None else np.asarray(y_op[start : start + n], float)
        out["bending_target_deg"] = np.degrees(target).reshape(-1, 2)
    return out


def _summary(result: SimulationResult) -> dict[str, Any]:
    try:
        return result.summary()
    except Exception:  # a partial or unusual result: the viewer works without it
        return {}
