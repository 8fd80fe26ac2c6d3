"""The driving-rope network in looped form: every division by one kernel in a loop, the
per-rope and per-joint sums by segment sums, the capstan's running sums and products by
scans.

The arithmetic is that of the unrolled :func:`ropearm.dynamics.rope_network.rope_forces`,
in the same order (divisions rope by rope from the motor).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..topology import Topology
from .indexing import RopeIndex, by_law
from .rope_kernels import (
    ROPE_IN,
    angle_kernel,
    division_kernel,
    elastic_rope_kernel,
    end_pull_kernel,
    product_scan_kernel,
    sum_scan_kernel,
    tension_rope_kernel,
    wrench_kernel,
)
from .segments import rope_sums, segment_sums

MX = ca.MX


@dataclass
class LoopedRopeForces:
    tensions: MX  # every division of every rope, from the motor (N), divisions x 1
    lengths: MX  # path length of every rope (m), ropes x 1
    energy: MX  # elastic energy (J), or T_1 l for prescribed tensions
    wrenches: MX  # 6 x bodies: moment (N*m) and force (N) on every body, body frame


def _row(v: MX) -> MX:
    return ca.reshape(v, 1, v.numel())


def _scan(kernel: ca.Function, init, steps: list[MX], reverse: bool = False) -> MX:
    """The running value after every step (1 x n) of a scan kernel over the per-step rows
    ``steps``, in step order (``reverse``: run from the last step)."""
    n = steps[0].size2()
    if n == 0:
        return MX(1, 0)
    rev = list(range(n - 1, -1, -1))
    scan = kernel.mapaccum(f"{kernel.name()}_{n}", n)
    if reverse:
        return scan(init, *[s[:, rev] for s in steps])[:, rev]
    return scan(init, *steps)


def capstan_coefficients(
    index: RopeIndex, par: dict, u_start: MX, u_end: MX, ldot: MX, drive_rate: MX, mode: str
) -> MX:
    """``c_j = T_j / T_1`` of every division (1 x divisions): the wrap angle at every interior
    point, its sliding speed towards the motor (m/s) and the capstan law. ``u_start``,
    ``u_end``: the unit vectors of the cross divisions then the inner ones; ``ldot``: the
    length rates (m/s) of all divisions in order."""
    n = index.n_divisions
    points = index.interior
    if not points:
        return MX.ones(1, n)
    start = np.zeros((1, n))
    if mode == "elastic":
        start[0, index.first] = 1.0
        init = MX.zeros(1, n)
        init[:, index.first] = _row(drive_rate)
        slides = _scan(sum_scan_kernel(), 0.0, [ldot, MX(start), init])
        slides = slides[:, points]
    else:
        start[0, index.last] = 1.0
        slides = _scan(sum_scan_kernel(), 0.0, [-ldot, MX(start), MX.zeros(1, n)], True)
        slides = slides[:, [g + 1 for g in points]]
    eps = ca.repmat(par["angle_eps"], 1, len(points))
    position = index.cross_then_inner()
    angles = angle_kernel().map(len(points))(
        u_end[:, [position[g] for g in points]], u_start[:, [position[g + 1] for g in points]], eps
    )
    rope_of_point = [index.rope_of[g] for g in points]
    v_eps = _row(par["ropes.velocity_eps"])[:, rope_of_point]
    s = -_row(par["ropes.friction"]) * ca.tanh(slides / v_eps)
    factor = ca.exp(s * angles)
    before = {g + 1: k for k, g in enumerate(points)}  # division -> interior point before it
    firsts = np.zeros((1, n))
    firsts[0, index.first] = 1.0
    gather = [before.get(g, len(points)) for g in range(n)]
    factor_in = ca.horzcat(factor, MX.ones(1, 1))[:, gather]
    return _scan(product_scan_kernel(), 1.0, [factor_in, MX(firsts)])


@dataclass
class CrossPart:
    """The divisions across the mount joint, or across the joints after it: a contiguous
    run of chunks in the order of ``index.cross``, and what their kernel gave (one column
    per division)."""

    mount: bool
    chunks: range
    divisions: slice  # their columns among the cross divisions
    outputs: list[MX]  # length, unit vector (and u_end, length rate)


def _cross_divisions(
    top: Topology, index: RopeIndex, joints: dict, twists: MX | None, loc0: MX, loc1: MX
) -> list[CrossPart]:
    """Length, unit vector (start body frame) and, with capstan friction, unit vector
    in the end body's frame and length rate of every division across a joint
    (:func:`~.rope_kernels.division_kernel`), in the order of ``index.cross``: one kernel
    call per chunk of ``index.chunk`` divisions at one joint, which reads the joint's pose
    once; the chunks at the mount joint (the first ones) with the mount's kernel. The
    two parts stay apart (no copy into one array) until a consumer needs them together."""
    joint_of = index.chunk_joints()
    at_mount = joint_of.count(0)
    parts = []
    for mount, chunks in ((True, range(at_mount)), (False, range(at_mount, len(joint_of)))):
        if not chunks:
            continue
        joint = [joint_of[c] for c in chunks]
        geometry = joints["mount"] if mount else joints["chain"][:, [j - 1 for j in joint]]
        cols = slice(chunks.start * index.chunk, chunks.stop * index.chunk)
        args = [geometry, loc0[:, cols], loc1[:, cols]]
        if top.capstan:
            args += [twists[:, joint], twists[:, [j + 1 for j in joint]]]
        outputs = division_kernel(top.capstan, index.chunk, mount).map(len(joint))(*args)
        parts.append(CrossPart(mount, chunks, cols, list(outputs)))
    return parts


def _joined(parts: list[CrossPart], k: int) -> MX:
    """Output ``k`` of every cross division, in the order of ``index.cross``."""
    return ca.horzcat(*[part.outputs[k] for part in parts])


def _body_wrenches(
    index: RopeIndex,
    n_bodies: int,
    tension: MX,
    parts: list[CrossPart],
    loc0: MX,
    joints: dict,
) -> MX:
    """The rope wrenches (6 x bodies: moment about the body origin, force; body frames)
    from the tensions (N, 1 x cross divisions) of the cross divisions ``parts``: the pulls
    of every chunk on the joint's start body summed in its kernel, then per joint (segment
    sums over the joint's chunks), and from that sum the pull on the joint's end body in
    its own frame, once per joint (``joints``: the geometry of the mount joint and of the
    others, as :func:`rope_network` takes it). Joint ``j`` starts at body ``j``."""
    n_joints = n_bodies - 1
    counts = index.chunks_per_joint(n_joints)
    sums = {True: MX.zeros(6, 1), False: MX.zeros(6, n_joints - 1)}  # where no rope crosses
    for part in parts:
        _length, u_start, *_ = part.outputs
        cols = part.divisions
        pulls = wrench_kernel(index.chunk).map(len(part.chunks))(
            tension[:, cols], u_start, loc0[:, cols]
        )
        sums[part.mount] = segment_sums(pulls, counts[:1] if part.mount else counts[1:])
    end = end_pull_kernel(mount=True)(joints["mount"], sums[True])
    if n_joints > 1:
        rest = end_pull_kernel().map(n_joints - 1)(joints["chain"], sums[False])
        end = ca.horzcat(end, rest)
    start = ca.horzcat(sums[True], sums[False])
    return ca.horzcat(start, MX.zeros(6, 1)) + ca.horzcat(MX.zeros(6, 1), end)


def rope_network(
    top: Topology,
    index: RopeIndex,
    par: dict,
    derived: dict,
    joints: dict,
    twists: MX | None,
    drive: MX,
    drive_rate: MX,
    mode: str,
) -> LoopedRopeForces:
    """Tensions, lengths, energy and body wrenches of all driving ropes.

    ``joints``: the :data:`~.chain_kernels.GEOMETRY` of the mount joint (``mount``, a
    column) and of the joints after it (``chain``, a column per joint); ``twists``: 6 x
    bodies, every body's angular and linear velocity relative to the platform (body frame;
    only with capstan friction); ``drive``: l_drive (m, ``elastic``) or the motor tension
    (N, ``tension``) of every rope, ``drive_rate`` its rate.
    """
    n_cross, n_bodies = len(index.cross), top.n_links + 1
    loc0 = ca.reshape(derived["cross_loc0"], 3, n_cross)
    loc1 = ca.reshape(derived["cross_loc1"], 3, n_cross)
    parts = _cross_divisions(top, index, joints, twists, loc0, loc1)
    n_inner = len(index.inner)
    inner_l = ca.reshape(derived["inner_length"], 1, n_inner)
    inner_u = ca.reshape(derived["inner_u"], 3, n_inner)
    order = index.cross_then_inner()
    length = ca.horzcat(_joined(parts, 0), inner_l)[:, order]
    rope_length = rope_sums(length, index)
    if top.capstan:
        ldot = ca.horzcat(_joined(parts, 3), MX.zeros(1, n_inner))[:, order]
        coeff = capstan_coefficients(
            index, par, ca.horzcat(_joined(parts, 1), inner_u),
            ca.horzcat(_joined(parts, 2), inner_u), ldot, drive_rate, mode,
        )  # fmt: skip
        weighted = rope_sums(coeff * length, index)
    else:
        coeff, weighted = None, rope_length
    if mode == "elastic":
        columns = ROPE_IN.join(
            {
                "length": _row(rope_length),
                "weighted": _row(weighted),
                "l0": _row(derived["l0"]),
                "youngs_modulus": _row(par["ropes.youngs_modulus"]),
                "area": _row(par["ropes.area"]),
                "drive": _row(drive),
            }
        )
        t1_energy = by_law(top, elastic_rope_kernel, [columns])
    else:
        t1_energy = tension_rope_kernel().map(top.n_ropes)(_row(drive), _row(rope_length))
    t1 = t1_energy[0, :]
    tension = t1[:, index.rope_of] if coeff is None else coeff * t1[:, index.rope_of]
    wrenches = _body_wrenches(index, n_bodies, tension[:, index.cross], parts, loc0, joints)
    return LoopedRopeForces(
        tensions=ca.transpose(tension),
        lengths=rope_length,
        energy=ca.sum2(t1_energy[1, :]),
        wrenches=wrenches,
    )
