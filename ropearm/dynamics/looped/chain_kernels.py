"""Kernels of the chain recursions: one universal joint (a massless cross node and a link
node) per loop step.

Each kernel calls, for the two nodes of one joint, the per-node steps of
:mod:`ropearm.dynamics.steps` that the unrolled recursions in :mod:`ropearm.dynamics.chain`
and :mod:`ropearm.dynamics.algorithms` call node by node, so the looped code does the same
arithmetic as the unrolled one. Conventions as
there: motion vectors (angular, linear), force vectors (moment about the node origin, force),
node coordinates; the cross turns about x of its parent (offset ``offset``, fixed rotation
``fixed`` before the joint rotation), the link about y of the cross (offset zero).

Every kernel comes in two kinds, as the unrolled chain's nodes do: the joint at the mount
(``mount=True``: any fixed rotation and offset, given as numbers) and the joints after it,
whose fixed rotation is the identity and whose offset is the parent link's length along z.
Their kernels take the cosines and sines of the two joint angles and that length and build
the rotations and the offset with their zeros and ones as constants, and the
velocity-product accelerations without their zero entries, so that the products cost what
they cost in the unrolled code (the articulated-body inward kernel has 602 instructions
instead of 1034).

What the outward pass hands the later passes about a joint is one packed column
(:data:`JOINT`), and what the articulated-body inward pass hands the outward one is another
(:data:`PROJECTION`): a ``mapaccum`` copies every per-step result of every step once per
level of its loop nest, one call per result, so few results per step cost less than many.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from .. import spatial as sp
from .. import steps
from ..steps import Projection
from .packing import Pack, flat3, mat3

SX = ca.SX

ZERO3 = SX.zeros(3, 1)

#: 10 numbers of a spatial inertia: mass, first moment, (xx, yy, zz, xy, xz, yz)
INERTIA = 10

POSE = Pack(("rw", 9), ("pw", 3), ("w", 3), ("v", 3))
#: the outward pass's per-step arguments: at the mount the offset (m) and fixed rotation
#: (column major), after it the parent link's length (m)
JOINT_IN = {
    True: Pack(("angle", 2), ("rate", 2), ("offset", 3), ("fixed", 9)),
    False: Pack(("angle", 2), ("rate", 2), ("length", 1)),
}
#: the velocity-product accelerations ``w x e q'`` of the cross (axis x) and the link
#: (axis y), angular and linear, without the entry on the joint axis (always zero)
RATES = Pack(("cwc", 2), ("cvc", 2), ("cwl", 2), ("cvl", 2))
#: axis of the node each entry of :data:`RATES` belongs to
RATE_AXIS = {"cwc": 0, "cvc": 0, "cwl": 1, "cvl": 1}
#: a joint's geometry: at the mount its two rotations (column major) and its offset (m),
#: after it cos and sin of its two angles and the parent link's length (m)
GEOMETRY = {
    True: Pack(("rjc", 9), ("rjl", 9), ("offset", 3)),
    False: Pack(("cs", 4), ("length", 1)),
}
#: what the later passes take about a joint: its :data:`GEOMETRY` (the first rows) and
#: :data:`RATES`
JOINT = {mount: Pack(*GEOMETRY[mount].fields, *RATES.fields) for mount in (True, False)}
ARTICULATED = Pack(("ia", 27), ("pn", 3), ("pf", 3))
PROJECTION = Pack(
    ("ua_c", 3), ("ub_c", 3), ("dd_c", 1), ("uu_c", 1),
    ("ua_l", 3), ("ub_l", 3), ("dd_l", 1), ("uu_l", 1),
)  # fmt: skip
LINK_LOAD = Pack(("inertia", INERTIA), ("fn", 3), ("ff", 3), ("w", 3), ("v", 3))
ACCEL = Pack(("aw", 3), ("av", 3))
FORCE = Pack(("n", 3), ("f", 3))


@dataclass
class JointData:
    """A joint's two rotations (cross in parent, link in cross), offset (m) and full
    velocity-product accelerations (3-vectors by :data:`RATES` name), as SX."""

    rjc: SX
    rjl: SX
    offset: SX
    rates: dict[str, SX]


def _without_axis(v: SX, axis: int) -> SX:
    """The two entries of ``v`` off the joint axis (the one on it must be a zero)."""
    if not v[axis].is_zero():
        raise AssertionError(f"velocity product: entry {axis} is not structurally zero")
    return ca.vertcat(*[v[i] for i in range(3) if i != axis])


def _with_axis(v: SX, axis: int) -> SX:
    """The 3-vector of two entries off the joint axis, zero on it."""
    entries = [v[0], v[1]]
    entries.insert(axis, SX(0))
    return ca.vertcat(*entries)


def geometry_of(mount: bool, g: dict[str, SX]) -> tuple[SX, SX, SX]:
    """The two rotations (cross in parent, link in cross) and the offset (m) of a joint
    from the blocks ``g`` of its :data:`GEOMETRY`, with their zeros and ones as constants
    after the mount."""
    if mount:
        return mat3(g["rjc"]), mat3(g["rjl"]), g["offset"]
    cs = g["cs"]
    rjc, rjl = sp.rot_axis(0, cs[0], cs[1]), sp.rot_axis(1, cs[2], cs[3])
    return rjc, rjl, ca.vertcat(0, 0, g["length"])


def joint_geometry(mount: bool) -> tuple[SX, SX, SX, SX]:
    """A symbolic :data:`GEOMETRY` column, the joint's two rotations and its offset (m)."""
    column, g = GEOMETRY[mount].sym("geometry")
    return (column, *geometry_of(mount, g))


def joint_data(mount: bool, with_rates: bool = True) -> tuple[SX, JointData]:
    """A symbolic :data:`JOINT` column and what it holds (``with_rates=False``: the
    velocity products as zeros, for unit-acceleration passes)."""
    column, j = JOINT[mount].sym("joint")
    rjc, rjl, offset = geometry_of(mount, j)
    rates = {
        name: _with_axis(j[name], RATE_AXIS[name]) if with_rates else ZERO3
        for name, _ in RATES.fields
    }
    return column, JointData(rjc, rjl, offset, rates)


def inertia_of(v: SX) -> sp.SpatialInertia:
    """The spatial inertia of its 10 numbers (see :data:`INERTIA`)."""
    return sp.SpatialInertia(v[0], v[1:4], sp.sym_from6(v[4:10]))


def inertia_numbers(body: sp.SpatialInertia) -> SX:
    """The 10 numbers of a spatial inertia, in the order of the unrolled derived parameters."""
    r = body.rotational
    return ca.vertcat(body.mass, body.first_moment, r[0, 0], r[1, 1], r[2, 2], r[0, 1], r[0, 2],
                      r[1, 2])  # fmt: skip


def articulated_flat(ia: sp.ArticulatedInertia) -> SX:
    return ca.vertcat(flat3(ia.angular), flat3(ia.coupling), flat3(ia.linear))


def articulated_of(v: SX) -> sp.ArticulatedInertia:
    return sp.ArticulatedInertia(mat3(v[0:9]), mat3(v[9:18]), mat3(v[18:27]))


def outward_kernel(relative: bool, mount: bool) -> ca.Function:
    """Forward kinematics and velocities of one joint: carry the parent link's pose and
    twist (:data:`POSE`; with ``relative`` also its twist relative to the platform, for the
    rope length rates); per step :data:`JOINT_IN` (angles in rad, rates in rad/s); gives the
    link's carry and the joint's :data:`JOINT` column."""
    carry_pack = Pack(*POSE.fields, *((("w_rel", 3), ("v_rel", 3)) if relative else ()))
    carry, c = carry_pack.sym("parent")
    step, s = JOINT_IN[mount].syms("joint")
    cos, sin = ca.cos(s["angle"]), ca.sin(s["angle"])
    rjc, rjl = sp.rot_axis(0, cos[0], sin[0]), sp.rot_axis(1, cos[1], sin[1])
    if mount:
        rjc, offset = ca.mtimes(mat3(s["fixed"]), rjc), s["offset"]
        geometry = {"rjc": flat3(rjc), "rjl": flat3(rjl), "offset": offset}
    else:
        offset = ca.vertcat(0, 0, s["length"])
        geometry = {"cs": ca.vertcat(cos[0], sin[0], cos[1], sin[1]), "length": s["length"]}
    rot = mat3(c["rw"])
    rwc, pwc = ca.mtimes(rot, rjc), c["pw"] + ca.mtimes(rot, offset)
    rate_c, rate_l = s["rate"][0], s["rate"][1]
    wc, vc, cwc, cvc = steps.node_velocity(c["w"], c["v"], rjc, offset, 0, rate_c)
    wl, vl, cwl, cvl = steps.node_velocity(wc, vc, rjl, ZERO3, 1, rate_l)
    out = {"rw": flat3(ca.mtimes(rwc, rjl)), "pw": pwc + ca.mtimes(rwc, ZERO3), "w": wl, "v": vl}
    if relative:
        wrc, vrc = steps.node_twist(c["w_rel"], c["v_rel"], rjc, offset, 0, rate_c)
        wrl, vrl = steps.node_twist(wrc, vrc, rjl, ZERO3, 1, rate_l)
        out.update({"w_rel": wrl, "v_rel": vrl})
    products = {"cwc": cwc, "cvc": cvc, "cwl": cwl, "cvl": cvl}
    joint = {
        **geometry,
        **{name: _without_axis(v, RATE_AXIS[name]) for name, v in products.items()},
    }
    return ca.Function(
        _name("outward", mount), [carry, *step], [carry_pack.join(out), JOINT[mount].join(joint)]
    )


def _name(kernel: str, mount: bool) -> str:
    return f"ropearm_k_{kernel}{'_mount' if mount else ''}"


def aba_inward_kernel(mount: bool) -> ca.Function:
    """The ABA's inward pass over one joint, from the link to the cross to the parent: carry
    the articulated inertia and bias force handed to the link by its child
    (:data:`ARTICULATED`, link coordinates); per step the link's load (:data:`LINK_LOAD`:
    inertia, applied wrench, twist), the joint torques (N*m) and the :data:`JOINT` column;
    gives the carry for the parent and the :data:`PROJECTION` column."""
    carry, c = ARTICULATED.sym("child")
    load, ld = LINK_LOAD.syms("load")
    tau = SX.sym("tau", 2)
    joint, jd = joint_data(mount)
    r = jd.rates
    body = inertia_of(ld["inertia"])
    ia_l = sp.ArticulatedInertia.of_body(body) + articulated_of(c["ia"])
    pn_l, pf_l = steps.body_bias(body, ld["w"], ld["v"], ld["fn"], ld["ff"])
    pn_l, pf_l = pn_l + c["pn"], pf_l + c["pf"]
    link, ia_up, n_up, f_up = steps.aba_inward(
        ia_l, pn_l, pf_l, 1, tau[1], r["cwl"], r["cvl"], jd.rjl, ZERO3
    )
    # the cross: massless, no applied wrench (as the unrolled chain's cross node)
    ia_c = sp.ArticulatedInertia.of_body(None) + ia_up
    pn_c, pf_c = steps.body_bias(None, None, None, ZERO3, ZERO3)
    pn_c, pf_c = pn_c + n_up, pf_c + f_up
    cross, ia_p, pn_p, pf_p = steps.aba_inward(
        ia_c, pn_c, pf_c, 0, tau[0], r["cwc"], r["cvc"], jd.rjc, jd.offset
    )
    out = {f"{k}_c": v for k, v in cross._asdict().items()}
    out.update({f"{k}_l": v for k, v in link._asdict().items()})
    carry_out = ARTICULATED.join({"ia": articulated_flat(ia_p), "pn": pn_p, "pf": pf_p})
    return ca.Function(
        _name("aba_inward", mount),
        [carry, *load, tau, joint],
        [carry_out, PROJECTION.join(out)],
    )


def aba_outward_kernel(mount: bool) -> ca.Function:
    """The ABA's outward pass over one joint: carry the parent link's acceleration
    (:data:`ACCEL`, rad/s^2 and m/s^2, parent coordinates); per step the :data:`JOINT` and
    :data:`PROJECTION` columns; gives the link's and the joint accelerations (rad/s^2)."""
    carry, c = ACCEL.sym("parent")
    joint, jd = joint_data(mount)
    r = jd.rates
    projection, p = PROJECTION.sym("projection")
    cross = Projection(p["ua_c"], p["ub_c"], p["dd_c"], p["uu_c"])
    link = Projection(p["ua_l"], p["ub_l"], p["dd_l"], p["uu_l"])
    aw, av, q0 = steps.aba_outward(
        c["aw"], c["av"], jd.rjc, jd.offset, r["cwc"], r["cvc"], cross, 0
    )
    aw, av, q1 = steps.aba_outward(aw, av, jd.rjl, ZERO3, r["cwl"], r["cvl"], link, 1)
    return ca.Function(
        _name("aba_outward", mount),
        [carry, joint, projection],
        [ca.vertcat(aw, av), ca.vertcat(q0, q1)],
    )


def rnea_outward_kernel(mount: bool, with_rates: bool = True) -> ca.Function:
    """Recursive Newton-Euler, outward over one joint: carry the parent link's acceleration
    (:data:`ACCEL`); per step the :data:`JOINT` column (``with_rates=False``: its velocity
    products taken as zero, for unit-acceleration passes) and the joint accelerations
    (rad/s^2); gives the link's acceleration."""
    carry, c = ACCEL.sym("parent")
    joint, jd = joint_data(mount, with_rates)
    r = jd.rates
    qdd = SX.sym("qdd", 2)
    aw, av = steps.rnea_outward(c["aw"], c["av"], jd.rjc, jd.offset, r["cwc"], r["cvc"], 0, qdd[0])
    aw, av = steps.rnea_outward(aw, av, jd.rjl, ZERO3, r["cwl"], r["cvl"], 1, qdd[1])
    return ca.Function(
        _name("rnea_outward", mount) + ("" if with_rates else "_unit"),
        [carry, joint, qdd],
        [ca.vertcat(aw, av)],
    )


def rnea_inward_kernel(mount: bool) -> ca.Function:
    """Recursive Newton-Euler, inward over one joint: carry the force handed to the link by
    its child (:data:`FORCE`); per step the link's load (:data:`LINK_LOAD`), its
    acceleration (:data:`ACCEL`, packed) and the :data:`JOINT` column; gives the force
    handed to the parent and the two joint forces (N*m)."""
    carry, c = FORCE.sym("child")
    load, ld = LINK_LOAD.syms("load")
    acc, a = ACCEL.sym("acc")
    joint, jd = joint_data(mount, with_rates=False)
    body = inertia_of(ld["inertia"])
    pn, pf = steps.body_bias(body, ld["w"], ld["v"], ld["fn"], ld["ff"])
    an, af = body.times(a["aw"], a["av"])
    pn, pf = pn + an + c["n"], pf + af + c["f"]
    gen_l, n_up, f_up = steps.rnea_inward(pn, pf, 1, jd.rjl, ZERO3)
    # the cross: massless, no applied wrench
    pn, pf = steps.body_bias(None, None, None, ZERO3, ZERO3)
    gen_c, pn, pf = steps.rnea_inward(pn + n_up, pf + f_up, 0, jd.rjc, jd.offset)
    return ca.Function(
        _name("rnea_inward", mount),
        [carry, *load, acc, joint],
        [ca.vertcat(pn, pf), ca.vertcat(gen_c, gen_l)],
    )
