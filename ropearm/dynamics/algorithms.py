"""Rigid-body algorithms on the symbolic chain (Featherstone's notation).

* :func:`aba`: articulated-body forward dynamics, O(N) (the SOA recursion of paper Eq. 6-7);
* :func:`rnea_bias`: the generalized bias force ``b = Q - C(q, v)`` by recursive Newton-Euler;
* :func:`crba`: the joint-space mass matrix M(q) by the composite-rigid-body algorithm.

Generalized coordinates are ordered as the velocity vector: platform linear velocity (3),
platform angular velocity (3), joint rates. External forces enter as body wrenches
``(fn, ff)`` (moment, force; node coordinates, about the node origin) and joint forces ``tau``.
"""

from __future__ import annotations

import casadi as ca

from . import spatial as sp
from .chain import Chain, ChainState

SX = ca.SX


def _zero_inertia():
    z = SX.zeros(3, 3)
    return (z, z, z)


def _bias_wrenches(chain: Chain, cs: ChainState, fn, ff):
    """``v x* I v - f_ext`` of every node."""
    pn, pf = [], []
    for i in range(chain.n_nodes):
        if chain.inertia[i] is None:
            pn.append(-fn[i])
            pf.append(-ff[i])
        else:
            hn, hf = sp.inertia_times(chain.inertia[i], cs.w[i], cs.v[i])
            bn, bf = sp.cross_force(cs.w[i], cs.v[i], hn, hf)
            pn.append(bn - fn[i])
            pf.append(bf - ff[i])
    return pn, pf


def aba(chain: Chain, cs: ChainState, fn, ff, tau) -> SX:
    """dv/dt of the whole system (platform linear, angular acceleration, joint accelerations)."""
    nodes, nn = chain.nodes, chain.n_nodes
    ia = [chain.inertia[i] if chain.inertia[i] is not None else _zero_inertia() for i in range(nn)]
    pn, pf = _bias_wrenches(chain, cs, fn, ff)
    ua, ub, dd, uu = [None] * nn, [None] * nn, [None] * nn, [None] * nn
    for i in reversed(range(1, nn)):
        nd = nodes[i]
        a_, b_, c_ = ia[i]
        ax = nd.axis
        ua[i] = a_[:, ax]
        ub[i] = b_[ax, :].T
        dd[i] = a_[ax, ax]
        uu[i] = tau[nd.joint] - pn[i][ax]
        inv_d = 1.0 / dd[i]
        a2 = sp.sym_from_upper(a_ - inv_d * ca.mtimes(ua[i], ua[i].T))
        b2 = b_ - inv_d * ca.mtimes(ua[i], ub[i].T)
        c2 = sp.sym_from_upper(c_ - inv_d * ca.mtimes(ub[i], ub[i].T))
        gain = uu[i] * inv_d
        n2 = pn[i] + ca.mtimes(a2, cs.cw[i]) + ca.mtimes(b2, cs.cv[i]) + ua[i] * gain
        f2 = pf[i] + ca.mtimes(b2.T, cs.cw[i]) + ca.mtimes(c2, cs.cv[i]) + ub[i] * gain
        ip = sp.inertia_to_parent((a2, b2, c2), cs.rj[i], nd.offset)
        ia[nd.parent] = sp.add_inertia(ia[nd.parent], ip)
        np_, fp_ = sp.force_to_parent(n2, f2, cs.rj[i], nd.offset)
        pn[nd.parent] = pn[nd.parent] + np_
        pf[nd.parent] = pf[nd.parent] + fp_
    a0, b0, c0 = ia[0]
    aw, av = sp.cholesky_solve6(a0, b0, c0, -pn[0], -pf[0])
    acc_w, acc_v = [aw] + [None] * (nn - 1), [av] + [None] * (nn - 1)
    qdd = [None] * chain.top.n_joints
    for i in range(1, nn):
        nd = nodes[i]
        wi, vi = sp.motion_to_child(acc_w[nd.parent], acc_v[nd.parent], cs.rj[i], nd.offset)
        wi, vi = wi + cs.cw[i], vi + cs.cv[i]
        qi = (uu[i] - ca.dot(ua[i], wi) - ca.dot(ub[i], vi)) / dd[i]
        e = SX.zeros(3, 1)
        e[nd.axis] = qi
        acc_w[i], acc_v[i] = wi + e, vi
        qdd[nd.joint] = qi
    return ca.vertcat(av, aw, *qdd)


def rnea_bias(chain: Chain, cs: ChainState, fn, ff, tau) -> SX:
    """``b = Q - C(q, v)``: minus the generalized force that zero acceleration would need."""
    nodes, nn = chain.nodes, chain.n_nodes
    fw_n, fw_f = [None] * nn, [None] * nn
    acc_w, acc_v = [SX.zeros(3, 1)] + [None] * (nn - 1), [SX.zeros(3, 1)] + [None] * (nn - 1)
    for i in range(1, nn):
        nd = nodes[i]
        wi, vi = sp.motion_to_child(acc_w[nd.parent], acc_v[nd.parent], cs.rj[i], nd.offset)
        acc_w[i], acc_v[i] = wi + cs.cw[i], vi + cs.cv[i]
    pn, pf = _bias_wrenches(chain, cs, fn, ff)
    for i in range(nn):
        if chain.inertia[i] is not None:
            an, af = sp.inertia_times(chain.inertia[i], acc_w[i], acc_v[i])
            pn[i], pf[i] = pn[i] + an, pf[i] + af
        fw_n[i], fw_f[i] = pn[i], pf[i]
    gen = [None] * chain.top.n_joints
    for i in reversed(range(1, nn)):
        nd = nodes[i]
        gen[nd.joint] = fw_n[i][nd.axis]
        np_, fp_ = sp.force_to_parent(fw_n[i], fw_f[i], cs.rj[i], nd.offset)
        fw_n[nd.parent] = fw_n[nd.parent] + np_
        fw_f[nd.parent] = fw_f[nd.parent] + fp_
    needed = ca.vertcat(fw_f[0], fw_n[0], *gen)
    return ca.vertcat(SX.zeros(6, 1), *tau) - needed


def crba(chain: Chain, cs: ChainState) -> list[list]:
    """The mass matrix as a list of rows of SX scalars (symmetric entries shared)."""
    nodes, nn = chain.nodes, chain.n_nodes
    nv = 6 + chain.top.n_joints
    ic = [chain.inertia[i] if chain.inertia[i] is not None else _zero_inertia() for i in range(nn)]
    for i in reversed(range(1, nn)):
        nd = nodes[i]
        ic[nd.parent] = sp.add_inertia(
            ic[nd.parent], sp.inertia_to_parent(ic[i], cs.rj[i], nd.offset)
        )
    m = [[SX(0.0)] * nv for _ in range(nv)]
    a0, b0, c0 = ic[0]
    for r in range(3):
        for c in range(3):
            m[r][c] = c0[r, c]
            m[r][c + 3] = b0[c, r]
            m[r + 3][c] = b0[r, c]
            m[r + 3][c + 3] = a0[r, c]
    for i in range(1, nn):
        nd = nodes[i]
        col = 6 + nd.joint
        fn, ff = ic[i][0][:, nd.axis], ic[i][1][nd.axis, :].T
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
