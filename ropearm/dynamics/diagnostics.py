"""Diagnostic quantities of the chain on CasADi SX: energy, momentum, centre of mass.

All sums run over the bodies (platform and links; the tip is part of the last link), never the
massless crosses. World quantities are in the world frame, about the world origin unless said.
"""

from __future__ import annotations

import casadi as ca

from .chain import Chain, ChainState, link_node
from .topology import Topology

SX = ca.SX


def body_nodes(chain: Chain) -> list[int]:
    """Chain nodes of the platform and of every link, in body order."""
    return [link_node(b) for b in range(chain.top.n_links + 1)]


def body_momenta(chain: Chain, cs: ChainState) -> dict[int, tuple[SX, SX]]:
    """Momentum of every body by node: (angular about the node origin, linear), node
    coordinates (kg*m^2/s, kg*m/s)."""
    return {i: chain.inertia[i].times(cs.w[i], cs.v[i]) for i in body_nodes(chain)}


def body_kinetic_energy(w: SX, v: SX, hn: SX, hf: SX) -> SX:
    """Kinetic energy (J) ``1/2 v . I v`` of a body with twist ``(w, v)`` and momentum
    ``(hn, hf)`` (body frame)."""
    return 0.5 * (ca.dot(w, hn) + ca.dot(v, hf))


def body_world_momentum(rot: SX, pos: SX, hn: SX, hf: SX) -> tuple[SX, SX]:
    """Linear momentum (kg*m/s) and angular momentum about the world origin (kg*m^2/s) of a
    body at ``(rot, pos)`` with momentum ``(hn, hf)`` (body frame, about its origin), world
    frame."""
    lin = ca.mtimes(rot, hf)
    return lin, ca.mtimes(rot, hn) + ca.cross(pos, lin)


def body_world_first_moment(rot: SX, pos: SX, body) -> SX:
    """``m c`` (kg*m) of a body's centre of mass c in the world."""
    return body.mass * pos + ca.mtimes(rot, body.first_moment)


def kinetic_energy(cs: ChainState, momenta: dict[int, tuple[SX, SX]]) -> SX:
    """Kinetic energy (J) of the whole system, ``1/2 sum v_i . I_i v_i``."""
    ke = SX(0.0)
    for i, (hn, hf) in momenta.items():
        ke = ke + body_kinetic_energy(cs.w[i], cs.v[i], hn, hf)
    return ke


def momentum(cs: ChainState, momenta: dict[int, tuple[SX, SX]]) -> tuple[SX, SX]:
    """Linear momentum (kg*m/s) and angular momentum about the world origin (kg*m^2/s) of the
    whole system, world frame."""
    lin, ang = SX.zeros(3, 1), SX.zeros(3, 1)
    for i, (hn, hf) in momenta.items():
        body_lin, body_ang = body_world_momentum(cs.rw[i], cs.pw[i], hn, hf)
        lin = lin + body_lin
        ang = ang + body_ang
    return lin, ang


def centre_of_mass(chain: Chain, cs: ChainState) -> SX:
    """The system's centre of mass (m, world)."""
    mass, first_moment = SX(0.0), SX.zeros(3, 1)
    for i in body_nodes(chain):
        body = chain.inertia[i]
        mass = mass + body.mass
        first_moment = first_moment + body_world_first_moment(cs.rw[i], cs.pw[i], body)
    return first_moment / mass


def angular_momentum_about(point: SX, linear: SX, angular_origin: SX) -> SX:
    """Angular momentum about ``point`` (world) from the one about the world origin."""
    return angular_origin - ca.cross(point, linear)


def group_bending(top: Topology, angles: list) -> list[SX]:
    """Total bending (rad) of every group about each axis: the sum of its joint angles,
    ordered (group, axis)."""
    out = []
    for links in top.group_links():
        for axis in (0, 1):
            out.append(sum((angles[2 * k + axis] for k in links), SX(0.0)))
    return out


def _max_abs(values) -> SX:
    out = SX(0.0)
    for v in values:
        out = ca.fmax(out, ca.fabs(v))
    return out


def constraint_violation(top: Topology, angles: list, rates: list) -> SX:
    """Largest ``|theta_(k+1) - theta_k|`` (rad) and rate difference (rad/s) inside a group:
    the residual of the rigid connecting constraint."""
    pairs = [(i0, i1) for _g, i0, i1 in top.coupled_pairs()]
    return ca.vertcat(
        _max_abs([angles[j] - angles[i] for i, j in pairs]),
        _max_abs([rates[j] - rates[i] for i, j in pairs]),
    )
