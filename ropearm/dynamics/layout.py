"""Named layouts of the flat vectors the generated functions take and give.

* state ``x = [q, v]``: ``q = [r (3, world, m), quat (4, w x y z, platform to world),
  joint angles (2N, rad: alpha_1, beta_1, alpha_2, ...)]``; ``v = [platform linear velocity of
  the platform frame origin (3, platform frame, m/s), platform angular velocity (3, platform
  frame, rad/s), joint rates (2N, rad/s)]``. The reduced formulation of the rigid variants
  has group angles and rates (alpha_g, beta_g per group) instead of the joint ones.
* input ``u = [drive (n_ropes), drive_rate (n_ropes), platform force (3, world, N),
  platform torque (3, world, N*m), tip force (3, world, N), tip torque (3, world, N*m)]``;
  ``drive`` is the motor reel-in length l_drive (m) or, for the ``rigid`` variant, the motor
  tension (N).
  The platform wrench acts at the platform frame origin, the tip wrench at the tip frame
  origin.
* parameters ``p``: see :func:`parameter_layout`.
* outputs ``y``: see :func:`output_layout` (declared in :mod:`.outputs`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from .outputs import output_blocks
from .topology import Topology


@dataclass(frozen=True)
class Layout:
    """An ordered list of named blocks in one flat vector."""

    blocks: tuple[tuple[str, tuple[int, ...]], ...]

    @property
    def size(self) -> int:
        return sum(int(np.prod(s)) for _, s in self.blocks)

    def offsets(self) -> dict[str, tuple[int, tuple[int, ...]]]:
        out, k = {}, 0
        for name, shape in self.blocks:
            out[name] = (k, shape)
            k += int(np.prod(shape))
        return out

    def slice(self, name: str) -> slice:
        k, shape = self.offsets()[name]
        return slice(k, k + int(np.prod(shape)))

    def shape(self, name: str) -> tuple[int, ...]:
        return self.offsets()[name][1]

    def pack(self, values: Mapping[str, object]) -> np.ndarray:
        out = np.zeros(self.size)
        for name, (k, shape) in self.offsets().items():
            arr = np.asarray(values[name], dtype=float).reshape(-1)
            if arr.size != int(np.prod(shape)):
                raise ValueError(f"{name}: expected {int(np.prod(shape))} values, got {arr.size}")
            out[k : k + arr.size] = arr
        return out

    def unpack(self, vec) -> dict[str, object]:
        """Slices of ``vec`` (numpy or CasADi) by block name, flat."""
        return {
            name: vec[k : k + int(np.prod(shape))] for name, (k, shape) in self.offsets().items()
        }

    def names(self) -> list[str]:
        """One name per scalar, for example ``links.mass[3]`` or ``tip.com[2]``."""
        out = []
        for name, shape in self.blocks:
            n = int(np.prod(shape))
            if n == 1 and shape in ((), (1,)):
                out.append(name)
            else:
                out.extend(f"{name}[{i}]" for i in range(n))
        return out


#: SI unit of every state block (None: the unit quaternion, dimensionless)
STATE_BLOCK_UNITS: dict[str, str | None] = {
    "position": "m",
    "quaternion": None,
    "joint_angles": "rad",
    "group_angles": "rad",
    "linear_velocity": "m/s",
    "angular_velocity": "rad/s",
    "joint_rates": "rad/s",
    "group_rates": "rad/s",
}


def state_layout(top: Topology) -> Layout:
    """Full coordinates, or group coordinates (alpha_g, beta_g per group) if reduced."""
    n = top.n_coordinates
    ang, rate = (
        ("group_angles", "group_rates")
        if top.formulation == "reduced"
        else ("joint_angles", "joint_rates")
    )
    return Layout(
        (
            ("position", (3,)),
            ("quaternion", (4,)),
            (ang, (n,)),
            ("linear_velocity", (3,)),
            ("angular_velocity", (3,)),
            (rate, (n,)),
        )
    )


def input_layout(top: Topology) -> Layout:
    """``drive``: motor reel-in length (m) of every rope, or for the ``rigid`` variant its
    motor tension (N); ``drive_rate``: its time derivative."""
    nr = top.n_ropes
    return Layout(
        (
            ("drive", (nr,)),
            ("drive_rate", (nr,)),
            ("platform_force", (3,)),
            ("platform_torque", (3,)),
            ("tip_force", (3,)),
            ("tip_torque", (3,)),
        )
    )


def parameter_layout(top: Topology) -> Layout:
    """Every number of a model description, derived quantities excluded.

    Inertias are packed as (xx, yy, zz, xy, xz, yz) about the centre of mass in the body's
    frame; ``mount.rotation`` is the 3x3 rotation (row major) of joint 1's frame in the platform
    frame at zero angles; ``stabilization.alpha``/``beta`` are the Baumgarte gains (1/s,
    1/s^2) of the expansion formulation. The elasticity laws are not parameters: they belong
    to the topology (:attr:`Topology.laws`).

    With obstacles (:attr:`Topology.obstacles`; none: these blocks are absent and the layout
    is an arm's alone): ``arm.radius`` (m) of every contact capsule (links, then the tip),
    ``arm.tip_length`` (m), and per obstacle its local origin ``obstacles.position`` (m)
    and rotation ``obstacles.rotation`` (row major) in its frame, ``obstacles.size`` (m,
    :attr:`~ropearm.model.environment.Obstacle.size_vector`) and its contact law:
    ``obstacles.stiffness`` (N/m^n), ``obstacles.exponent``, ``obstacles.damping`` (s/m),
    ``obstacles.friction``, ``obstacles.velocity_eps`` (m/s).
    """
    n, g, nr = top.n_links, top.n_groups, top.n_ropes
    npts = sum(len(b) for b in top.rope_bodies)
    nint = sum(len(b) - 2 for b in top.rope_bodies)
    return Layout(
        (
            ("platform.mass", (1,)),
            ("platform.com", (3,)),
            ("platform.inertia", (6,)),
            ("mount.position", (3,)),
            ("mount.rotation", (9,)),
            ("links.length", (n,)),
            ("links.mass", (n,)),
            ("links.com", (n, 3)),
            ("links.inertia", (n, 6)),
            ("tip.mass", (1,)),
            ("tip.com", (3,)),
            ("tip.inertia", (6,)),
            ("tip.offset", (3,)),
            ("groups.area", (g,)),
            ("groups.youngs_modulus", (g,)),
            ("groups.joint_radius", (g,)),
            ("groups.spring_length", (g,)),
            ("groups.damping", (g,)),
            ("ropes.youngs_modulus", (nr,)),
            ("ropes.area", (nr,)),
            ("ropes.pretension", (nr,)),
            ("ropes.velocity_eps", (nr,)),
            ("ropes.points", (npts, 3)),
            ("ropes.friction", (max(nint, 0),)),
            ("angle_eps", (1,)),
            ("stabilization.alpha", (1,)),
            ("stabilization.beta", (1,)),
            *contact_parameter_blocks(top),
        )
    )


#: the contact law's parameter blocks, in the order of :data:`ropearm.dynamics.contact.LAW`
CONTACT_LAW_BLOCKS = (
    "obstacles.stiffness",
    "obstacles.exponent",
    "obstacles.damping",
    "obstacles.friction",
    "obstacles.velocity_eps",
)


def contact_parameter_blocks(top: Topology) -> tuple[tuple[str, tuple[int, ...]], ...]:
    """The parameter blocks of the environment (none without obstacles)."""
    no = top.n_obstacles
    if not no:
        return ()
    return (
        ("arm.radius", (top.n_capsules,)),
        ("arm.tip_length", (1,)),
        ("obstacles.position", (no, 3)),
        ("obstacles.rotation", (no, 9)),
        ("obstacles.size", (no, 3)),
        *((name, (no,)) for name in CONTACT_LAW_BLOCKS),
    )


def output_layout(top: Topology) -> Layout:
    """Diagnostic outputs: the blocks declared in :data:`~ropearm.dynamics.outputs.OUTPUTS`
    (name, shape, unit, frame and description of each), in its order."""
    return Layout(output_blocks(top))


def _inertia6(m) -> list[float]:
    m = np.asarray(m, dtype=float)
    return [m[0, 0], m[1, 1], m[2, 2], m[0, 1], m[0, 2], m[1, 2]]


BAUMGARTE_RATE = 10.0  # rad/s: a critically damped constraint error, 2 x 10 /s and 10^2 /s^2


def pack_parameters(
    model, top: Topology | None = None, baumgarte_rate: float = BAUMGARTE_RATE
) -> np.ndarray:
    """The parameter vector of a :class:`~ropearm.model.ModelDescription`."""
    from .rotations import quat_to_matrix

    top = top or Topology.of(model)
    if top.laws != tuple(r.law for r in model.driving_ropes):
        raise ValueError(
            "topology: its elasticity laws differ from the description's; make the topology "
            "from this description (Topology.of)"
        )
    links = model.links
    conn = [g.connecting_rope for g in model.groups]
    ropes = model.driving_ropes
    values = {
        "platform.mass": model.platform.mass_kg,
        "platform.com": model.platform.com_m,
        "platform.inertia": _inertia6(model.platform.inertia_kg_m2),
        "mount.position": model.mount.position_m,
        "mount.rotation": quat_to_matrix(np.array(model.mount.quaternion_wxyz)).reshape(-1),
        "links.length": [lk.length_m for lk in links],
        "links.mass": [lk.mass_kg for lk in links],
        "links.com": [lk.com_m for lk in links],
        "links.inertia": [_inertia6(lk.inertia_kg_m2) for lk in links],
        "tip.mass": model.tip.mass_kg,
        "tip.com": model.tip.com_m,
        "tip.inertia": _inertia6(model.tip.inertia_kg_m2),
        "tip.offset": model.tip.offset_m,
        "groups.area": [c.area_m2 for c in conn],
        "groups.youngs_modulus": [c.youngs_modulus_pa for c in conn],
        "groups.joint_radius": [c.joint_radius_m for c in conn],
        "groups.spring_length": [c.length_m for c in conn],
        "groups.damping": [c.damping_s for c in conn],
        "ropes.youngs_modulus": [r.youngs_modulus_pa for r in ropes],
        "ropes.area": [r.area_m2 for r in ropes],
        "ropes.pretension": [r.pretension_n for r in ropes],
        "ropes.velocity_eps": [r.velocity_eps_m_s for r in ropes],
        "ropes.points": [p.position_m for r in ropes for p in r.points] or np.zeros((0, 3)),
        "ropes.friction": [f for r in ropes for f in r.friction],
        "angle_eps": model.angle_eps_rad,
        "stabilization.alpha": 2.0 * baumgarte_rate,
        "stabilization.beta": baumgarte_rate**2,
    }
    if top.obstacles:
        if top.obstacles != tuple((o.shape, o.frame) for o in model.obstacles):
            raise ValueError(
                "topology: its obstacles differ from the description's; make the topology "
                "from this description (Topology.of)"
            )
        values.update(contact_parameters(model))
    return parameter_layout(top).pack(values)


def contact_parameters(model) -> dict[str, object]:
    """The values of :func:`contact_parameter_blocks` of a description with obstacles."""
    from .rotations import quat_to_matrix

    obstacles = model.obstacles
    law = [o.contact for o in obstacles]
    return {
        "arm.radius": model.contact_radii_m(),
        "arm.tip_length": model.environment.arm.tip_length_m,
        "obstacles.position": [o.position_m for o in obstacles],
        "obstacles.rotation": [
            quat_to_matrix(np.array(o.quaternion_wxyz)).reshape(-1) for o in obstacles
        ],
        "obstacles.size": [o.size_vector for o in obstacles],
        "obstacles.stiffness": [c.stiffness_n_per_m_n for c in law],
        "obstacles.exponent": [c.exponent for c in law],
        "obstacles.damping": [c.damping_s_per_m for c in law],
        "obstacles.friction": [c.friction for c in law],
        "obstacles.velocity_eps": [c.velocity_eps_m_s for c in law],
    }
