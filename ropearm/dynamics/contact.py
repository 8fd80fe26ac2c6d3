"""Contact between the arm's capsules and the obstacles (MODEL.md section 7), written once.

One capsule-obstacle pair (:func:`pair_contact`): the signed distance, normal and witness
points of :mod:`.distance`, the relative velocity of the two bodies at the contact point, and
the contact law

* penetration ``delta = -distance`` (m), ``d(delta)/dt = -v_rel . normal`` (m/s);
* normal force ``f_n = max(0, k delta^n (1 + 1.5 c d(delta)/dt))`` (N) for ``delta > 0``,
  else 0: the contact never pulls;
* friction ``f_t = -mu f_n tanh(|v_t| / v_eps) v_t / |v_t|`` (N) with ``v_t`` the tangential
  relative velocity (the capstan law's regularisation);
* potential ``k delta^(n+1) / (n+1)`` (J) for ``delta > 0``, else 0.

The force ``F = f_n normal + f_t`` acts on the arm's body at the contact point (world
frame), half way between the two witness points; a platform-fixed obstacle takes ``-F`` at
the same point, so the pair's wrench is internal and momentum is kept exactly. The normal
force is exactly minus the potential's gradient: the material velocity of the arm's body
along the normal is the same at its witness point and at the contact point (they differ
along the normal).

The last link carries two capsules (its own and the tip's): per obstacle only the deeper of
the two is in contact (:func:`deeper_of`).

The unrolled graph (:mod:`.symbolic`) calls :func:`pair_contact` in a loop over capsules and
obstacles; the looped one (:mod:`.looped.model`) maps :func:`pair_kernel` (the same
expressions as a function) over the capsules, one call per obstacle. Both are O(capsules x
obstacles).

Conventions: an obstacle's pose parameters are its local origin and rotation (local to its
frame, row major in the parameter vector), its ``size`` 3-vector that of
:attr:`~ropearm.model.environment.Obstacle.size_vector`; the arm capsule's axis is the
segment ``[a, b]`` given in its body's coordinates.
"""

from __future__ import annotations

from typing import NamedTuple

import casadi as ca

from . import distance as dist
from .spatial import force_to_child

SX = ca.SX

#: the contact law's parameters of one obstacle, in this order (the ``obstacles.*`` blocks
#: of the parameter vector)
LAW = ("stiffness", "exponent", "damping", "friction", "velocity_eps")


class BodyMotion(NamedTuple):
    """A body's pose and twist: rotation body to world, origin (world, m), angular velocity
    (rad/s) and origin velocity (m/s), both in body coordinates."""

    rot: SX
    pos: SX
    w: SX
    v: SX

    def point_velocity(self, x: SX) -> SX:
        """The velocity (world, m/s) of the body's material point at ``x`` (world, m)."""
        return ca.mtimes(self.rot, self.v + ca.cross(self.w, ca.mtimes(self.rot.T, x - self.pos)))

    def wrench_at(self, force: SX, x: SX) -> tuple[SX, SX]:
        """A world force (N) at the world point ``x`` as the body's moment about its origin
        (N*m) and force (N), body coordinates."""
        n, f = force_to_child(SX.zeros(3, 1), force, self.rot)
        return n + ca.cross(ca.mtimes(self.rot.T, x - self.pos), f), f


class PairContact(NamedTuple):
    """One capsule-obstacle pair: signed distance (m), unit normal (obstacle to arm, world),
    contact point (world, m), force on the arm (world, N), its normal part f_n (N) and the
    contact potential (J)."""

    distance: SX
    normal: SX
    point: SX
    force: SX
    normal_force: SX
    energy: SX


def obstacle_in_world(frame: str, pos: SX, rot: SX, platform: BodyMotion) -> tuple[SX, SX]:
    """An obstacle's local origin and rotation (local to world) from its parameters (local to
    its frame: the world or the platform)."""
    if frame == "world":
        return pos, rot
    return platform.pos + ca.mtimes(platform.rot, pos), ca.mtimes(platform.rot, rot)


def proximity(shape: str, a: SX, b: SX, r: SX, c: SX, rot: SX, size: SX) -> dist.Proximity:
    """:mod:`.distance`'s pair function for ``shape`` (world frame) at an obstacle whose local
    origin is ``c`` and rotation ``rot`` (local to world)."""
    ez = rot[:, 2]
    if shape == "halfspace":
        return dist.capsule_halfspace(a, b, r, c, ez)
    if shape == "sphere":
        return dist.capsule_sphere(a, b, r, c, size[0])
    if shape == "capsule":
        return dist.capsule_capsule(a, b, r, c - size[1] * ez, c + size[1] * ez, size[0])
    if shape == "box":
        return dist.capsule_box(a, b, r, c, rot, size)
    raise ValueError(f"shape: must be one of halfspace, sphere, capsule, box, got {shape!r}")


def positive_power(x: SX, n: SX) -> SX:
    """``x^n`` for ``x > 0``, else 0, with finite derivatives in ``x`` and ``n`` everywhere."""
    pos = x > 0
    return ca.if_else(pos, ca.exp(n * ca.log(ca.if_else(pos, x, 1))), 0)


def friction_gain(speed: SX, v_eps: SX) -> SX:
    """``tanh(speed / v_eps) / speed`` (s/m), its limit ``1 / v_eps`` at zero speed."""
    x = speed / v_eps
    small = x < 1e-4
    return ca.if_else(small, (1 - x * x / 3) / v_eps, ca.tanh(x) / ca.if_else(small, 1, speed))


def contact_law(delta: SX, delta_rate: SX, v_t: SX, law: dict) -> tuple[SX, SX, SX]:
    """``(f_n, f_t, energy)``: the normal force (N, >= 0), the friction force (world, N) and
    the potential (J) at the penetration ``delta`` (m), its rate (m/s) and the tangential
    relative velocity ``v_t`` (world, m/s)."""
    k, n = law["stiffness"], law["exponent"]
    f_n = ca.fmax(0, k * positive_power(delta, n) * (1 + 1.5 * law["damping"] * delta_rate))
    f_t = -law["friction"] * f_n * friction_gain(dist.norm(v_t), law["velocity_eps"]) * v_t
    energy = k * positive_power(delta, n + 1) / (n + 1)
    return f_n, f_t, energy


def pair_contact(
    shape: str,
    frame: str,
    body: BodyMotion,
    a: SX,
    b: SX,
    r: SX,
    obstacle: dict,
    platform: BodyMotion,
) -> PairContact:
    """The contact of the capsule ``[a, b]`` (body coordinates, m) of radius ``r`` (m) on
    ``body`` with one obstacle (``shape``, ``frame``; its parameters ``obstacle``:
    ``position``, ``rotation`` (3 x 3, local to its frame), ``size`` and the :data:`LAW`
    entries)."""
    c, rot = obstacle_in_world(frame, obstacle["position"], obstacle["rotation"], platform)
    aw = body.pos + ca.mtimes(body.rot, a)
    bw = body.pos + ca.mtimes(body.rot, b)
    prox = proximity(shape, aw, bw, r, c, rot, obstacle["size"])
    point = 0.5 * (prox.point_arm + prox.point_obstacle)
    v_rel = body.point_velocity(point)
    if frame == "platform":
        v_rel = v_rel - platform.point_velocity(point)
    v_n = ca.dot(v_rel, prox.normal)
    f_n, f_t, energy = contact_law(-prox.distance, -v_n, v_rel - v_n * prox.normal, obstacle)
    force = f_n * prox.normal + f_t
    return PairContact(prox.distance, prox.normal, point, force, f_n, energy)


# --- the looped graph's kernel -----------------------------------------------------------

#: the kernel's per-obstacle parameter column: position (3), rotation (9, row major), size
#: (3) and the law (5)
OBSTACLE_COLUMN = 3 + 9 + 3 + len(LAW)


def obstacle_of_column(col: SX) -> dict:
    """The obstacle parameters of :func:`pair_contact` from a :data:`OBSTACLE_COLUMN`."""
    out = {
        "position": col[0:3],
        "rotation": ca.reshape(col[3:12], 3, 3).T,
        "size": col[12:15],
    }
    out.update({name: col[15 + i] for i, name in enumerate(LAW)})
    return out


def pair_kernel(shape: str, frame: str) -> ca.Function:
    """:func:`pair_contact` as a function of one capsule (its body's rotation, column major,
    origin, twist; the capsule's ends in body coordinates and its radius), the obstacle's
    :data:`OBSTACLE_COLUMN` and the platform's motion, to the arm body's wrench (moment,
    force; body coordinates), the platform's reaction wrench (platform coordinates; zero for
    a world-fixed obstacle), the distance, contact point, force, normal force and energy."""
    rot, pos, w, v = SX.sym("rot", 9), SX.sym("pos", 3), SX.sym("w", 3), SX.sym("v", 3)
    a, b, r = SX.sym("a", 3), SX.sym("b", 3), SX.sym("r")
    col = SX.sym("obstacle", OBSTACLE_COLUMN)
    prot, ppos, pw, pv = SX.sym("prot", 9), SX.sym("ppos", 3), SX.sym("pw", 3), SX.sym("pv", 3)
    body = BodyMotion(ca.reshape(rot, 3, 3), pos, w, v)
    platform = BodyMotion(ca.reshape(prot, 3, 3), ppos, pw, pv)
    pc = pair_contact(shape, frame, body, a, b, r, obstacle_of_column(col), platform)
    wrench = ca.vertcat(*body.wrench_at(pc.force, pc.point))
    reaction = (
        ca.vertcat(*platform.wrench_at(-pc.force, pc.point))
        if frame == "platform"
        else SX.zeros(6, 1)
    )
    return ca.Function(
        f"ropearm_k_contact_{shape}_{frame}",
        [rot, pos, w, v, a, b, r, col, prot, ppos, pw, pv],
        [wrench, reaction, pc.distance, pc.point, pc.force, pc.normal_force, pc.energy],
    )


def deeper_of(first: PairContact, second: PairContact) -> tuple[PairContact, PairContact]:
    """Two pairs of one body and obstacle (the last link's capsule and the tip's) as one
    contact at the deeper of the two: the other keeps its distance, normal and point but
    loses its force and potential, so that a body never counts the same penetration twice.
    The potential is then ``k max(delta_1, delta_2)^(n+1) / (n+1)``, the force still minus
    its gradient. Works on SX and MX."""
    second_deeper = second.distance < first.distance

    def keep(pc: PairContact, kept) -> PairContact:
        return pc._replace(
            force=ca.if_else(kept, pc.force, 0 * pc.force),
            normal_force=ca.if_else(kept, pc.normal_force, 0),
            energy=ca.if_else(kept, pc.energy, 0),
        )

    return keep(first, ca.logic_not(second_deeper)), keep(second, second_deeper)


def closest(distances, n_obstacles: int):
    """``(minimum, [capsule, obstacle])`` of the pair distances (capsule-major vector, SX or
    MX): the first pair at the minimum."""
    dmin = ca.mmin(distances)
    n = distances.numel()
    index = ca.mmin(ca.if_else(distances <= dmin, ca.DM(range(n)), n))
    capsule = ca.floor(index / n_obstacles)
    return dmin, ca.vertcat(capsule, index - capsule * n_obstacles)


__all__ = [
    "LAW",
    "OBSTACLE_COLUMN",
    "BodyMotion",
    "PairContact",
    "closest",
    "contact_law",
    "deeper_of",
    "friction_gain",
    "obstacle_in_world",
    "pair_contact",
    "pair_kernel",
    "positive_power",
    "proximity",
]
