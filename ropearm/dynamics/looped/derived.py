"""Derived parameters of the looped code: what depends on the parameters only, computed
once per parameter set by ``ropearm_derived(p) -> d`` with loops over links and divisions.

``d`` holds the spatial inertias of the platform and the links (the last link with the tip;
10 numbers each, node origin, node frame), the connecting-rope stiffness of every group
(N*m/rad), the unstretched length of every driving rope (m) and the length (m) and unit
vector of every inner division, and the two points of every division across a joint (m, body
frames; gathered once here instead of at every evaluation).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from .. import spatial as sp
from ..chain import composite_with_tip
from ..layout import parameter_layout
from ..ropes import connecting_stiffness
from ..topology import Topology
from .chain_kernels import INERTIA, inertia_numbers
from .indexing import RopeIndex, by_law
from .packing import Pack, flat3
from .rope_kernels import inner_division_kernel, straight_length_kernel, unstretched_kernel
from .segments import rope_sums

SX, MX = ca.SX, ca.MX


def derived_pack(top: Topology, index: RopeIndex) -> Pack:
    return Pack(
        ("inertia", INERTIA * (top.n_links + 1)),
        ("kc", top.n_groups),
        ("l0", top.n_ropes),
        ("inner_length", len(index.inner)),
        ("inner_u", 3 * len(index.inner)),
        ("cross_loc0", 3 * len(index.cross)),
        ("cross_loc1", 3 * len(index.cross)),
    )


def _body_kernel() -> ca.Function:
    mass, com, icom = SX.sym("mass"), SX.sym("com", 3), SX.sym("inertia", 6)
    body = sp.SpatialInertia.from_com(mass, com, sp.sym_from6(icom))
    return ca.Function("ropearm_k_body", [mass, com, icom], [inertia_numbers(body)])


def _tip_link_kernel() -> ca.Function:
    mass, com, icom = SX.sym("mass"), SX.sym("com", 3), SX.sym("inertia", 6)
    mt, ct, it = SX.sym("tip_mass"), SX.sym("tip_com", 3), SX.sym("tip_inertia", 6)
    origin = SX.sym("tip_origin", 3)
    m, c, i = composite_with_tip(mass, com, sp.sym_from6(icom), mt, origin + ct, sp.sym_from6(it))
    body = sp.SpatialInertia.from_com(m, c, i)
    return ca.Function(
        "ropearm_k_tip_link", [mass, com, icom, mt, ct, it, origin], [inertia_numbers(body)]
    )


def joint_frames(top: Topology, par: dict, straight: bool = False) -> tuple[MX, MX]:
    """The offset (3 x n, m) and fixed rotation (9 x n, column major) of every joint: joint 1
    at the mount, joint k + 1 at the end of link k; ``straight``: the joint rotations at zero
    angles (the mount rotation for joint 1, identity after)."""
    n = top.n_links
    lengths = par["links.length"]
    after = [ca.vertcat(MX.zeros(2, n - 1), ca.reshape(lengths[0 : n - 1], 1, n - 1))]
    offsets = ca.horzcat(par["mount.position"], *(after if n > 1 else []))
    mount = flat3(ca.transpose(ca.reshape(par["mount.rotation"], 3, 3)))
    fixed = ca.horzcat(mount, ca.repmat(MX(np.eye(3).reshape(9, 1)), 1, n - 1))
    return offsets, fixed


def rope_points(par: dict) -> MX:
    """The rope points as a 3 x n_points matrix (body frames, m)."""
    flat = par["ropes.points"]
    return ca.reshape(flat, 3, flat.numel() // 3)


def derived_function(top: Topology, index: RopeIndex) -> ca.Function:
    """``ropearm_derived(p) -> d`` of the looped code."""
    p = MX.sym("p", parameter_layout(top).size)
    par = parameter_layout(top).unpack(p)
    n = top.n_links
    pack = derived_pack(top, index)
    platform = _body_kernel()(par["platform.mass"], par["platform.com"], par["platform.inertia"])
    com = ca.reshape(par["links.com"], 3, n)
    icom = ca.reshape(par["links.inertia"], 6, n)
    mass = ca.transpose(par["links.mass"])
    links = (
        _body_kernel().map(n - 1)(mass[:, : n - 1], com[:, : n - 1], icom[:, : n - 1])
        if n > 1
        else MX(INERTIA, 0)  # the one link carries the tip
    )
    tip_origin = ca.vertcat(0, 0, par["links.length"][n - 1]) + par["tip.offset"]
    tip_link = _tip_link_kernel()(
        mass[:, n - 1], com[:, n - 1], icom[:, n - 1], par["tip.mass"], par["tip.com"],
        par["tip.inertia"], tip_origin,
    )  # fmt: skip
    kc = connecting_stiffness(
        par["groups.area"],
        par["groups.youngs_modulus"],
        par["groups.joint_radius"],
        par["groups.spring_length"],
    )
    points = rope_points(par)
    inner_l, inner_u = _inner_divisions(index, points)
    l0 = _unstretched_lengths(top, index, par, points, inner_l)
    loc0, loc1 = cross_points(index, points)
    d = pack.join(
        {
            "inertia": ca.vec(ca.horzcat(platform, links, tip_link)),
            "kc": kc,
            "l0": l0,
            "inner_length": ca.vec(inner_l),
            "inner_u": ca.vec(inner_u),
            "cross_loc0": ca.vec(loc0),
            "cross_loc1": ca.vec(loc1),
        }
    )
    return ca.Function("ropearm_derived", [p], [d], ["p"], ["d"])


def cross_points(index: RopeIndex, points: MX) -> tuple[MX, MX]:
    """Start and end point (3 x n, m, body frames) of every division across a joint."""
    return (
        points[:, [index.start_point[g] for g in index.cross]],
        points[:, [index.end_point[g] for g in index.cross]],
    )


def _inner_divisions(index: RopeIndex, points: MX) -> tuple[MX, MX]:
    """Length (1 x n) and unit vector (3 x n) of every inner division."""
    if not index.inner:
        return MX(1, 0), MX(3, 0)
    loc0 = points[:, [index.start_point[g] for g in index.inner]]
    loc1 = points[:, [index.end_point[g] for g in index.inner]]
    return inner_division_kernel().map(len(index.inner))(loc0, loc1)


def _unstretched_lengths(top: Topology, index: RopeIndex, par: dict, points: MX, inner_l: MX) -> MX:
    """l0 (m) of every rope from its path length at the straight configuration."""
    offsets, fixed = joint_frames(top, par)
    cols = [index.end_body[g] - 1 for g in index.cross]
    straight_cross = straight_length_kernel().map(len(cols))(
        fixed[:, cols], offsets[:, cols], *cross_points(index, points)
    )
    per_division = ca.horzcat(straight_cross, inner_l)[:, index.cross_then_inner()]
    straight = rope_sums(per_division, index)
    e, a, t0 = par["ropes.youngs_modulus"], par["ropes.area"], par["ropes.pretension"]
    columns = [ca.transpose(v) for v in (straight, e, a, t0)]
    return ca.transpose(by_law(top, unstretched_kernel, columns))
