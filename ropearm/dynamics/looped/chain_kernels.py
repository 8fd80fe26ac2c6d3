"""Kernels of the chain recursions: one universal joint (a massless cross node and a link
node) per loop step.

Each kernel repeats, for one joint, the operations of the unrolled recursions in
:mod:`ropearm.dynamics.chain` and :mod:`ropearm.dynamics.algorithms` on the same spatial
primitives, so the looped code does the same arithmetic as the unrolled one. Conventions as
there: motion vectors (angular, linear), force vectors (moment about the node origin, force),
node coordinates; the cross turns about x of its parent (offset ``offset``, fixed rotation
``fixed`` before the joint rotation), the link about y of the cross (offset zero).
"""

from __future__ import annotations

import casadi as ca

from .. import spatial as sp
from .packing import Pack, flat3, mat3

SX = ca.SX

ZERO3 = SX.zeros(3, 1)

#: 10 numbers of a spatial inertia: mass, first moment, (xx, yy, zz, xy, xz, yz)
INERTIA = 10

POSE = Pack(("rw", 9), ("pw", 3), ("w", 3), ("v", 3))
JOINT_IN = Pack(("angle", 2), ("rate", 2), ("offset", 3), ("fixed", 9))
JOINT_OUT = Pack(
    ("rjc", 9), ("rjl", 9), ("rel", 9),
    ("wc", 3), ("vc", 3), ("cwc", 3), ("cvc", 3), ("cwl", 3), ("cvl", 3),
)  # fmt: skip
GEOMETRY = Pack(("rjc", 9), ("rjl", 9), ("offset", 3))
RATES = Pack(("cwc", 3), ("cvc", 3), ("cwl", 3), ("cvl", 3))
ARTICULATED = Pack(("ia", 27), ("pn", 3), ("pf", 3))
PROJECTION = Pack(
    ("ua_c", 3), ("ub_c", 3), ("dd_c", 1), ("uu_c", 1),
    ("ua_l", 3), ("ub_l", 3), ("dd_l", 1), ("uu_l", 1),
)  # fmt: skip
LINK_LOAD = Pack(("inertia", INERTIA), ("fn", 3), ("ff", 3), ("w", 3), ("v", 3))
ACCEL = Pack(("aw", 3), ("av", 3))
FORCE = Pack(("n", 3), ("f", 3))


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


def _axis_vector(axis: int, value) -> SX:
    e = SX.zeros(3, 1)
    e[axis] = value
    return e


def _joint_rotations(angle: SX, fixed: SX) -> tuple[SX, SX]:
    rjc = ca.mtimes(mat3(fixed), sp.rot_axis(0, ca.cos(angle[0]), ca.sin(angle[0])))
    return rjc, sp.rot_axis(1, ca.cos(angle[1]), ca.sin(angle[1]))


def outward_kernel(relative: bool) -> ca.Function:
    """Forward kinematics and velocities of one joint: carry the parent link's pose and
    twist (:data:`POSE`; with ``relative`` also its twist relative to the platform, for the
    rope length rates); per step the joint's angles (rad), rates (rad/s), offset (m) and
    fixed rotation (:data:`JOINT_IN`); gives the link's carry and :data:`JOINT_OUT`."""
    carry_pack = Pack(*POSE.fields, *((("w_rel", 3), ("v_rel", 3)) if relative else ()))
    carry, c = carry_pack.sym("parent")
    step, s = JOINT_IN.syms("joint")
    rjc, rjl = _joint_rotations(s["angle"], s["fixed"])
    rot = mat3(c["rw"])
    rwc, pwc = ca.mtimes(rot, rjc), c["pw"] + ca.mtimes(rot, s["offset"])
    ec, el = _axis_vector(0, s["rate"][0]), _axis_vector(1, s["rate"][1])
    wc, vc = sp.motion_to_child(c["w"], c["v"], rjc, s["offset"])
    wc = wc + ec
    wl, vl = sp.motion_to_child(wc, vc, rjl, ZERO3)
    wl = wl + el
    out = {"rw": flat3(ca.mtimes(rwc, rjl)), "pw": pwc + ca.mtimes(rwc, ZERO3), "w": wl, "v": vl}
    if relative:
        wrc, vrc = sp.motion_to_child(c["w_rel"], c["v_rel"], rjc, s["offset"])
        wrl, vrl = sp.motion_to_child(wrc + ec, vrc, rjl, ZERO3)
        out.update({"w_rel": wrl + el, "v_rel": vrl})
    per_step = {
        "rjc": flat3(rjc),
        "rjl": flat3(rjl),
        "rel": flat3(ca.mtimes(rjc, rjl)),
        "wc": wc,
        "vc": vc,
        "cwc": ca.cross(wc, ec),
        "cvc": ca.cross(vc, ec),
        "cwl": ca.cross(wl, el),
        "cvl": ca.cross(vl, el),
    }
    return ca.Function(
        "ropearm_k_outward", [carry, *step], [carry_pack.join(out), *JOINT_OUT.args(per_step)]
    )


def _bias(body: sp.SpatialInertia, w: SX, v: SX, fn: SX, ff: SX) -> tuple[SX, SX]:
    """``v x* I v - f_ext`` of a body (as ``algorithms._bias_wrenches``)."""
    hn, hf = body.times(w, v)
    bn, bf = sp.cross_force(w, v, hn, hf)
    return bn - fn, bf - ff


def _project(ia, pn, pf, axis: int, tau, cw, cv):
    """One node of the ABA's inward pass: (U, D, u) and the articulated inertia and bias
    force it hands its parent, in its own coordinates."""
    ua, ub = ia.times_axis(axis)
    dd = ua[axis]
    uu = tau - pn[axis]
    inv_d = 1.0 / dd
    projected = ia.minus_outer(ua, ub, inv_d)
    gain = uu * inv_d
    cn, cf = projected.times(cw, cv)
    return (ua, ub, dd, uu), projected, pn + cn + ua * gain, pf + cf + ub * gain


def aba_inward_kernel() -> ca.Function:
    """The ABA's inward pass over one joint, from the link to the cross to the parent: carry
    the articulated inertia and bias force handed to the link by its child
    (:data:`ARTICULATED`, link coordinates); per step the link's load (:data:`LINK_LOAD`:
    inertia, applied wrench, twist), the joint torques (N*m), :data:`GEOMETRY` and
    :data:`RATES`; gives the carry for the parent and :data:`PROJECTION`."""
    carry, c = ARTICULATED.sym("child")
    load, ld = LINK_LOAD.syms("load")
    tau = SX.sym("tau", 2)
    geometry, g = GEOMETRY.syms("geometry")
    rates, r = RATES.syms("rates")
    body = inertia_of(ld["inertia"])
    ia_l = sp.ArticulatedInertia.of_body(body) + articulated_of(c["ia"])
    pn_l, pf_l = _bias(body, ld["w"], ld["v"], ld["fn"], ld["ff"])
    pn_l, pf_l = pn_l + c["pn"], pf_l + c["pf"]
    rjc, rjl = mat3(g["rjc"]), mat3(g["rjl"])
    link, proj_l, n2, f2 = _project(ia_l, pn_l, pf_l, 1, tau[1], r["cwl"], r["cvl"])
    ia_c = sp.ArticulatedInertia.zero() + proj_l.to_parent(rjl, ZERO3)
    pn_c, pf_c = sp.force_to_parent(n2, f2, rjl, ZERO3)
    pn_c, pf_c = -ZERO3 + pn_c, -ZERO3 + pf_c
    cross, proj_c, n2c, f2c = _project(ia_c, pn_c, pf_c, 0, tau[0], r["cwc"], r["cvc"])
    ia_p = proj_c.to_parent(rjc, g["offset"])
    pn_p, pf_p = sp.force_to_parent(n2c, f2c, rjc, g["offset"])
    names = ("ua", "ub", "dd", "uu")
    out = {f"{k}_c": v for k, v in zip(names, cross, strict=True)}
    out.update({f"{k}_l": v for k, v in zip(names, link, strict=True)})
    carry_out = ARTICULATED.join({"ia": articulated_flat(ia_p), "pn": pn_p, "pf": pf_p})
    return ca.Function(
        "ropearm_k_aba_inward",
        [carry, *load, tau, *geometry, *rates],
        [carry_out, *PROJECTION.args(out)],
    )


def _joint_acceleration(aw, av, rot, offset, cw, cv, projection: tuple, axis: int):
    ua, ub, dd, uu = projection
    wi, vi = sp.motion_to_child(aw, av, rot, offset)
    wi, vi = wi + cw, vi + cv
    qi = (uu - ca.dot(ua, wi) - ca.dot(ub, vi)) / dd
    return wi + _axis_vector(axis, qi), vi, qi


def aba_outward_kernel() -> ca.Function:
    """The ABA's outward pass over one joint: carry the parent link's acceleration
    (:data:`ACCEL`, rad/s^2 and m/s^2, parent coordinates); per step :data:`GEOMETRY`,
    :data:`RATES` and :data:`PROJECTION`; gives the link's and the joint accelerations
    (rad/s^2)."""
    carry, c = ACCEL.sym("parent")
    geometry, g = GEOMETRY.syms("geometry")
    rates, r = RATES.syms("rates")
    projection, p = PROJECTION.syms("projection")
    cross = (p["ua_c"], p["ub_c"], p["dd_c"], p["uu_c"])
    link = (p["ua_l"], p["ub_l"], p["dd_l"], p["uu_l"])
    aw, av, q0 = _joint_acceleration(
        c["aw"], c["av"], mat3(g["rjc"]), g["offset"], r["cwc"], r["cvc"], cross, 0
    )
    aw, av, q1 = _joint_acceleration(aw, av, mat3(g["rjl"]), ZERO3, r["cwl"], r["cvl"], link, 1)
    return ca.Function(
        "ropearm_k_aba_outward",
        [carry, *geometry, *rates, *projection],
        [ca.vertcat(aw, av), ca.vertcat(q0, q1)],
    )


def _node_acceleration(aw, av, rot, offset, cw, cv, qdd, axis: int):
    wi, vi = sp.motion_to_child(aw, av, rot, offset)
    return wi + cw + _axis_vector(axis, qdd), vi + cv


def rnea_outward_kernel() -> ca.Function:
    """Recursive Newton-Euler, outward over one joint: carry the parent link's acceleration
    (:data:`ACCEL`); per step :data:`GEOMETRY`, :data:`RATES` and the joint accelerations
    (rad/s^2); gives the link's acceleration."""
    carry, c = ACCEL.sym("parent")
    geometry, g = GEOMETRY.syms("geometry")
    rates, r = RATES.syms("rates")
    qdd = SX.sym("qdd", 2)
    aw, av = _node_acceleration(c["aw"], c["av"], mat3(g["rjc"]), g["offset"], r["cwc"],
                                r["cvc"], qdd[0], 0)  # fmt: skip
    aw, av = _node_acceleration(aw, av, mat3(g["rjl"]), ZERO3, r["cwl"], r["cvl"], qdd[1], 1)
    return ca.Function(
        "ropearm_k_rnea_outward", [carry, *geometry, *rates, qdd], [ca.vertcat(aw, av)]
    )


def rnea_inward_kernel() -> ca.Function:
    """Recursive Newton-Euler, inward over one joint: carry the force handed to the link by
    its child (:data:`FORCE`); per step the link's load (:data:`LINK_LOAD`), its
    acceleration (:data:`ACCEL`, packed) and :data:`GEOMETRY`; gives the force handed to the
    parent and the two joint forces (N*m)."""
    carry, c = FORCE.sym("child")
    load, ld = LINK_LOAD.syms("load")
    acc, a = ACCEL.sym("acc")
    geometry, g = GEOMETRY.syms("geometry")
    body = inertia_of(ld["inertia"])
    pn, pf = _bias(body, ld["w"], ld["v"], ld["fn"], ld["ff"])
    an, af = body.times(a["aw"], a["av"])
    pn, pf = pn + an + c["n"], pf + af + c["f"]
    gen_l = pn[1]
    pn, pf = sp.force_to_parent(pn, pf, mat3(g["rjl"]), ZERO3)
    pn, pf = -ZERO3 + pn, -ZERO3 + pf
    gen_c = pn[0]
    pn, pf = sp.force_to_parent(pn, pf, mat3(g["rjc"]), g["offset"])
    return ca.Function(
        "ropearm_k_rnea_inward",
        [carry, *load, acc, *geometry],
        [ca.vertcat(pn, pf), ca.vertcat(gen_c, gen_l)],
    )
