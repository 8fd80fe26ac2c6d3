"""The expression graph of one topology: kinematics, ropes and O(N) articulated-body dynamics.

Built once per :class:`~ropearm.dynamics.topology.Topology` with the parameters as a symbolic
input, so any model of that topology evaluates the same graph (and the same generated C).

The chain: body 0 is the platform (free floating, 6 DOF). Universal joint k is two revolute
joints through one centre: about x of the predecessor (into a massless cross), then about y of
the cross (into link k). The forward dynamics is Featherstone's articulated-body algorithm (the
SOA recursion of paper Eq. 6-7): an outward pass for velocities, an inward pass for
articulated inertias and bias forces, an outward pass for accelerations. Rope forces enter it
as body wrenches, connecting-rope torques as joint forces; no Jacobian is formed.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from . import spatial as sp
from .layout import input_layout, output_layout, parameter_layout, state_layout
from .ropes import (
    connecting_springs,
    regularised_angle,
    rope_tensions,
    unstretched_length,
)
from .topology import Topology

SX = ca.SX


@dataclass
class _Node:
    """One rigid frame of the chain: the platform, a cross or a link."""

    parent: int
    axis: int  # -1 platform, 0 about x, 1 about y
    joint: int  # joint-angle index or -1
    offset: SX | None  # origin in parent coordinates
    fixed_rot: SX | None  # extra fixed rotation before the joint rotation


class SymbolicModel:
    """Symbols, expressions and CasADi functions of one topology."""

    def __init__(self, top: Topology) -> None:
        self.top = top
        self.x_layout = state_layout(top)
        self.u_layout = input_layout(top)
        self.p_layout = parameter_layout(top)
        self.y_layout = output_layout(top)
        self.x = SX.sym("x", top.nx)
        self.u = SX.sym("u", self.u_layout.size)
        self.p = SX.sym("p", self.p_layout.size)
        self._build()

    # ------------------------------------------------------------------ parameters
    def _params(self):
        top, P = self.top, self.p_layout.unpack(self.p)
        n = top.n_links
        par = {k: v for k, v in P.items()}
        par["links.com"] = [par["links.com"][3 * i : 3 * i + 3] for i in range(n)]
        par["links.inertia"] = [par["links.inertia"][6 * i : 6 * i + 6] for i in range(n)]
        par["mount.rotation"] = ca.reshape(par["mount.rotation"], 3, 3).T
        pts, k = [], 0
        for bodies in top.rope_bodies:
            pts.append(
                [par["ropes.points"][3 * (k + j) : 3 * (k + j) + 3] for j in range(len(bodies))]
            )
            k += len(bodies)
        par["ropes.points"] = pts
        fr, k = [], 0
        for bodies in top.rope_bodies:
            m = len(bodies) - 2
            fr.append([par["ropes.friction"][k + j] for j in range(m)])
            k += max(m, 0)
        par["ropes.friction"] = fr
        return par

    def _nodes(self, par) -> list[_Node]:
        nodes = [_Node(-1, -1, -1, None, None)]
        for k in range(self.top.n_links):
            if k == 0:
                off, rot = par["mount.position"], par["mount.rotation"]
            else:
                off, rot = ca.vertcat(0, 0, par["links.length"][k - 1]), None
            nodes.append(_Node(len(nodes) - 1, 0, 2 * k, off, rot))
            nodes.append(_Node(len(nodes) - 1, 1, 2 * k + 1, SX.zeros(3, 1), None))
        return nodes

    @staticmethod
    def link_node(body: int) -> int:
        """Chain node of body ``body`` (0 platform, k link k)."""
        return 2 * body

    # ------------------------------------------------------------------ kinematics
    def _kinematics(self, nodes, pos, quat, angles):
        """World rotation, world origin and joint rotation of every node."""
        rw, pw, rj = [sp.quat_to_matrix(quat)], [pos], [None]
        for nd in nodes[1:]:
            a = angles[nd.joint]
            r = sp.rot_axis(nd.axis, ca.cos(a), ca.sin(a))
            if nd.fixed_rot is not None:
                r = ca.mtimes(nd.fixed_rot, r)
            rj.append(r)
            rw.append(ca.mtimes(rw[nd.parent], r))
            pw.append(pw[nd.parent] + ca.mtimes(rw[nd.parent], nd.offset))
        return rw, pw, rj

    # ------------------------------------------------------------------ derived parameters
    def _derive(self, expr) -> SX:
        """Replace a parameter-only expression by symbols of the derived-parameter vector d,
        computed once per parameter set by ``ropearm_derived(p)`` instead of at every call."""
        expr = SX(expr)
        out = SX.zeros(expr.shape)
        for i in range(expr.numel()):
            e = expr[i]
            if e.is_constant():
                out[i] = e
            else:
                sym = SX.sym(f"d{len(self._d_syms)}")
                self._d_syms.append(sym)
                self._d_exprs.append(e)
                out[i] = sym
        return out

    def _relative_pose(self, nodes, rj, a: int, b: int):
        """Orientation and origin of node b in node a's frame (a an ancestor of b)."""
        rot, pos = SX.eye(3), SX.zeros(3, 1)
        chain = []
        i = b
        while i != a:
            if i < 0:
                raise ValueError(f"node {a} is not an ancestor of node {b}")
            chain.append(i)
            i = nodes[i].parent
        for i in reversed(chain):
            pos = pos + ca.mtimes(rot, nodes[i].offset)
            rot = ca.mtimes(rot, rj[i])
        return rot, pos

    def _division_frames(self, nodes, rj, b0: int, b1: int):
        """(rotation, origin) of body b1's frame in body b0's frame."""
        n0, n1 = self.link_node(b0), self.link_node(b1)
        if n0 == n1:
            return None
        if n0 < n1:
            return self._relative_pose(nodes, rj, n0, n1)
        rot, pos = self._relative_pose(nodes, rj, n1, n0)
        return rot.T, -ca.mtimes(rot.T, pos)

    # ------------------------------------------------------------------ build
    def _build(self) -> None:
        top = self.top
        self._d_syms, self._d_exprs = [], []
        par = self._params()
        nodes = self._nodes(par)
        X = self.x_layout.unpack(self.x)
        U = self.u_layout.unpack(self.u)
        angles = [X["joint_angles"][i] for i in range(top.n_joints)]
        rates = [X["joint_rates"][i] for i in range(top.n_joints)]
        rw, pw, rj = self._kinematics(nodes, X["position"], X["quaternion"], angles)
        nn = len(nodes)

        # outward pass: body-frame velocities and velocity-product accelerations
        w = [X["angular_velocity"]] + [None] * (nn - 1)
        v = [X["linear_velocity"]] + [None] * (nn - 1)
        cw, cv = [None] * nn, [None] * nn
        for i in range(1, nn):
            nd = nodes[i]
            wi, vi = sp.motion_to_child(w[nd.parent], v[nd.parent], rj[i], nd.offset)
            e = SX.zeros(3, 1)
            e[nd.axis] = rates[nd.joint]
            w[i] = wi + e
            v[i] = vi
            cw[i], cv[i] = ca.cross(w[i], e), ca.cross(v[i], e)

        # rigid-body inertias at the body origins (crosses are massless), derived parameters
        def derived_inertia(mass, com, inertia_com):
            a, _b, c = sp.rigid_inertia(mass, com, inertia_com)
            return (
                sp.sym_from_upper(self._derive(a)),
                sp.skew(self._derive(mass * com)),
                self._derive(c),
            )

        inertia = [None] * nn
        inertia[0] = derived_inertia(
            par["platform.mass"], par["platform.com"], sp.sym_from6(par["platform.inertia"])
        )
        last = self.link_node(top.n_links)
        tip_origin = ca.vertcat(0, 0, par["links.length"][top.n_links - 1]) + par["tip.offset"]
        for k in range(top.n_links):
            mass, com = par["links.mass"][k], par["links.com"][k]
            icom = sp.sym_from6(par["links.inertia"][k])
            if self.link_node(k + 1) == last:
                # the tip is rigidly part of the last link: one composite body
                mt, ct = par["tip.mass"], tip_origin + par["tip.com"]
                mtot = mass + mt
                cc = (mass * com + mt * ct) / mtot
                dl, dt = com - cc, ct - cc
                icom = (
                    icom
                    + sp.sym_from6(par["tip.inertia"])
                    + mass * (ca.dot(dl, dl) * SX.eye(3) - ca.mtimes(dl, dl.T))
                    + mt * (ca.dot(dt, dt) * SX.eye(3) - ca.mtimes(dt, dt.T))
                )
                mass, com = mtot, cc
            inertia[self.link_node(k + 1)] = derived_inertia(mass, com, icom)

        # external body wrenches (body frame, about the body origin)
        fn = [SX.zeros(3, 1) for _ in range(nn)]
        ff = [SX.zeros(3, 1) for _ in range(nn)]
        fn[0] += ca.mtimes(rw[0].T, U["platform_torque"])
        ff[0] += ca.mtimes(rw[0].T, U["platform_force"])
        f_tip = ca.mtimes(rw[last].T, U["tip_force"])
        fn[last] += ca.mtimes(rw[last].T, U["tip_torque"]) + ca.cross(tip_origin, f_tip)
        ff[last] += f_tip

        # driving ropes, geometry in body frames (division j in the frame of its start body)
        zero_rj = [None] + [
            sp.rot_axis(nd.axis, 1.0, 0.0) if nd.fixed_rot is None else nd.fixed_rot
            for nd in nodes[1:]
        ]
        tensions, rope_lengths, rope_energy = [], [], SX(0.0)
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
                rel = self._division_frames(nodes, rj, b0, b1)
                rel0 = self._division_frames(nodes, zero_rj, b0, b1)
                if rel is None:
                    d = locs[j] - locs[j - 1]
                    lj = self._derive(ca.norm_2(d))
                    u_raw[j] = d / ca.norm_2(d)
                    uj = self._derive(u_raw[j])
                    straight = straight + ca.norm_2(d)
                    u_start.append(uj)
                    u_end.append(uj)
                    lengths.append(lj)
                    ldots.append(SX(0.0))
                    continue
                rot, pos = rel
                d = pos + ca.mtimes(rot, locs[j]) - locs[j - 1]
                lj = ca.sqrt(ca.dot(d, d))
                uj = d * (1.0 / lj)
                straight = straight + ca.norm_2(rel0[1] + ca.mtimes(rel0[0], locs[j]) - locs[j - 1])
                u_start.append(uj)
                u_end.append(ca.mtimes(rot.T, uj))
                lengths.append(lj)
                if top.capstan:
                    n0, n1 = self.link_node(b0), self.link_node(b1)
                    v0 = v[n0] + ca.cross(w[n0], locs[j - 1])
                    v1 = v[n1] + ca.cross(w[n1], locs[j])
                    ldots.append(ca.dot(u_end[-1], v1) - ca.dot(uj, v0))
            l0 = self._derive(
                unstretched_length(straight, ea, par["ropes.pretension"][r], par["ropes.law"][r])
            )
            kwargs = {}
            if top.capstan:
                angs, slides, slide = [], [], U["l_drive_rate"][r]
                for j in range(1, n_div):
                    slide = slide + ldots[j - 1]
                    slides.append(slide)
                    if bodies[j - 1] == bodies[j] == bodies[j + 1]:
                        ang = self._derive(
                            regularised_angle(u_raw[j], u_raw[j + 1], par["angle_eps"])
                        )
                    else:
                        ang = regularised_angle(u_end[j - 1], u_start[j], par["angle_eps"])
                    angs.append(ang)
                kwargs = {
                    "angles": angs,
                    "slides": slides,
                    "friction": par["ropes.friction"][r],
                    "v_eps": par["ropes.velocity_eps"][r],
                }
            tj, length, energy = rope_tensions(
                lengths, ea=ea, l0=l0, law=par["ropes.law"][r], l_drive=U["l_drive"][r], **kwargs
            )
            tensions.extend(tj)
            rope_lengths.append(length)
            rope_energy = rope_energy + energy
            for j in range(1, n_div + 1):
                if bodies[j - 1] == bodies[j]:
                    # internal to one body: equal and opposite, no net wrench
                    continue
                i0, i1 = self.link_node(bodies[j - 1]), self.link_node(bodies[j])
                f0 = tj[j - 1] * u_start[j - 1]
                f1 = -tj[j - 1] * u_end[j - 1]
                rope_f[i0] += f0
                rope_n[i0] += ca.cross(locs[j - 1], f0)
                rope_f[i1] += f1
                rope_n[i1] += ca.cross(locs[j], f1)
        for i in range(nn):
            fn[i] += rope_n[i]
            ff[i] += rope_f[i]

        # connecting ropes as joint forces
        kc = [
            self._derive(
                2.0
                * par["groups.area"][g]
                * par["groups.youngs_modulus"][g]
                * par["groups.joint_radius"][g] ** 2
                / par["groups.spring_length"][g]
            )
            for g in range(top.n_groups)
        ]
        tau, spring_energy = connecting_springs(
            top.group_links(), angles, rates, kc, par["groups.damping"]
        )

        qdd = self._aba(nodes, rj, w, v, cw, cv, inertia, fn, ff, tau)

        # state derivative
        quat = X["quaternion"]
        om = X["angular_velocity"]
        qw, qx, qy, qz = quat[0], quat[1], quat[2], quat[3]
        quat_dot = 0.5 * ca.vertcat(
            -qx * om[0] - qy * om[1] - qz * om[2],
            qw * om[0] + qy * om[2] - qz * om[1],
            qw * om[1] + qz * om[0] - qx * om[2],
            qw * om[2] + qx * om[1] - qy * om[0],
        )
        self.xdot = ca.vertcat(
            ca.mtimes(rw[0], X["linear_velocity"]), quat_dot, X["joint_rates"], qdd
        )

        # diagnostics
        ke, lin, ang_o, mass, mcom = (
            SX(0.0),
            SX.zeros(3, 1),
            SX.zeros(3, 1),
            SX(0.0),
            SX.zeros(3, 1),
        )
        for b in range(top.n_links + 1):
            i = self.link_node(b)
            hn, hf = sp.inertia_times(inertia[i], w[i], v[i])
            ke = ke + 0.5 * (ca.dot(w[i], hn) + ca.dot(v[i], hf))
            pf = ca.mtimes(rw[i], hf)
            lin = lin + pf
            ang_o = ang_o + ca.mtimes(rw[i], hn) + ca.cross(pw[i], pf)
            mb = inertia[i][2][0, 0]
            mc = ca.vertcat(inertia[i][1][2, 1], inertia[i][1][0, 2], inertia[i][1][1, 0])
            mass = mass + mb
            mcom = mcom + mb * pw[i] + ca.mtimes(rw[i], mc)
        com = mcom / mass
        ang_c = ang_o - ca.cross(com, lin)
        tip_pos = pw[last] + ca.mtimes(rw[last], tip_origin)
        bodies = [self.link_node(b) for b in range(top.n_links + 1)]
        self.y = ca.vertcat(
            *[pw[i] for i in bodies],
            *[ca.reshape(rw[i].T, 9, 1) for i in bodies],
            tip_pos,
            ca.reshape(rw[last].T, 9, 1),
            *tensions,
            *rope_lengths,
            ke,
            spring_energy,
            rope_energy,
            lin,
            ang_c,
            com,
        )
        self.kinetic_energy = ke
        self.potential_energy = spring_energy + rope_energy
        self.joint_forces = ca.vertcat(*tau)
        self.rope_wrenches = ca.vertcat(*[ca.vertcat(rope_f[i], rope_n[i]) for i in bodies])
        self.qdd = qdd
        self.d = ca.vertcat(*self._d_syms)
        self.d_expr = ca.vertcat(*self._d_exprs)
        if ca.depends_on(self.d_expr, ca.vertcat(self.x, self.u, self.d)):
            raise AssertionError("a derived parameter depends on the state, input or d")

    # ------------------------------------------------------------------ ABA
    def _aba(self, nodes, rj, w, v, cw, cv, inertia, fn, ff, tau):
        nn = len(nodes)
        zero3 = SX.zeros(3, 3)
        ia = [inertia[i] if inertia[i] is not None else (zero3, zero3, zero3) for i in range(nn)]
        pn, pf = [None] * nn, [None] * nn
        for i in range(nn):
            if inertia[i] is None:
                pn[i], pf[i] = -fn[i], -ff[i]
            else:
                hn, hf = sp.inertia_times(inertia[i], w[i], v[i])
                bn, bf = sp.cross_force(w[i], v[i], hn, hf)
                pn[i], pf[i] = bn - fn[i], bf - ff[i]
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
            n2 = pn[i] + ca.mtimes(a2, cw[i]) + ca.mtimes(b2, cv[i]) + ua[i] * gain
            f2 = pf[i] + ca.mtimes(b2.T, cw[i]) + ca.mtimes(c2, cv[i]) + ub[i] * gain
            ip = sp.inertia_to_parent((a2, b2, c2), rj[i], nd.offset)
            ia[nd.parent] = sp.add_inertia(ia[nd.parent], ip)
            np_, fp_ = sp.force_to_parent(n2, f2, rj[i], nd.offset)
            pn[nd.parent] = pn[nd.parent] + np_
            pf[nd.parent] = pf[nd.parent] + fp_
        a0, b0, c0 = ia[0]
        aw, av = sp.cholesky_solve6(a0, b0, c0, -pn[0], -pf[0])
        acc_w, acc_v = [aw] + [None] * (nn - 1), [av] + [None] * (nn - 1)
        qdd = [None] * self.top.n_joints
        for i in range(1, nn):
            nd = nodes[i]
            wi, vi = sp.motion_to_child(acc_w[nd.parent], acc_v[nd.parent], rj[i], nd.offset)
            wi, vi = wi + cw[i], vi + cv[i]
            qi = (uu[i] - ca.dot(ua[i], wi) - ca.dot(ub[i], vi)) / dd[i]
            e = SX.zeros(3, 1)
            e[nd.axis] = qi
            acc_w[i], acc_v[i] = wi + e, vi
            qdd[nd.joint] = qi
        return ca.vertcat(av, aw, *qdd)

    # ------------------------------------------------------------------ functions
    def functions(self) -> dict[str, ca.Function]:
        """The CasADi functions that the generated C library exports.

        ``ropearm_derived(p) -> d`` computes the derived parameters once per parameter set;
        ``ropearm_ode(x, u, p, d) -> xdot`` and ``ropearm_outputs(x, u, p, d) -> y``.
        """
        args, names = [self.x, self.u, self.p, self.d], ["x", "u", "p", "d"]
        return {
            "derived": ca.Function("ropearm_derived", [self.p], [self.d_expr], ["p"], ["d"]),
            "ode": ca.Function("ropearm_ode", args, [self.xdot], names, ["xdot"]),
            "outputs": ca.Function("ropearm_outputs", args, [self.y], names, ["y"]),
        }

    def with_derived(self, expr: SX) -> SX:
        """``expr`` with the derived parameters substituted, a function of (x, u, p) only."""
        return ca.substitute(expr, self.d, self.d_expr)

    def analysis_functions(self) -> dict[str, ca.Function]:
        """Functions of (x, u, p) for analysis and tests (evaluated by CasADi)."""
        top = self.top
        args, names = [self.x, self.u, self.p], ["x", "u", "p"]
        vel = self.x[top.nq :]
        sub = self.with_derived
        ke = sub(self.kinetic_energy)
        exprs = {
            "mass_matrix": ca.hessian(ke, vel)[0],
            "qdd": sub(self.qdd),
            "xdot": sub(self.xdot),
            "outputs": sub(self.y),
            "joint_forces": sub(self.joint_forces),
            "rope_wrenches": sub(self.rope_wrenches),
            "kinetic_energy": ke,
            "potential_energy": sub(self.potential_energy),
        }
        return {k: ca.Function(f"ropearm_{k}", args, [e], names, [k]) for k, e in exprs.items()}
