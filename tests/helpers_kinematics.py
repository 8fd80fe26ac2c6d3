"""An independent numpy forward kinematics of rope contact points (for the rope tests)."""

from __future__ import annotations

import numpy as np

from ropearm.dynamics.rotations import quat_to_matrix, rot_x, rot_y
from ropearm.model import ModelDescription


def body_poses(desc: ModelDescription, x: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """World rotation and origin of the platform and every link at state x."""
    rot = quat_to_matrix(x[3:7])
    pos = np.array(x[0:3])
    poses = [(rot, pos)]
    mount_r = quat_to_matrix(np.array(desc.mount.quaternion_wxyz))
    for k, _link in enumerate(desc.links):
        if k == 0:
            p_new = pos + rot @ np.array(desc.mount.position_m)
            r_new = rot @ mount_r @ rot_x(x[7 + 2 * k]) @ rot_y(x[8 + 2 * k])
        else:
            prev_r, prev_p = poses[-1]
            p_new = prev_p + prev_r @ np.array([0.0, 0.0, desc.links[k - 1].length_m])
            r_new = prev_r @ rot_x(x[7 + 2 * k]) @ rot_y(x[8 + 2 * k])
        poses.append((r_new, p_new))
    return poses


def rope_points(desc: ModelDescription, x: np.ndarray, rope: int) -> np.ndarray:
    poses = body_poses(desc, x)
    return np.array(
        [
            poses[p.body][1] + poses[p.body][0] @ np.array(p.position_m)
            for p in desc.driving_ropes[rope].points
        ]
    )


def rope_angles(points: np.ndarray) -> np.ndarray:
    """Angle between consecutive divisions at every interior point (rad)."""
    d = np.diff(points, axis=0)
    u = d / np.linalg.norm(d, axis=1)[:, None]
    cos = np.clip(np.sum(u[:-1] * u[1:], axis=1), -1.0, 1.0)
    sin = np.linalg.norm(np.cross(u[:-1], u[1:]), axis=1)
    return np.arctan2(sin, cos)


def tip_position(desc: ModelDescription, x: np.ndarray) -> np.ndarray:
    """World origin of the tip frame: ``(0, 0, L_N) + tip.offset_m`` in the last link's frame."""
    rot, pos = body_poses(desc, x)[-1]
    local = np.array(desc.tip.offset_m) + np.array([0.0, 0.0, desc.links[-1].length_m])
    return pos + rot @ local
