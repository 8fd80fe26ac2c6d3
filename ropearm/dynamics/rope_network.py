"""Driving ropes on the chain: geometry in body frames, tensions, body wrenches.

Division j of a rope (from point j-1 to point j) is expressed in the frame of its start body,
so a division inside one body is a parameter-only (derived) constant, and a division across a
joint needs only the joint's relative pose, never world coordinates. Two tension modes:

* ``elastic``: the paper's chain-of-springs law or Hooke's law, with the motor reel-in length
  as input (sliding speed towards the motor ``l_drive_rate + sum_(i<=j) dl_i/dt``);
* ``tension``: a rigid (inextensible) rope whose motor tension T_1 is the input (sliding
  speed towards the motor ``-sum_(i>j) dl_i/dt``); the capstan law distributes it; its
  energy output is ``T_1 l``, the potential of a constant tension.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from .chain import Chain, ChainState, link_node
from .derived import DerivedParameters
from .ropes import regularised_angle, rope_tensions, unstretched_length

SX = ca.SX


@dataclass
class RopeForces:
    tensions: list  # every division of every rope, from the motor (N)
    lengths: list  # path length of every rope (m)
    energy: SX  # elastic energy (J), or T_1 l for prescribed tensions
    wrench_n: list  # moment on every node (node frame, about its origin)
    wrench_f: list  # force on every node (node frame)


def rope_forces(
    chain: Chain,
    cs: ChainState,
    par: dict,
    derive: DerivedParameters,
    channel,
    channel_rate,
    mode: str,
) -> RopeForces:
    """Forces of all driving ropes; ``channel[r]`` is l_drive (elastic) or T_1 (tension)."""
    top = chain.top
    nn = chain.n_nodes
    zero_rj = chain.straight_rotations()
    tensions, lengths_out, energy = [], [], SX(0.0)
    rope_n = [SX.zeros(3, 1) for _ in range(nn)]
    rope_f = [SX.zeros(3, 1) for _ in range(nn)]
    for r, bodies in enumerate(top.rope_bodies):
        locs = par["ropes.points"][r]
        ea = par["ropes.youngs_modulus"][r] * par["ropes.area"][r]
        n_div = len(bodies) - 1
        u_start, u_end, lengths, ldots, straight = [], [], [], [], SX(0.0)
        u_raw = {}  # parameter-only unit vectors of divisions inside one body
        for j in range(1, n_div + 1):
            b0, b1 = bodies[j - 1], bodies[j]
            rel = chain.body_to_body(cs.rj, b0, b1)
            if rel is None:
                d = locs[j] - locs[j - 1]
                u_raw[j] = d / ca.norm_2(d)
                u_start.append(derive(u_raw[j]))
                u_end.append(u_start[-1])
                lengths.append(derive(ca.norm_2(d)))
                ldots.append(SX(0.0))
                straight = straight + ca.norm_2(d)
                continue
            rel0 = chain.body_to_body(zero_rj, b0, b1)
            rot, pos = rel
            d = pos + ca.mtimes(rot, locs[j]) - locs[j - 1]
            lj = ca.sqrt(ca.dot(d, d))
            uj = d * (1.0 / lj)
            straight = straight + ca.norm_2(rel0[1] + ca.mtimes(rel0[0], locs[j]) - locs[j - 1])
            u_start.append(uj)
            u_end.append(ca.mtimes(rot.T, uj))
            lengths.append(lj)
            if top.capstan:
                n0, n1 = link_node(b0), link_node(b1)
                v0 = cs.v[n0] + ca.cross(cs.w[n0], locs[j - 1])
                v1 = cs.v[n1] + ca.cross(cs.w[n1], locs[j])
                ldots.append(ca.dot(u_end[-1], v1) - ca.dot(uj, v0))
        kwargs = {}
        if top.capstan:
            angs, slides = [], []
            if mode == "elastic":
                slide = channel_rate[r]
                for j in range(1, n_div):
                    slide = slide + ldots[j - 1]
                    slides.append(slide)
            else:
                slide = SX(0.0)
                for j in reversed(range(1, n_div)):
                    slide = slide - ldots[j]
                    slides.insert(0, slide)
            for j in range(1, n_div):
                if bodies[j - 1] == bodies[j] == bodies[j + 1]:
                    ang = derive(regularised_angle(u_raw[j], u_raw[j + 1], par["angle_eps"]))
                else:
                    ang = regularised_angle(u_end[j - 1], u_start[j], par["angle_eps"])
                angs.append(ang)
            kwargs = {
                "angles": angs,
                "slides": slides,
                "friction": par["ropes.friction"][r],
                "v_eps": par["ropes.velocity_eps"][r],
            }
        if mode == "elastic":
            l0 = derive(
                unstretched_length(straight, ea, par["ropes.pretension"][r], par["ropes.law"][r])
            )
            tj, length, e = rope_tensions(
                lengths, ea=ea, l0=l0, law=par["ropes.law"][r], l_drive=channel[r], **kwargs
            )
        else:
            tj, length, e = prescribed_tensions(lengths, channel[r], **kwargs)
        tensions.extend(tj)
        lengths_out.append(length)
        energy = energy + e
        for j in range(1, n_div + 1):
            if bodies[j - 1] == bodies[j]:
                continue  # internal to one body: equal and opposite, no net wrench
            i0, i1 = link_node(bodies[j - 1]), link_node(bodies[j])
            f0 = tj[j - 1] * u_start[j - 1]
            f1 = -tj[j - 1] * u_end[j - 1]
            rope_f[i0] += f0
            rope_n[i0] += ca.cross(locs[j - 1], f0)
            rope_f[i1] += f1
            rope_n[i1] += ca.cross(locs[j], f1)
    return RopeForces(tensions, lengths_out, energy, rope_n, rope_f)


def prescribed_tensions(lengths, t1, angles=None, slides=None, friction=None, v_eps=None):
    """Tensions of a rigid rope with motor tension ``t1`` (a rope only pulls: max(t1, 0))."""
    n = len(lengths)
    length = sum(lengths[1:], lengths[0])
    t1 = ca.fmax(t1, 0.0)
    coeff = [SX(1.0)]
    if angles is not None:
        for j in range(n - 1):
            coeff.append(coeff[-1] * ca.exp(-friction[j] * ca.tanh(slides[j] / v_eps) * angles[j]))
    else:
        coeff = coeff * n
    return [coeff[j] * t1 for j in range(n)], length, t1 * length
