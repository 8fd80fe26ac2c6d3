"""Numbers shared by the MJCF and URDF writers, computed from a model description (numpy).

Frames and units are those of ``docs/conventions.md``: body 0 is the platform, body k the
link k (origin at joint k's centre, z along the link); lengths in m, masses in kg, inertias in
kg*m^2 about the centre of mass in the body's frame, quaternions (w, x, y, z).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from ..dynamics.ropes import unstretched_length
from ..model.description import ElasticityLaw, ModelDescription, straight_body_poses


@dataclass(frozen=True)
class BodyPlacement:
    """Where link k's frame sits in its predecessor's frame at zero joint angles.

    ``position_m``: origin of link k (joint k's centre) in the predecessor's frame;
    ``quaternion_wxyz``: the fixed rotation before the joint rotation (the mount orientation
    for link 1, the identity otherwise).
    """

    position_m: tuple[float, float, float]
    quaternion_wxyz: tuple[float, float, float, float]


@dataclass(frozen=True)
class HookeRope:
    """A driving rope as a frictionless Hooke spring on its whole path.

    ``rest_length_m``: the unstretched length l0 (m) that gives the tension ``pretension_n``
    at the straight configuration (``ropearm.dynamics.ropes.unstretched_length`` with the
    Hooke law); ``stiffness_n_per_m``: E A / l0 (N/m), so that T = E A (l - l0) / l0 when
    taut; ``straight_length_m``: the path length at the straight configuration (m).
    """

    index: int
    name: str
    points: tuple[tuple[int, tuple[float, float, float]], ...]
    straight_length_m: float
    rest_length_m: float
    stiffness_n_per_m: float


@dataclass(frozen=True)
class Spring:
    """A connecting-rope torsion spring ``tau = -k (theta_i1 - theta_i0)`` on joint i1 and
    the opposite on joint i0 (N*m/rad); ``damping_n_m_s`` = kc * damping_s (N*m*s/rad)."""

    group: int
    i0: int
    i1: int
    stiffness_n_m_per_rad: float
    damping_n_m_s: float


def joint_names(k: int) -> tuple[str, str]:
    """Names of universal joint k's two angles (k = 1..N): about x first, then about y."""
    return f"alpha_{k}", f"beta_{k}"


def all_joint_names(model: ModelDescription) -> list[str]:
    """Joint-angle names in ropearm's order alpha_1, beta_1, alpha_2, ..."""
    return [n for k in range(1, model.n_links + 1) for n in joint_names(k)]


def placements(model: ModelDescription) -> list[BodyPlacement]:
    """Placement of every link (index k-1 for link k) in its predecessor's frame."""
    out = [
        BodyPlacement(
            tuple(float(v) for v in model.mount.position_m),
            tuple(float(v) for v in model.mount.quaternion_wxyz),
        )
    ]
    ident = (1.0, 0.0, 0.0, 0.0)
    for link in model.links[:-1]:
        out.append(BodyPlacement((0.0, 0.0, float(link.length_m)), ident))
    return out


def tip_origin(model: ModelDescription) -> tuple[float, float, float]:
    """Origin of the tip frame in the last link's frame (m): ``(0, 0, L_N) + tip.offset_m``."""
    off = np.array(model.tip.offset_m, dtype=float)
    off[2] += model.links[-1].length_m
    return tuple(float(v) for v in off)


@dataclass(frozen=True)
class ContactCapsule:
    """An arm contact capsule in its body's frame: link ``link`` (1..N; the tip's is on the
    last link), axis from ``start_m`` to ``end_m``, radius ``radius_m``."""

    name: str
    link: int
    start_m: tuple[float, float, float]
    end_m: tuple[float, float, float]
    radius_m: float


def contact_capsules(model: ModelDescription) -> list[ContactCapsule]:
    """The arm's contact capsules (docs/contact.md): every link's, then the tip's."""
    radii = model.contact_radii_m()
    out = [
        ContactCapsule(f"link{k}_contact", k, (0.0, 0.0, 0.0), (0.0, 0.0, link.length_m),
                       radii[k - 1])
        for k, link in enumerate(model.links, start=1)
    ]  # fmt: skip
    end = tip_origin(model)
    start = (end[0], end[1], end[2] - model.environment.arm.tip_length_m)
    out.append(ContactCapsule("tip_contact", model.n_links, start, end, radii[-1]))
    return out


def straight_path_length(model: ModelDescription, rope_index: int) -> float:
    """Path length (m) of a driving rope at the straight configuration (zero joint angles)."""
    poses = straight_body_poses(model)
    rope = model.driving_ropes[rope_index]
    pts = [poses[p.body][1] + poses[p.body][0] @ np.array(p.position_m) for p in rope.points]
    return float(sum(np.linalg.norm(b - a) for a, b in itertools.pairwise(pts)))


def hooke_ropes(model: ModelDescription) -> list[HookeRope]:
    """Every driving rope as the frictionless Hooke spring a MuJoCo cable can express."""
    out = []
    for r, rope in enumerate(model.driving_ropes):
        ls = straight_path_length(model, r)
        ea = rope.axial_stiffness_n
        l0 = float(unstretched_length(ls, ea, rope.pretension_n, ElasticityLaw.HOOKE))
        pts = tuple((p.body, tuple(float(v) for v in p.position_m)) for p in rope.points)
        out.append(HookeRope(r, rope.name, pts, ls, l0, ea / l0))
    return out


def springs(model: ModelDescription) -> list[Spring]:
    """Every connecting-rope spring: neighbouring joints of one group, per axis, in the order
    of ``Topology.coupled_pairs`` (group, pair, axis)."""
    out, k0 = [], 0
    for g, group in enumerate(model.groups):
        rope = group.connecting_rope
        kc = rope.stiffness_n_m_per_rad
        for j in range(len(group.links) - 1):
            for axis in (0, 1):
                i0, i1 = 2 * (k0 + j) + axis, 2 * (k0 + j + 1) + axis
                out.append(Spring(g, i0, i1, kc, kc * rope.damping_s))
        k0 += len(group.links)
    return out


def approximations(model: ModelDescription) -> list[str]:
    """What an export leaves out or changes for this model (one sentence each)."""
    notes = []
    paper = [r.name for r in model.driving_ropes if r.law != ElasticityLaw.HOOKE]
    if paper:
        notes.append(
            f"{len(paper)} driving rope(s) use the paper's elasticity law; they are exported "
            "with Hooke's law on the unstretched length (same pretension, tensions differ by "
            "terms of the order of the strain)"
        )
    if any(f > 0.0 for r in model.driving_ropes for f in r.friction):
        notes.append("capstan friction of the driving ropes is left out (frictionless ropes)")
    return notes


# ----------------------------------------------------------------------- visual shapes
def equivalent_box_m(mass_kg: float, inertia_kg_m2) -> tuple[float, float, float]:
    """Edge lengths (m, along x, y, z) of the uniform box of the body's mass with the
    diagonal of its inertia (visual only; clamped to 1 mm)."""
    i = np.diag(np.array(inertia_kg_m2, dtype=float))
    sq = [6.0 * (i[(a + 1) % 3] + i[(a + 2) % 3] - i[a]) / mass_kg for a in range(3)]
    return tuple(math.sqrt(max(s, 1e-6)) for s in sq)  # type: ignore[return-value]


def equivalent_radius_m(mass_kg: float, inertia_kg_m2, length_m: float) -> float:
    """Radius (m) of the solid cylinder of the link's mass with its axial inertia I_zz
    (visual only; between 1 mm and half the link length)."""
    izz = float(np.array(inertia_kg_m2, dtype=float)[2, 2])
    r = math.sqrt(max(2.0 * izz / mass_kg, 0.0))
    return min(max(r, 1e-3), 0.5 * length_m)


def quat_to_rpy(q: tuple[float, float, float, float]) -> tuple[float, float, float]:
    """URDF roll, pitch, yaw (rad) of a quaternion (w, x, y, z): R = Rz(yaw) Ry(pitch)
    Rx(roll)."""
    from ..dynamics.rotations import quat_to_matrix

    r = quat_to_matrix(np.array(q, dtype=float))
    pitch = math.asin(max(-1.0, min(1.0, -r[2, 0])))
    if abs(r[2, 0]) < 1.0 - 1e-12:
        roll = math.atan2(r[2, 1], r[2, 2])
        yaw = math.atan2(r[1, 0], r[0, 0])
    else:  # gimbal lock: put everything into yaw
        roll = 0.0
        yaw = math.atan2(-r[0, 1], r[1, 1])
    return roll, pitch, yaw


def fmt(values) -> str:
    """Space-separated shortest round-trip text of floats (exact in MuJoCo and URDF; -0.0
    written as 0.0)."""
    if np.isscalar(values):
        values = [values]
    return " ".join(repr(float(v) + 0.0) for v in values)
