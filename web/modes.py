"""Mode shapes for the viewer: frequencies, shapes in full coordinates, animation frames.

The modes come from :func:`ropearm.modal.modal_analysis` at the straight arm at rest, both
for the elastic model and for the rigid-connecting one (its exact constrained spectrum,
``ModalResult.reduced``, mapped back to the full coordinates with the group matrix, so each
group bends as one). A mode shape is a vector of generalized velocity coordinates
(platform translation in the platform frame, platform rotation vector, joint angles); the
viewer animates ``q(t) = q* (+) a sin(2 pi t / T_show) phi`` with a fixed display period
``T_show``, whatever the mode's frequency (shown beside it).

*Participation* of group g: the share of the mode's squared joint-angle amplitudes that
belongs to the joints of group g (sums to 1 over the groups; rigid-body modes have none).
"""

from __future__ import annotations

import functools
import json
import threading
from dataclasses import dataclass

import numpy as np

from ropearm.model import ModelDescription

from . import kinematics as kin

SHOW_PERIOD_S = 2.0  # display period of the mode animation (s, wall clock)
FRAMES_PER_PERIOD = 48


@dataclass(frozen=True)
class Mode:
    """One natural mode. ``shape``: velocity coordinates (6 + 2N), scaled so that its largest
    rotational component (rad; translations counted per arm length) is 1."""

    variant: str  # "elastic" or "rigid-connecting"
    number: int  # 1-based, ascending frequency within its variant
    frequency_hz: float
    rigid_body: bool
    shape: np.ndarray
    participation: np.ndarray  # (G,) fractions

    @property
    def label(self) -> str:
        kind = " (rigid body)" if self.rigid_body else ""
        return f"{self.variant} #{self.number}: {self.frequency_hz:.4g} Hz{kind}"


def _normalise(phi: np.ndarray, arm_length: float) -> np.ndarray:
    scale = np.concatenate([np.full(3, 1.0 / max(arm_length, 1e-9)), np.ones(phi.size - 3)])
    m = float(np.max(np.abs(phi * scale)))
    return phi / m if m > 0 else phi


def _participation(phi: np.ndarray, group_sizes: tuple[int, ...]) -> np.ndarray:
    joints = phi[6:] ** 2
    per_group = np.add.reduceat(joints, np.cumsum((0, *group_sizes[:-1])) * 2)
    total = float(per_group.sum())
    return per_group / total if total > 0 else np.zeros(len(group_sizes))


_LOCK = threading.Lock()


def compute_modes(desc: ModelDescription) -> list[Mode]:
    """Elastic and rigid-connecting modes of ``desc`` (compiles the model if needed; cached
    per description)."""
    key = json.dumps(desc.to_dict(), sort_keys=True)
    with _LOCK:
        return list(_compute(key))


@functools.lru_cache(maxsize=8)
def _compute(key: str) -> tuple[Mode, ...]:
    import ropearm
    from ropearm.dynamics.topology import group_matrix
    from ropearm.modal import modal_analysis

    desc = ModelDescription.from_dict(json.loads(key))
    model = ropearm.Model(desc)
    top = model.topology
    arm = float(sum(lk.length_m for lk in desc.links))
    sizes = top.group_sizes

    def modes_of(kind: str, res, to_full: np.ndarray | None = None) -> list[Mode]:
        shapes = res.modes if to_full is None else to_full @ res.modes
        found = []
        for k in range(shapes.shape[1]):
            phi = _normalise(shapes[:, k], arm)
            f_hz, rigid_body = float(res.frequencies_hz[k]), bool(res.rigid_body[k])
            found.append(Mode(kind, k + 1, f_hz, rigid_body, phi, _participation(phi, sizes)))
        return found

    out = modes_of("elastic", modal_analysis(model, variant="elastic"))
    rigid = modal_analysis(model, variant="rigid-connecting").reduced
    if rigid is not None:
        out += modes_of("rigid-connecting", rigid, group_matrix(top))
    return tuple(out)


def rest_configuration(n_links: int) -> np.ndarray:
    """The rest state of the modal analysis: platform at the origin, straight arm."""
    q = np.zeros(7 + 2 * n_links)
    q[3] = 1.0
    return q


@dataclass(frozen=True)
class ModeFrames:
    """One period of a mode animation (world frame): the same arrays as a run's frames."""

    body_pos: np.ndarray  # (K, B, 3) float32
    body_wxyz: np.ndarray  # (K, B, 4) float32
    ball_pos: np.ndarray  # (K, N + 1, 3) float32
    segments: np.ndarray  # (K, S, 2, 3) float32


def mode_frames(
    geom: kin.ArmGeometry,
    mode: Mode,
    amplitude_rad: float,
    n_frames: int = FRAMES_PER_PERIOD,
) -> ModeFrames:
    """Poses over one period of ``mode`` with the largest joint or platform rotation
    ``amplitude_rad`` (rad): all frames in one vectorised forward-kinematics call."""
    phase = np.sin(2.0 * np.pi * np.arange(n_frames) / n_frames)
    q = kin.displaced_configurations(
        rest_configuration(geom.n_links), amplitude_rad * phase[:, None] * mode.shape[None, :]
    )
    return frames_of(geom, q)


def frames_of(geom: kin.ArmGeometry, q: np.ndarray) -> ModeFrames:
    """Scene arrays of configurations ``q`` (K, 7 + 2N)."""
    pos, rot = kin.forward_kinematics(geom, q)
    tip = kin.tip_positions(geom, pos, rot)
    segs = kin.rope_segments(geom, kin.rope_points(geom, pos, rot))
    return ModeFrames(
        body_pos=pos.astype(np.float32),
        body_wxyz=kin.matrix_to_quat_batch(rot).astype(np.float32),
        ball_pos=np.concatenate([pos[:, 1:], tip[:, None]], axis=1).astype(np.float32),
        segments=segs.astype(np.float32),
    )
