"""Rigid-body algorithms on the symbolic chain (Featherstone's notation).

* :func:`aba`: articulated-body forward dynamics, O(N) (the SOA recursion of paper Eq. 6-7);
* :func:`rnea_bias`: the generalized bias force ``b = Q - C(q, v)`` by recursive Newton-Euler;
* :func:`crba`: the joint-space mass matrix M(q) by the composite-rigid-body algorithm;
* :func:`crba_mapped`: ``T^T M T`` for a coordinate map T (group coordinates) directly, one
  force walk per mapped coordinate instead of one per joint.

Generalized coordinates are ordered as the velocity vector: platform linear velocity (3),
platform angular velocity (3), joint rates. External forces enter as body wrenches
``(fn, ff)`` (moment, force; node coordinates, about the node origin) and joint forces ``tau``.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from . import spatial as sp
from . import steps
from .chain import Chain, ChainState

SX = ca.SX


def _bias_wrenches(chain: Chain, cs: ChainState, fn: list, ff: list) -> tuple[list, list]:
    """``v x* I v - f_ext`` of every node (node coordinates, about the node origin)."""
    pn, pf = [], []
    for i in range(chain.n_nodes):
        bn, bf = steps.body_bias(chain.inertia[i], cs.w[i], cs.v[i], fn[i], ff[i])
        pn.append(bn)
        pf.append(bf)
    return pn, pf


def aba(chain: Chain, cs: ChainState, fn: list, ff: list, tau: list) -> SX:
    """dv/dt of the whole system (platform linear, angular acceleration in the platform frame,
    joint accelerations), for body wrenches ``(fn, ff)`` and joint forces ``tau``: the
    per-node steps of :mod:`.steps` (the looped kernels call the same ones)."""
    nodes, nn = chain.nodes, chain.n_nodes
    ia = [sp.ArticulatedInertia.of_body(chain.inertia[i]) for i in range(nn)]
    pn, pf = _bias_wrenches(chain, cs, fn, ff)
    proj: list[steps.Projection | None] = [None] * nn
    for i in reversed(range(1, nn)):
        nd = nodes[i]
        proj[i], ia_up, n_up, f_up = steps.aba_inward(
            ia[i], pn[i], pf[i], nd.axis, tau[nd.joint], cs.cw[i], cs.cv[i], cs.rj[i], nd.offset
        )
        ia[nd.parent] = ia[nd.parent] + ia_up
        pn[nd.parent] = pn[nd.parent] + n_up
        pf[nd.parent] = pf[nd.parent] + f_up
    aw, av = steps.aba_root(ia[0], pn[0], pf[0])
    acc_w, acc_v = [aw] + [None] * (nn - 1), [av] + [None] * (nn - 1)
    qdd = [None] * chain.top.n_joints
    for i in range(1, nn):
        nd = nodes[i]
        acc_w[i], acc_v[i], qdd[nd.joint] = steps.aba_outward(
            acc_w[nd.parent], acc_v[nd.parent], cs.rj[i], nd.offset, cs.cw[i], cs.cv[i],
            proj[i], nd.axis,
        )  # fmt: skip
    return ca.vertcat(av, aw, *qdd)


def inverse_dynamics(
    chain: Chain, cs: ChainState, fn: list, ff: list, tau: list, acc: SX | None = None
) -> SX:
    """The residual ``M(q) a - b(x, u)`` by recursive Newton-Euler (generalized forces:
    platform force (3, platform frame, N), moment (3, N*m), joint torques (N*m)) of the
    accelerations ``acc`` (platform linear (m/s^2) and angular (rad/s^2) acceleration in the
    platform frame, then the joint accelerations (rad/s^2); None: zero), with the applied
    body wrenches ``(fn, ff)`` and joint forces ``tau``."""
    nodes, nn = chain.nodes, chain.n_nodes
    zero = SX.zeros(3, 1)
    acc_w = [zero if acc is None else acc[3:6]] + [None] * (nn - 1)
    acc_v = [zero if acc is None else acc[0:3]] + [None] * (nn - 1)
    for i in range(1, nn):
        nd = nodes[i]
        acc_w[i], acc_v[i] = steps.rnea_outward(
            acc_w[nd.parent], acc_v[nd.parent], cs.rj[i], nd.offset, cs.cw[i], cs.cv[i],
            nd.axis, None if acc is None else acc[6 + nd.joint],
        )  # fmt: skip
    pn, pf = _bias_wrenches(chain, cs, fn, ff)
    for i in range(nn):
        body = chain.inertia[i]
        if body is not None:
            an, af = body.times(acc_w[i], acc_v[i])
            pn[i], pf[i] = pn[i] + an, pf[i] + af
    gen = [None] * chain.top.n_joints
    for i in reversed(range(1, nn)):
        nd = nodes[i]
        gen[nd.joint], n_up, f_up = steps.rnea_inward(pn[i], pf[i], nd.axis, cs.rj[i], nd.offset)
        pn[nd.parent] = pn[nd.parent] + n_up
        pf[nd.parent] = pf[nd.parent] + f_up
    return ca.vertcat(pf[0], pn[0], *gen) - ca.vertcat(SX.zeros(6, 1), *tau)


def rnea_bias(chain: Chain, cs: ChainState, fn: list, ff: list, tau: list) -> SX:
    """``b = Q - C(q, v)``: minus the generalized force that zero acceleration would need."""
    return -inverse_dynamics(chain, cs, fn, ff, tau)


def composite_inertias(chain: Chain, cs: ChainState) -> list[sp.SpatialInertia]:
    """The composite rigid-body inertia of every node's subtree (node coordinates, about the
    node origin)."""
    nodes, nn = chain.nodes, chain.n_nodes
    ic = [chain.inertia[i] or sp.SpatialInertia.zero() for i in range(nn)]
    for i in reversed(range(1, nn)):
        nd = nodes[i]
        ic[nd.parent] = ic[nd.parent] + ic[i].to_parent(cs.rj[i], nd.offset)
    return ic


def _platform_block(m: list[list], inertia: sp.SpatialInertia) -> None:
    """The platform rows and columns of a mass matrix: the whole system's composite
    inertia at the platform frame origin, ordered (linear, angular) like the velocities."""
    rot0, hx0, mass0 = inertia.blocks()
    sp.fill_symmetric_blocks(m, mass0, hx0.T, rot0)


def crba(chain: Chain, cs: ChainState) -> list[list]:
    """The mass matrix as a list of rows of SX scalars (symmetric entries shared)."""
    nodes, nn = chain.nodes, chain.n_nodes
    nv = 6 + chain.top.n_joints
    ic = composite_inertias(chain, cs)
    m = [[SX(0.0)] * nv for _ in range(nv)]
    _platform_block(m, ic[0])
    for i in range(1, nn):
        nd = nodes[i]
        col = 6 + nd.joint
        fn, ff = ic[i].times_axis(nd.axis)
        m[col][col] = fn[nd.axis]
        j = i
        while nodes[j].parent >= 0:
            fn, ff = sp.force_to_parent(fn, ff, cs.rj[j], nodes[j].offset)
            j = nodes[j].parent
            if j == 0:
                for r in range(3):
                    m[r][col] = m[col][r] = ff[r]
                    m[r + 3][col] = m[col][r + 3] = fn[r]
            else:
                row = 6 + nodes[j].joint
                m[row][col] = m[col][row] = fn[nodes[j].axis]
    return m


def _mapped_forces(chain: Chain, cs: ChainState, ic: list, weights: dict[int, float]):
    """The CRBA force of one mapped coordinate: ``F_i = sum_j w_j X*_(i<-j) Ic_j s_j`` over
    the member nodes j (``weights``: node -> coefficient) in the subtree of every node i,
    accumulated from the leaves (node coordinates). Returns (axis component ``s_i . F_i`` by
    node, the root's moment and force)."""
    nodes = chain.nodes
    acc: dict[int, tuple[SX, SX]] = {}
    proj: dict[int, SX] = {}
    for i in reversed(range(1, chain.n_nodes)):
        nd = nodes[i]
        if i in weights:
            fn, ff = ic[i].times_axis(nd.axis)
            own = (weights[i] * fn, weights[i] * ff)
            acc[i] = own if i not in acc else (acc[i][0] + own[0], acc[i][1] + own[1])
        if i not in acc:
            continue
        fn, ff = acc.pop(i)
        proj[i] = fn[nd.axis]
        pn, pf = sp.force_to_parent(fn, ff, cs.rj[i], nd.offset)
        up = nd.parent
        acc[up] = (pn, pf) if up not in acc else (acc[up][0] + pn, acc[up][1] + pf)
    return proj, acc.get(0, (SX.zeros(3, 1), SX.zeros(3, 1)))


def crba_mapped(chain: Chain, cs: ChainState, t: np.ndarray) -> list[list]:
    """``T^T M T`` (rows of SX scalars) for a map ``v_full = T v_mapped`` that keeps the
    platform's six coordinates (``T[:6, :6] = I``, no platform coupling) and maps the
    joints: for mapped coordinates r, c with member joints J_r, J_c,

        M_rc = A_rc + A_cr - sum_(i in J_r and J_c) w_ri w_ci M_ii,
        A_rc = sum_(i in J_r) w_ri s_i . F_c(i)

    (A_rc: the pairs with i an ancestor of j or i = j, whose CRBA entries are
    ``s_i X* Ic_j s_j``; the rest are A_cr by symmetry; i = j counted twice). One force
    walk per mapped coordinate: O(columns x N) instead of the full CRBA's O(N^2)."""
    nodes, nn = chain.nodes, chain.n_nodes
    n = t.shape[1]
    if not np.array_equal(t[:6, :6], np.eye(6)) or np.any(t[:6, 6:]) or np.any(t[6:, :6]):
        raise ValueError("crba_mapped: T must keep the platform coordinates as they are")
    ic = composite_inertias(chain, cs)
    node_of = {nodes[i].joint: i for i in range(1, nn)}
    members = [
        {node_of[int(j)]: float(t[6 + j, c]) for j in np.flatnonzero(t[6:, c])} for c in range(6, n)
    ]
    m = [[SX(0.0)] * n for _ in range(n)]
    _platform_block(m, ic[0])
    projections = []
    for k, weights in enumerate(members):
        proj, (fn, ff) = _mapped_forces(chain, cs, ic, weights)
        projections.append(proj)
        col = 6 + k
        for r in range(3):
            m[r][col] = m[col][r] = ff[r]
            m[r + 3][col] = m[col][r + 3] = fn[r]
    for a, wa in enumerate(members):
        for b in range(a, len(members)):
            wb = members[b]
            entry = sum((w * projections[b][i] for i, w in wa.items() if i in projections[b]),
                        SX(0.0))  # fmt: skip
            entry += sum((w * projections[a][i] for i, w in wb.items() if i in projections[a]),
                         SX(0.0))  # fmt: skip
            for i in set(wa) & set(wb):
                entry -= wa[i] * wb[i] * ic[i].times_axis(nodes[i].axis)[0][nodes[i].axis]
            m[6 + a][6 + b] = m[6 + b][6 + a] = entry
    return m
