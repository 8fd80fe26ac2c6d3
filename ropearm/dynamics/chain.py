"""The kinematic chain on CasADi SX: frames, poses, body velocities and inertias.

Node 0 is the platform (free floating). Universal joint k is two revolute nodes through one
centre: node 2k-1 about x of the predecessor (a massless cross), node 2k about y of the cross
(link k). Every node i has a parent, a joint axis, the joint's angle index, the origin
``offset`` in parent coordinates and optionally a fixed rotation before the joint rotation
(joint 1: the mount orientation).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from . import spatial as sp
from . import steps
from .derived import DerivedParameters
from .topology import Topology

SX = ca.SX


@dataclass
class Node:
    parent: int
    axis: int  # -1 platform, 0 about x, 1 about y
    joint: int  # joint-angle index or -1
    offset: SX | None
    fixed_rot: SX | None


def derived_inertia(derive: DerivedParameters, body: sp.SpatialInertia) -> sp.SpatialInertia:
    """``body`` (parameter-only expressions) with its 10 distinct numbers as derived
    parameters."""
    rot = body.rotational
    upper = ca.vertcat(rot[0, 0], rot[1, 1], rot[2, 2], rot[0, 1], rot[0, 2], rot[1, 2])
    return sp.SpatialInertia(
        derive(body.mass), derive(body.first_moment), sp.sym_from6(derive(upper))
    )


def link_node(body: int) -> int:
    """Chain node of body ``body`` (0 platform, k link k)."""
    return 2 * body


def composite_with_tip(mass, com: SX, icom: SX, mt, ct: SX, it: SX) -> tuple[SX, SX, SX]:
    """Mass (kg), centre of mass (m) and inertia about it (kg*m^2) of a link (``mass``,
    ``com``, ``icom``) and the tip rigidly fixed to it (``mt``, centre of mass ``ct``,
    inertia ``it`` about it), all in the link frame."""
    mtot = mass + mt
    cc = (mass * com + mt * ct) / mtot
    dl, dt = com - cc, ct - cc
    icom = (
        icom
        + it
        + mass * (ca.dot(dl, dl) * SX.eye(3) - ca.mtimes(dl, dl.T))
        + mt * (ca.dot(dt, dt) * SX.eye(3) - ca.mtimes(dt, dt.T))
    )
    return mtot, cc, icom


@dataclass
class ChainState:
    """Poses and velocities of every node at one state (all symbolic).

    ``rj[i]``: orientation of node i in its parent; ``rw[i]``, ``pw[i]``: world rotation and
    origin; ``w[i]``, ``v[i]``: angular and linear (origin) velocity in node coordinates;
    ``cw[i]``, ``cv[i]``: velocity-product acceleration ``v_i x (S_i qdot_i)``.
    """

    rj: list
    rw: list
    pw: list
    w: list
    v: list
    cw: list
    cv: list


class Chain:
    """Structure and parameter-dependent constants (inertias) of the chain."""

    def __init__(self, top: Topology, par: dict, derive: DerivedParameters) -> None:
        self.top = top
        self.par = par
        nodes = [Node(-1, -1, -1, None, None)]
        for k in range(top.n_links):
            if k == 0:
                off, rot = par["mount.position"], par["mount.rotation"]
            else:
                off, rot = ca.vertcat(0, 0, par["links.length"][k - 1]), None
            nodes.append(Node(len(nodes) - 1, 0, 2 * k, off, rot))
            nodes.append(Node(len(nodes) - 1, 1, 2 * k + 1, SX.zeros(3, 1), None))
        self.nodes = nodes
        self.last = link_node(top.n_links)
        self.tip_origin = ca.vertcat(0, 0, par["links.length"][top.n_links - 1]) + par["tip.offset"]
        self.inertia = self._inertias(derive)

    @property
    def n_nodes(self) -> int:
        return len(self.nodes)

    def _inertias(self, derive: DerivedParameters) -> list[sp.SpatialInertia | None]:
        """Spatial inertias at the node origins in node coordinates (None for the massless
        crosses), as derived parameters."""
        par, top = self.par, self.top
        inertia: list[sp.SpatialInertia | None] = [None] * self.n_nodes
        inertia[0] = derived_inertia(
            derive,
            sp.SpatialInertia.from_com(
                par["platform.mass"], par["platform.com"], sp.sym_from6(par["platform.inertia"])
            ),
        )
        for k in range(top.n_links):
            mass, com = par["links.mass"][k], par["links.com"][k]
            icom = sp.sym_from6(par["links.inertia"][k])
            if link_node(k + 1) == self.last:
                mass, com, icom = self._with_tip(mass, com, icom)
            inertia[link_node(k + 1)] = derived_inertia(
                derive, sp.SpatialInertia.from_com(mass, com, icom)
            )
        return inertia

    def _with_tip(self, mass, com: SX, icom: SX) -> tuple[SX, SX, SX]:
        """The last link with the tip, which is rigidly part of it: one composite body."""
        par = self.par
        return composite_with_tip(
            mass, com, icom, par["tip.mass"], self.tip_origin + par["tip.com"],
            sp.sym_from6(par["tip.inertia"]),
        )  # fmt: skip

    def joint_rotations(self, angles) -> list:
        rj = [None]
        for nd in self.nodes[1:]:
            a = angles[nd.joint]
            r = sp.rot_axis(nd.axis, ca.cos(a), ca.sin(a))
            if nd.fixed_rot is not None:
                r = ca.mtimes(nd.fixed_rot, r)
            rj.append(r)
        return rj

    def straight_rotations(self) -> list:
        """Joint rotations at zero angles (parameter-only expressions)."""
        return [None] + [
            sp.rot_axis(nd.axis, 1.0, 0.0) if nd.fixed_rot is None else nd.fixed_rot
            for nd in self.nodes[1:]
        ]

    def state(self, pos, quat, angles, lin, ang, rates) -> ChainState:
        """Forward kinematics and the outward velocity pass."""
        rj = self.joint_rotations(angles)
        rw, pw = [sp.quat_to_matrix(quat)], [pos]
        w, v = [ang], [lin]
        cw, cv = [None], [None]
        for i, nd in enumerate(self.nodes[1:], start=1):
            rw.append(ca.mtimes(rw[nd.parent], rj[i]))
            pw.append(pw[nd.parent] + ca.mtimes(rw[nd.parent], nd.offset))
            wi, vi, ci, di = steps.node_velocity(
                w[nd.parent], v[nd.parent], rj[i], nd.offset, nd.axis, rates[nd.joint]
            )
            w.append(wi)
            v.append(vi)
            cw.append(ci)
            cv.append(di)
        return ChainState(rj, rw, pw, w, v, cw, cv)

    def velocities_relative_to_platform(self, rj: list, rates) -> tuple[list, list]:
        """The outward velocity pass with the platform at rest: angular and linear velocity
        of every node (node frame) relative to the platform frame, from the joint rates
        only. Relative quantities (rope length rates) computed from these depend on the
        joint rates structurally as they do physically, not on the platform twist."""
        w, v = [SX.zeros(3, 1)], [SX.zeros(3, 1)]
        for i, nd in enumerate(self.nodes[1:], start=1):
            wi, vi = steps.node_twist(
                w[nd.parent], v[nd.parent], rj[i], nd.offset, nd.axis, rates[nd.joint]
            )
            w.append(wi)
            v.append(vi)
        return w, v

    def relative_pose(self, rj: list, a: int, b: int):
        """Orientation and origin of node b in node a's frame (a an ancestor of b)."""
        rot, pos = SX.eye(3), SX.zeros(3, 1)
        chain = []
        i = b
        while i != a:
            if i < 0:
                raise ValueError(f"node {a} is not an ancestor of node {b}")
            chain.append(i)
            i = self.nodes[i].parent
        for i in reversed(chain):
            pos = pos + ca.mtimes(rot, self.nodes[i].offset)
            rot = ca.mtimes(rot, rj[i])
        return rot, pos

    def body_to_body(self, rj: list, b0: int, b1: int):
        """(rotation, origin) of body b1's frame in body b0's frame; None for b0 == b1."""
        n0, n1 = link_node(b0), link_node(b1)
        if n0 == n1:
            return None
        if n0 < n1:
            return self.relative_pose(rj, n0, n1)
        rot, pos = self.relative_pose(rj, n1, n0)
        return rot.T, -ca.mtimes(rot.T, pos)
