"""Camera presets of the viewer and of the HTML export (world frame, z up, metres).

A view is a camera ``position`` and the point it looks at (``look_at``), both in the world
frame (m). The presets look at the whole run (its centre and bounding radius over all
frames, see :meth:`~ropearm.web.run.LoadedRun.centre_and_radius`) from a fixed direction,
far enough that the whole run fits in the vertical field of view ``fov_rad`` (rad).
"""

from __future__ import annotations

import numpy as np

from .run import LoadedRun

CAMERA_DIRECTIONS = {
    "iso": np.array([1.0, -1.0, 0.6]),
    "side": np.array([0.0, -1.0, 0.05]),
    "top": np.array([0.001, -0.02, 1.0]),
}
"""From the target towards the camera (world frame, not normalised) of each preset view."""


def camera_pose(run: LoadedRun, view: str, fov_rad: float) -> tuple[np.ndarray, np.ndarray]:
    """(position, look_at) in the world frame (m) of a preset view (a key of
    :data:`CAMERA_DIRECTIONS`) of the whole run; ``fov_rad``: vertical field of view (rad)."""
    centre, radius = run.centre_and_radius()
    return pose_around(centre, radius, view, fov_rad)


def pose_around(
    centre: np.ndarray, radius: float, view: str, fov_rad: float
) -> tuple[np.ndarray, np.ndarray]:
    """(position, look_at) in the world frame (m) of a preset view of a sphere (``centre``,
    m; ``radius``, m): for example both arms of a plan side by side."""
    centre = np.asarray(centre, dtype=float)
    dist = 1.25 * radius / np.sin(0.5 * fov_rad)
    d = CAMERA_DIRECTIONS[view]
    return centre + dist * d / np.linalg.norm(d), centre


def follow_pose(run: LoadedRun, frame: int, fov_rad: float) -> tuple[np.ndarray, np.ndarray]:
    """(position, look_at) in the world frame (m) following the tip at ``frame``: the tip in
    the centre, at a third of the whole-run distance; ``fov_rad``: vertical field of view
    (rad)."""
    _, radius = run.centre_and_radius()
    tip = run.ball_pos[frame, -1].astype(float)
    d = CAMERA_DIRECTIONS["iso"]
    dist = 0.4 * radius / np.sin(0.5 * fov_rad)
    return tip + dist * d / np.linalg.norm(d), tip
