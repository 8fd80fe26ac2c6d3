"""Vectorised numpy forward kinematics of the arm for many configurations at once.

Conventions (docs/conventions.md): body 0 is the platform, body k the k-th link; link frame k
has its origin at the centre of joint k and z along the link; joint k+1 sits at ``(0, 0,
L_k)`` in link frame k; joint k rotates by ``Rx(alpha_k) @ Ry(beta_k)`` relative to its
predecessor, joint 1 after the mount rotation at ``mount.position_m`` in the platform frame.
Rotations map body-frame vectors to the world frame; positions are world coordinates (m).

Everything here works on stacks of configurations (a leading axis of F frames): the serial
chain is a loop over the links, each step vectorised over all frames, so a whole run (or a
whole mode-shape period) is computed in one call, never frame by frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ropearm.dynamics.rotations import quat_to_matrix
from ropearm.model import ModelDescription


def quat_to_matrix_batch(quat: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of quaternions (..., 4) (w, x, y, z), any non-zero norm."""
    q = np.asarray(quat, dtype=float)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    s = 2.0 / np.sum(q * q, axis=-1)
    out = np.empty((*q.shape[:-1], 3, 3))
    out[..., 0, 0] = 1 - s * (y * y + z * z)
    out[..., 0, 1] = s * (x * y - w * z)
    out[..., 0, 2] = s * (x * z + w * y)
    out[..., 1, 0] = s * (x * y + w * z)
    out[..., 1, 1] = 1 - s * (x * x + z * z)
    out[..., 1, 2] = s * (y * z - w * x)
    out[..., 2, 0] = s * (x * z - w * y)
    out[..., 2, 1] = s * (y * z + w * x)
    out[..., 2, 2] = 1 - s * (x * x + y * y)
    return out


def matrix_to_quat_batch(rot: np.ndarray) -> np.ndarray:
    """Unit quaternions (..., 4) (w, x, y, z), w >= 0, of rotation matrices (..., 3, 3).

    Shepperd's method: per matrix, the largest of (trace, R_xx, R_yy, R_zz) picks the
    well-conditioned formula, so it is accurate for every rotation (no branch per frame in
    Python: all four candidates are computed and selected with numpy)."""
    m = np.asarray(rot, dtype=float)
    m00, m11, m22 = m[..., 0, 0], m[..., 1, 1], m[..., 2, 2]
    tr = m00 + m11 + m22
    cand = np.stack(
        [
            np.stack(
                [1 + tr, m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0],
                 m[..., 1, 0] - m[..., 0, 1]], axis=-1,
            ),
            np.stack(
                [m[..., 2, 1] - m[..., 1, 2], 1 + m00 - m11 - m22, m[..., 0, 1] + m[..., 1, 0],
                 m[..., 0, 2] + m[..., 2, 0]], axis=-1,
            ),
            np.stack(
                [m[..., 0, 2] - m[..., 2, 0], m[..., 0, 1] + m[..., 1, 0], 1 - m00 + m11 - m22,
                 m[..., 1, 2] + m[..., 2, 1]], axis=-1,
            ),
            np.stack(
                [m[..., 1, 0] - m[..., 0, 1], m[..., 0, 2] + m[..., 2, 0],
                 m[..., 1, 2] + m[..., 2, 1], 1 - m00 - m11 + m22], axis=-1,
            ),
        ],
        axis=-2,
    )  # fmt: skip
    pick = np.argmax(np.stack([tr, m00, m11, m22], axis=-1), axis=-1)
    q = np.take_along_axis(cand, pick[..., None, None], axis=-2)[..., 0, :]
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(q[..., :1] < 0, -q, q)


def rot_xy_batch(alpha: np.ndarray, beta: np.ndarray) -> np.ndarray:
    """``Rx(alpha) @ Ry(beta)`` for arrays of angles (rad), shape (..., 3, 3)."""
    ca, sa, cb, sb = np.cos(alpha), np.sin(alpha), np.cos(beta), np.sin(beta)
    out = np.empty((*np.shape(alpha), 3, 3))
    out[..., 0, 0] = cb
    out[..., 0, 1] = 0.0
    out[..., 0, 2] = sb
    out[..., 1, 0] = sa * sb
    out[..., 1, 1] = ca
    out[..., 1, 2] = -sa * cb
    out[..., 2, 0] = -ca * sb
    out[..., 2, 1] = sa
    out[..., 2, 2] = ca * cb
    return out


def rotvec_to_matrix_batch(rv: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of rotation vectors (..., 3) (axis * angle, rad)."""
    rv = np.asarray(rv, dtype=float)
    th = np.linalg.norm(rv, axis=-1)
    safe = np.where(th > 1e-12, th, 1.0)
    k = rv / safe[..., None]
    kx = np.zeros((*rv.shape[:-1], 3, 3))
    kx[..., 0, 1], kx[..., 0, 2] = -k[..., 2], k[..., 1]
    kx[..., 1, 0], kx[..., 1, 2] = k[..., 2], -k[..., 0]
    kx[..., 2, 0], kx[..., 2, 1] = -k[..., 1], k[..., 0]
    s, c = np.sin(th)[..., None, None], (1.0 - np.cos(th))[..., None, None]
    small = (th <= 1e-12)[..., None, None]
    return np.eye(3) + np.where(small, 0.0, s * kx + c * (kx @ kx))


@dataclass(frozen=True)
class ArmGeometry:
    """The geometric part of a model description, as arrays (SI units, body frames).

    ``rope_body[i]`` / ``rope_local[i]``: body and body-frame position (m) of contact point i,
    ropes concatenated in description order; ``rope_start[r]:rope_start[r+1]`` are rope r's
    points (motor exit hole first). ``segments[j] = (i0, i1)``: the point indices of division
    j, in the order of the ``tension`` output (every rope, from the motor).
    """

    n_links: int
    link_lengths: np.ndarray  # (N,) m
    mount_position: np.ndarray  # (3,) platform frame, m
    mount_rotation: np.ndarray  # (3, 3) joint 1's frame in the platform frame at zero angles
    tip_offset: np.ndarray  # (3,) link frame N, m, from (0, 0, L_N)
    group_sizes: tuple[int, ...]
    link_group: np.ndarray  # (N,) group index of every link
    rope_names: tuple[str, ...]
    rope_body: np.ndarray  # (P,) int
    rope_local: np.ndarray  # (P, 3) m
    rope_start: np.ndarray  # (R + 1,) int
    segments: np.ndarray  # (S, 2) int
    platform_box: np.ndarray  # (3,) edges (m) of the platform's equivalent solid box
    platform_com: np.ndarray  # (3,) platform frame, m
    joint_radius: float  # m, of the universal joints (connecting-rope radius)

    @classmethod
    def from_description(cls, desc: ModelDescription) -> ArmGeometry:
        links = desc.links
        sizes = tuple(len(g.links) for g in desc.groups)
        body, local, start, segs = [], [], [0], []
        for rope in desc.driving_ropes:
            i0 = len(body)
            for p in rope.points:
                body.append(p.body)
                local.append(p.position_m)
            segs.extend((i, i + 1) for i in range(i0, len(body) - 1))
            start.append(len(body))
        mass = desc.platform.mass_kg
        inertia = np.array(desc.platform.inertia_kg_m2, dtype=float)
        ixx, iyy, izz = np.diag(inertia)
        edges2 = 6.0 / mass * np.array([iyy + izz - ixx, ixx + izz - iyy, ixx + iyy - izz])
        box = np.sqrt(np.clip(edges2, 1e-6, None))
        return cls(
            n_links=len(links),
            link_lengths=np.array([lk.length_m for lk in links]),
            mount_position=np.array(desc.mount.position_m, dtype=float),
            mount_rotation=quat_to_matrix(np.array(desc.mount.quaternion_wxyz)),
            tip_offset=np.array(desc.tip.offset_m, dtype=float),
            group_sizes=sizes,
            link_group=np.repeat(np.arange(len(sizes)), sizes),
            rope_names=tuple(r.name for r in desc.driving_ropes),
            rope_body=np.array(body, dtype=int),
            rope_local=np.array(local, dtype=float).reshape(-1, 3),
            rope_start=np.array(start, dtype=int),
            segments=np.array(segs, dtype=int).reshape(-1, 2),
            platform_box=box,
            platform_com=np.array(desc.platform.com_m, dtype=float),
            joint_radius=float(max(g.connecting_rope.joint_radius_m for g in desc.groups)),
        )

    @property
    def n_bodies(self) -> int:
        return self.n_links + 1

    @property
    def n_ropes(self) -> int:
        return len(self.rope_names)

    @property
    def first_division(self) -> np.ndarray:
        """Index (into the divisions) of every rope's first division, at the motor."""
        return self.rope_start[:-1] - np.arange(self.n_ropes)

    def rope_divisions(self, rope: int) -> slice:
        """The divisions of rope ``rope`` in the ``tension`` output."""
        return slice(int(self.rope_start[rope] - rope), int(self.rope_start[rope + 1] - rope - 1))

    def hole_radius(self) -> float:
        """Largest distance (m) of a rope hole from its link's axis (0 without ropes)."""
        on_links = self.rope_body > 0
        if not np.any(on_links):
            return 0.0
        return float(np.max(np.linalg.norm(self.rope_local[on_links, :2], axis=1)))


def forward_kinematics(geom: ArmGeometry, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World origins (F, B, 3) and rotations (F, B, 3, 3) of all bodies for configurations
    ``q`` (F, 7 + 2N): platform position (world, m), quaternion (w, x, y, z), joint angles
    ``alpha_1, beta_1, ...`` (rad; full joint coordinates, not group angles)."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    nf, n = q.shape[0], geom.n_links
    if q.shape[1] != 7 + 2 * n:
        raise ValueError(f"q: expected {7 + 2 * n} columns, got {q.shape[1]}")
    pos = np.empty((nf, n + 1, 3))
    rot = np.empty((nf, n + 1, 3, 3))
    pos[:, 0] = q[:, 0:3]
    rot[:, 0] = quat_to_matrix_batch(q[:, 3:7])
    joint = rot_xy_batch(q[:, 7::2], q[:, 8::2])  # (F, N, 3, 3)
    offset = np.zeros(3)
    for k in range(n):
        if k == 0:
            pos[:, 1] = pos[:, 0] + rot[:, 0] @ geom.mount_position
            rot[:, 1] = rot[:, 0] @ geom.mount_rotation @ joint[:, 0]
        else:
            offset[2] = geom.link_lengths[k - 1]
            pos[:, k + 1] = pos[:, k] + rot[:, k] @ offset
            rot[:, k + 1] = rot[:, k] @ joint[:, k]
    return pos, rot


def tip_positions(geom: ArmGeometry, pos: np.ndarray, rot: np.ndarray) -> np.ndarray:
    """World origin (F, 3) of the tip frame: ``(0, 0, L_N) + tip.offset_m`` in link frame N."""
    local = geom.tip_offset + np.array([0.0, 0.0, geom.link_lengths[-1]])
    return pos[:, -1] + rot[:, -1] @ local


def rope_points(geom: ArmGeometry, pos: np.ndarray, rot: np.ndarray) -> np.ndarray:
    """World positions (F, P, 3) of every rope contact point, for body poses (F, B, ...)."""
    b = geom.rope_body
    return pos[:, b] + np.einsum("fpij,pj->fpi", rot[:, b], geom.rope_local)


def rope_segments(geom: ArmGeometry, points: np.ndarray) -> np.ndarray:
    """Division end points (F, S, 2, 3) from contact points (F, P, 3)."""
    return points[:, geom.segments]


def displaced_configurations(q0: np.ndarray, displacement: np.ndarray) -> np.ndarray:
    """Configurations (F, nq) displaced from ``q0`` by velocity-coordinate vectors (F, nv).

    ``displacement = [dr (3, platform frame, m), dphi (3, rotation vector in the platform
    frame, rad), joint increments (rad)]``: the tangent coordinates in which the modal
    analysis expresses its mode shapes (the generalized velocities)."""
    q0 = np.asarray(q0, dtype=float)
    d = np.atleast_2d(np.asarray(displacement, dtype=float))
    r0 = quat_to_matrix(q0[3:7])
    out = np.repeat(q0[None, :], d.shape[0], axis=0)
    out[:, 0:3] = q0[0:3] + d[:, 0:3] @ r0.T
    rot = r0 @ rotvec_to_matrix_batch(d[:, 3:6])
    out[:, 3:7] = matrix_to_quat_batch(rot)
    out[:, 7:] = q0[7:] + d[:, 6:]
    return out
