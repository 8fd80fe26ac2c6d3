"""Kernels of the driving-rope network: one rope division, one interior point, one scan
step or one rope per loop step.

The same formulas as the unrolled :mod:`ropearm.dynamics.rope_network` and
:mod:`ropearm.dynamics.ropes` (division ``j`` from point ``j-1`` to point ``j``, unit
vectors in the frames of its start and end body, tension ``T_j`` pulling both ends together).
"""

from __future__ import annotations

import casadi as ca

from ...model.description import ElasticityLaw
from ..ropes import (
    elastic_energy,
    motor_tension,
    prescribed_motor_tension,
    regularised_angle,
    unstretched_length,
)
from ..spatial import force_to_child
from .chain_kernels import joint_geometry
from .packing import Pack, mat3

SX = ca.SX


def division_kernel(with_rate: bool, ropes: int = 1, mount: bool = False) -> ca.Function:
    """Length (m) and unit vector (start body frame) of ``ropes`` divisions across one
    joint (the mount joint or one after it) of geometry ``geometry``
    (:data:`~.chain_kernels.GEOMETRY`),
    from the points ``loc0`` (3 x ropes, start body frame, m) to ``loc1`` (end body frame);
    with ``with_rate`` (capstan friction) also their unit vectors in the end body's frame
    and their length rates (m/s) from the two bodies' angular and linear velocities
    relative to the platform (``twist0``, ``twist1``: w then v, body frames). The joint's
    pose is read once for all ``ropes``."""
    geometry, rjc, rjl, offset = joint_geometry(mount)
    loc0, loc1 = SX.sym("loc0", 3, ropes), SX.sym("loc1", 3, ropes)
    twist0, twist1 = SX.sym("twist0", 6), SX.sym("twist1", 6)
    rot = ca.mtimes(rjc, rjl)
    lengths, starts, ends, rates = [], [], [], []
    for k in range(ropes):
        d = offset + ca.mtimes(rot, loc1[:, k]) - loc0[:, k]
        length = ca.sqrt(ca.dot(d, d))
        u_start = d * (1.0 / length)
        lengths.append(length)
        starts.append(u_start)
        if with_rate:
            u_end = ca.mtimes(rot.T, u_start)
            ends.append(u_end)
            v0 = twist0[3:6] + ca.cross(twist0[0:3], loc0[:, k])
            v1 = twist1[3:6] + ca.cross(twist1[0:3], loc1[:, k])
            rates.append(ca.dot(u_end, v1) - ca.dot(u_start, v0))
    inputs = [geometry, loc0, loc1]
    outputs = [ca.horzcat(*lengths), ca.horzcat(*starts)]
    if with_rate:
        inputs += [twist0, twist1]
        outputs += [ca.horzcat(*ends), ca.horzcat(*rates)]
    name = f"ropearm_k_division_{ropes}{'_mount' if mount else ''}"
    return ca.Function(name, inputs, outputs)


def straight_length_kernel() -> ca.Function:
    """Length (m) of a division across a joint at the straight configuration (joint
    rotation ``rel``, origin ``offset``; parameters only)."""
    rel, offset = SX.sym("rel", 9), SX.sym("offset", 3)
    loc0, loc1 = SX.sym("loc0", 3), SX.sym("loc1", 3)
    d = offset + ca.mtimes(mat3(rel), loc1) - loc0
    return ca.Function("ropearm_k_straight", [rel, offset, loc0, loc1], [ca.norm_2(d)])


def inner_division_kernel() -> ca.Function:
    """Length (m) and unit vector of a division inside one body (parameters only)."""
    loc0, loc1 = SX.sym("loc0", 3), SX.sym("loc1", 3)
    d = loc1 - loc0
    return ca.Function("ropearm_k_inner", [loc0, loc1], [ca.norm_2(d), d / ca.norm_2(d)])


def wrench_kernel(ropes: int = 1) -> ca.Function:
    """The summed pull of ``ropes`` divisions across one joint, of tensions ``tension`` (N),
    on the joint's start body (moment about its origin, force; its frame), from their unit
    vectors ``u_start`` (:func:`division_kernel`) and start points ``loc0``: one column of 6,
    as :func:`ropearm.dynamics.rope_network.add_division_pulls` sums them."""
    tension, u_start = SX.sym("tension", 1, ropes), SX.sym("u_start", 3, ropes)
    loc0 = SX.sym("loc0", 3, ropes)
    start_n, start_f = SX.zeros(3, 1), SX.zeros(3, 1)
    for k in range(ropes):
        f0 = tension[k] * u_start[:, k]
        start_f += f0
        start_n += ca.cross(loc0[:, k], f0)
    return ca.Function(
        f"ropearm_k_wrench_{ropes}", [tension, u_start, loc0], [ca.vertcat(start_n, start_f)]
    )


def end_pull_kernel(mount: bool = False) -> ca.Function:
    """The pull of the divisions across a joint (the mount joint or one after it) of
    geometry ``geometry`` (:data:`~.chain_kernels.GEOMETRY`) on its end body (moment about
    the end body's origin, force; end body frame) from their summed pull on the start body
    (``start``: moment about the start body's origin, force; start body frame), as
    :func:`ropearm.dynamics.rope_network.add_joint_pulls`: ``-(sum p x f) + o x sum f``."""
    geometry, rjc, rjl, offset = joint_geometry(mount)
    start = SX.sym("start", 6)
    moment, force = start[0:3], start[3:6]
    turned = force_to_child(ca.cross(offset, force) - moment, -force, ca.mtimes(rjc, rjl))
    name = f"ropearm_k_end_pull{'_mount' if mount else ''}"
    return ca.Function(name, [geometry, start], [ca.vertcat(*turned)])


def angle_kernel() -> ca.Function:
    """Wrap angle (rad) at an interior point from the unit vectors of the division before
    and after it (in the point's body frame), regularised by ``eps``."""
    u, w, eps = SX.sym("u", 3), SX.sym("w", 3), SX.sym("eps")
    return ca.Function("ropearm_k_angle", [u, w, eps], [regularised_angle(u, w, eps)])


def sum_scan_kernel() -> ca.Function:
    """One step of a running sum that restarts at ``init`` where ``start`` is 1."""
    acc, x, start, init = SX.sym("acc"), SX.sym("x"), SX.sym("start"), SX.sym("init")
    return ca.Function(
        "ropearm_k_sum_scan", [acc, x, start, init], [ca.if_else(start, init, acc) + x]
    )


def product_scan_kernel() -> ca.Function:
    """One step of a running product that restarts at 1 where ``start`` is 1: the capstan
    coefficients ``c_(j+1) = c_j exp(s_j theta_j)``."""
    acc, factor, start = SX.sym("acc"), SX.sym("factor"), SX.sym("start")
    return ca.Function(
        "ropearm_k_product_scan", [acc, factor, start], [ca.if_else(start, 1.0, acc * factor)]
    )


ROPE_IN = Pack(
    ("length", 1), ("weighted", 1), ("l0", 1), ("youngs_modulus", 1), ("area", 1), ("drive", 1)
)


def elastic_rope_kernel(law: ElasticityLaw) -> ca.Function:
    """Motor-side tension T_1 (N) and elastic energy (J) of one elastic rope of path length
    ``length`` (m), capstan-weighted length ``weighted`` (m), unstretched length ``l0`` (m)
    and reel-in ``drive`` (m), as :func:`ropearm.dynamics.ropes.rope_tensions`."""
    column, s = ROPE_IN.sym("rope")
    ea = s["youngs_modulus"] * s["area"]
    length, l0, drive = s["length"], s["l0"], s["drive"]
    t1, stretch = motor_tension(
        law, ea=ea, l0=l0, length=length, weighted=s["weighted"], l_drive=drive
    )
    energy = elastic_energy(law, ea=ea, l0=l0, length=length, l_drive=drive, stretch=stretch)
    return ca.Function(f"ropearm_k_rope_{law.value}", [column], [ca.vertcat(t1, energy)])


def tension_rope_kernel() -> ca.Function:
    """T_1 = max(motor tension, 0) (N) and the potential ``T_1 l`` (J) of a rigid rope."""
    t_motor, length = SX.sym("t_motor"), SX.sym("length")
    t1, energy = prescribed_motor_tension(t_motor, length)
    return ca.Function("ropearm_k_rope_tension", [t_motor, length], [ca.vertcat(t1, energy)])


def unstretched_kernel(law: ElasticityLaw) -> ca.Function:
    """l0 (m) of a rope from its straight length (m), E (Pa), A (m^2), pretension (N)."""
    straight, e, a, t0 = SX.sym("straight"), SX.sym("E"), SX.sym("A"), SX.sym("T0")
    return ca.Function(
        f"ropearm_k_l0_{law.value}",
        [straight, e, a, t0],
        [unstretched_length(straight, e * a, t0, law)],
    )
