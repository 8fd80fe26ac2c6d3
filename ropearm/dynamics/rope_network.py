"""Driving ropes on the chain: geometry in body frames, tensions, body wrenches.

Division j of a rope (from point j-1 to point j) is expressed in the frame of its start body,
so a division inside one body is a parameter-only (derived) constant, and a division across a
joint needs only the joint's relative pose, never world coordinates. Its pulls on the two
bodies are summed over the ropes through the joint in the start body's frame, and the pull on
the end body follows from the sum on the start body, turned into the end body's frame once per
joint. Two tension modes:

* ``elastic``: the paper's chain-of-springs law or Hooke's law, with the motor reel-in length
  as input (sliding speed towards the motor ``l_drive_rate + sum_(i<=j) dl_i/dt``);
* ``tension``: a rigid (inextensible) rope whose motor tension T_1 is the input (sliding
  speed towards the motor ``-sum_(i>j) dl_i/dt``); the capstan law distributes it; its
  energy output is ``T_1 l``, the potential of a constant tension.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca

from . import spatial as sp
from .chain import Chain, ChainState, link_node
from .derived import DerivedParameters
from .ropes import (
    capstan_coefficients,
    prescribed_motor_tension,
    regularised_angle,
    rope_tensions,
    unstretched_length,
)

SX = ca.SX


@dataclass
class RopeForces:
    tensions: list  # every division of every rope, from the motor (N)
    lengths: list  # path length of every rope (m)
    energy: SX  # elastic energy (J), or T_1 l for prescribed tensions
    wrench_n: list  # moment on every node (node frame, about its origin; N*m)
    wrench_f: list  # force on every node (node frame; N)


@dataclass
class RopePath:
    """The divisions of one rope at one state, division j from point j-1 to point j.

    ``u_start[j-1]``/``u_end[j-1]``: unit vector of division j in the frame of its start and
    end body; ``lengths`` (m); ``ldots``: length rates (m/s, only with capstan friction);
    ``straight``: the path length at the straight configuration (m, parameters only);
    ``u_inner``: parameter-only unit vectors of the divisions inside one body, by j.
    """

    u_start: list = field(default_factory=list)
    u_end: list = field(default_factory=list)
    lengths: list = field(default_factory=list)
    ldots: list = field(default_factory=list)
    straight: SX = field(default_factory=lambda: SX(0.0))
    u_inner: dict = field(default_factory=dict)


def rope_path(
    chain: Chain,
    cs: ChainState,
    bodies,
    locs,
    derive: DerivedParameters,
    zero_rj: list,
    velocities: tuple[list, list] | None = None,
    poses: dict | None = None,
) -> RopePath:
    """Division geometry of a rope through ``bodies`` at the points ``locs`` (body frames);
    the length rates (capstan friction) from ``velocities`` = (angular, linear) velocity of
    every node relative to the platform (a length rate does not depend on the frame).
    ``poses``: the relative poses of body pairs already built (shared by every rope through
    the same joint, so that the graph holds each once)."""
    path = RopePath()
    poses = {} if poses is None else poses
    for j in range(1, len(bodies)):
        b0, b1 = bodies[j - 1], bodies[j]
        if (b0, b1) not in poses:
            poses[(b0, b1)] = chain.body_to_body(cs.rj, b0, b1)
        rel = poses[(b0, b1)]
        if rel is None:  # inside one body: a derived constant
            d = locs[j] - locs[j - 1]
            path.u_inner[j] = d / ca.norm_2(d)
            path.u_start.append(derive(path.u_inner[j]))
            path.u_end.append(path.u_start[-1])
            path.lengths.append(derive(ca.norm_2(d)))
            path.ldots.append(SX(0.0))
            path.straight = path.straight + ca.norm_2(d)
            continue
        if ("straight", b0, b1) not in poses:
            poses[("straight", b0, b1)] = chain.body_to_body(zero_rj, b0, b1)
        rel0 = poses[("straight", b0, b1)]
        rot, pos = rel
        d = pos + ca.mtimes(rot, locs[j]) - locs[j - 1]
        lj = ca.sqrt(ca.dot(d, d))
        uj = d * (1.0 / lj)
        path.straight = path.straight + ca.norm_2(
            rel0[1] + ca.mtimes(rel0[0], locs[j]) - locs[j - 1]
        )
        path.u_start.append(uj)
        path.u_end.append(ca.mtimes(rot.T, uj))
        path.lengths.append(lj)
        if chain.top.capstan:
            w, v = velocities if velocities is not None else (cs.w, cs.v)
            n0, n1 = link_node(b0), link_node(b1)
            v0 = v[n0] + ca.cross(w[n0], locs[j - 1])
            v1 = v[n1] + ca.cross(w[n1], locs[j])
            path.ldots.append(ca.dot(path.u_end[-1], v1) - ca.dot(uj, v0))
    return path


def capstan_inputs(
    path: RopePath, bodies, drive_rate, mode: str, par: dict, r: int, derive: DerivedParameters
) -> dict:
    """Angles (rad), sliding speeds towards the motor (m/s), friction coefficients and the
    speed regularisation (m/s) at the interior points of rope ``r``."""
    n_div = len(bodies) - 1
    slides = []
    if mode == "elastic":
        slide = drive_rate
        for j in range(1, n_div):
            slide = slide + path.ldots[j - 1]
            slides.append(slide)
    else:
        slide = SX(0.0)
        for j in reversed(range(1, n_div)):
            slide = slide - path.ldots[j]
            slides.insert(0, slide)
    angles = []
    for j in range(1, n_div):
        if bodies[j - 1] == bodies[j] == bodies[j + 1]:
            u, w = path.u_inner[j], path.u_inner[j + 1]
            angles.append(derive(regularised_angle(u, w, par["angle_eps"])))
        else:
            angles.append(regularised_angle(path.u_end[j - 1], path.u_start[j], par["angle_eps"]))
    return {
        "angles": angles,
        "slides": slides,
        "friction": par["ropes.friction"][r],
        "v_eps": par["ropes.velocity_eps"][r],
    }


def add_division_pulls(joint_pulls: dict, bodies, locs, path: RopePath, tj) -> None:
    """Add the pull ``T_j u_j`` of every division across a joint on its start body to
    ``joint_pulls``: by (start body, end body), the sums of the pulls (N) and of their
    moments about the start body's origin (N*m), in the start body's frame
    (:func:`add_joint_pulls` adds them to the node wrenches)."""
    for j in range(1, len(bodies)):
        b0, b1 = bodies[j - 1], bodies[j]
        if b0 == b1:
            continue  # internal to one body: equal and opposite, no net wrench
        f0 = tj[j - 1] * path.u_start[j - 1]
        force, moment = joint_pulls.get((b0, b1), (SX.zeros(3, 1), SX.zeros(3, 1)))
        joint_pulls[(b0, b1)] = (force + f0, moment + ca.cross(locs[j - 1], f0))


def add_joint_pulls(rope_n: list, rope_f: list, joint_pulls: dict, poses: dict) -> None:
    """Add the summed pulls of the divisions across every joint (:func:`add_division_pulls`)
    to the node wrenches (node frame, about the node origin): on the start body as they
    are, then on the end body turned into its frame. A division pulls its end body with
    ``-f`` at its end point ``q``, and ``q x f = p x f`` for its start point ``p`` because
    ``f`` lies along ``q - p``: so the moment about the end body's origin ``o`` (start
    body's frame) is ``-(sum p x f) + o x sum f``, from the sums on the start body, one
    cross product per joint instead of one per division."""
    for (b0, _b1), (force, moment) in joint_pulls.items():
        i0 = link_node(b0)
        rope_f[i0] += force
        rope_n[i0] += moment
    for (b0, b1), (force, moment) in joint_pulls.items():
        rot, origin = poses[(b0, b1)]
        n1, f1 = sp.force_to_child(ca.cross(origin, force) - moment, -force, rot)
        i1 = link_node(b1)
        rope_f[i1] += f1
        rope_n[i1] += n1


def rope_forces(
    chain: Chain,
    cs: ChainState,
    par: dict,
    derive: DerivedParameters,
    channel,
    channel_rate,
    mode: str,
    rates=None,
) -> RopeForces:
    """Forces of all driving ropes; ``channel[r]`` is l_drive (m, ``elastic``) or T_1 (N,
    ``tension``), ``channel_rate[r]`` its rate; ``rates`` the joint rates (rad/s, needed
    with capstan friction: the slide speeds)."""
    top = chain.top
    nn = chain.n_nodes
    zero_rj = chain.straight_rotations()
    velocities = chain.velocities_relative_to_platform(cs.rj, rates) if top.capstan else None
    tensions, lengths_out, energy = [], [], SX(0.0)
    poses: dict = {}
    rope_n = [SX.zeros(3, 1) for _ in range(nn)]
    rope_f = [SX.zeros(3, 1) for _ in range(nn)]
    joint_pulls: dict = {}
    for r, bodies in enumerate(top.rope_bodies):
        locs = par["ropes.points"][r]
        path = rope_path(chain, cs, bodies, locs, derive, zero_rj, velocities, poses)
        kwargs = (
            capstan_inputs(path, bodies, channel_rate[r], mode, par, r, derive)
            if top.capstan
            else {}
        )
        if mode == "elastic":
            ea = par["ropes.youngs_modulus"][r] * par["ropes.area"][r]
            law = top.laws[r]
            l0 = derive(unstretched_length(path.straight, ea, par["ropes.pretension"][r], law))
            tj, length, e = rope_tensions(
                path.lengths, ea=ea, l0=l0, law=law, l_drive=channel[r], **kwargs
            )
        else:
            tj, length, e = prescribed_tensions(path.lengths, channel[r], **kwargs)
        tensions.extend(tj)
        lengths_out.append(length)
        energy = energy + e
        add_division_pulls(joint_pulls, bodies, locs, path, tj)
    add_joint_pulls(rope_n, rope_f, joint_pulls, poses)
    return RopeForces(tensions, lengths_out, energy, rope_n, rope_f)


def prescribed_tensions(
    lengths, t1, angles=None, slides=None, friction=None, v_eps=None
) -> tuple[list, SX, SX]:
    """Tensions (N) of a rigid rope with motor tension ``t1`` (a rope only pulls: max(t1, 0)),
    its path length (m) and the potential ``T_1 l`` (J) of the constant tension."""
    n = len(lengths)
    length = sum(lengths[1:], lengths[0])
    t1, energy = prescribed_motor_tension(t1, length)
    coeff = capstan_coefficients(n, angles, slides, friction, v_eps)
    return [coeff[j] * t1 for j in range(n)], length, energy
