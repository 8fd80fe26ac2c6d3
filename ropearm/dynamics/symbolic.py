"""The expression graph of one topology and model variant.

Built once per :class:`~ropearm.dynamics.topology.Topology` with the parameters as a symbolic
input, so any model of that topology evaluates the same graph (and the same generated C).

Variants (MODEL.md section 4):

* ``elastic`` (formulation ``aba``): connecting ropes as torsion springs, elastic driving
  ropes; an ODE solved by the O(N) articulated-body algorithm with the rope forces as body
  wrenches inside the recursion;
* ``rigid-connecting``: the connecting ropes become rigid constraints (the joints of a group
  equal, per axis; paper Eq. 40), the driving ropes stay elastic;
* ``rigid``: in addition the driving ropes are rigid with their motor tension as the input,
  distributed by the capstan law.

The constrained variants come in two formulations: ``reduced`` (exact reduction to group
coordinates, 6 + 2 n_groups velocities: ``T^T M T a_r = T^T b`` with M from the
composite-rigid-body algorithm and b from recursive Newton-Euler) and ``expansion`` (full
coordinates with Lagrange multipliers; the index-3 constraint is differentiated twice and
stabilised by Baumgarte's method, ``G a = -alpha G v - beta G q``, and the saddle-point system
is solved by a Schur complement with CasADi's generated LDL factorisation).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from . import spatial as sp
from .algorithms import aba, crba, rnea_bias
from .chain import Chain, link_node
from .derived import DerivedParameters
from .layout import input_layout, output_layout, parameter_layout, state_layout
from .rope_network import rope_forces
from .ropes import connecting_springs
from .topology import Topology

SX = ca.SX


def constraint_matrix(top: Topology) -> np.ndarray:
    """G of the connecting ropes: a row theta_i1 - theta_i0 per coupled pair
    (:meth:`Topology.coupled_pairs`) over the velocity coordinates of the full formulation.
    It is the rigid-connecting constraint Jacobian and the paper's J_theta."""
    pairs = top.coupled_pairs()
    g = np.zeros((len(pairs), 6 + top.n_joints))
    for row, (_grp, i0, i1) in enumerate(pairs):
        g[row, 6 + i1] = 1.0
        g[row, 6 + i0] = -1.0
    return g


def group_matrix(top: Topology) -> np.ndarray:
    """T with v_full = T v_reduced (every joint of group g moves with the group's angles)."""
    t = np.zeros((6 + top.n_joints, 6 + 2 * top.n_groups))
    t[:6, :6] = np.eye(6)
    for g, links in enumerate(top.group_links()):
        for k in links:
            for axis in (0, 1):
                t[6 + 2 * k + axis, 6 + 2 * g + axis] = 1.0
    return t


def _max_abs(values) -> SX:
    out = SX(0.0)
    for v in values:
        out = ca.fmax(out, ca.fabs(v))
    return out


class SymbolicModel:
    """Symbols, expressions and CasADi functions of one topology (and variant)."""

    def __init__(self, top: Topology) -> None:
        self.top = top
        self.x_layout = state_layout(top)
        self.u_layout = input_layout(top)
        self.p_layout = parameter_layout(top)
        self.y_layout = output_layout(top)
        self.x = SX.sym("x", self.x_layout.size)
        self.u = SX.sym("u", self.u_layout.size)
        self.p = SX.sym("p", self.p_layout.size)
        self.derive = DerivedParameters()
        self._build()
        self.d = self.derive.d
        self.d_expr = self.derive.d_expr
        if ca.depends_on(self.d_expr, ca.vertcat(self.x, self.u, self.d)):
            raise AssertionError("a derived parameter depends on the state, input or d")

    # ------------------------------------------------------------------ parameters
    def _params(self) -> dict:
        top, P = self.top, self.p_layout.unpack(self.p)
        n = top.n_links
        par = dict(P)
        par["links.com"] = [par["links.com"][3 * i : 3 * i + 3] for i in range(n)]
        par["links.inertia"] = [par["links.inertia"][6 * i : 6 * i + 6] for i in range(n)]
        par["mount.rotation"] = ca.reshape(par["mount.rotation"], 3, 3).T
        pts, fr, k, kf = [], [], 0, 0
        for bodies in top.rope_bodies:
            pts.append(
                [par["ropes.points"][3 * (k + j) : 3 * (k + j) + 3] for j in range(len(bodies))]
            )
            k += len(bodies)
            m = len(bodies) - 2
            fr.append([par["ropes.friction"][kf + j] for j in range(m)])
            kf += max(m, 0)
        par["ropes.points"] = pts
        par["ropes.friction"] = fr
        return par

    # ------------------------------------------------------------------ state
    def _full_coordinates(self, X: dict):
        """Joint angles and rates of every joint (expanded from group ones if reduced)."""
        top = self.top
        if top.formulation != "reduced":
            return (
                [X["joint_angles"][i] for i in range(top.n_joints)],
                [X["joint_rates"][i] for i in range(top.n_joints)],
            )
        angles, rates = [None] * top.n_joints, [None] * top.n_joints
        for g, links in enumerate(top.group_links()):
            for k in links:
                for axis in (0, 1):
                    angles[2 * k + axis] = X["group_angles"][2 * g + axis]
                    rates[2 * k + axis] = X["group_rates"][2 * g + axis]
        return angles, rates

    # ------------------------------------------------------------------ build
    def _build(self) -> None:
        top = self.top
        par = self._params()
        chain = Chain(top, par, self.derive)
        self.chain = chain
        X = self.x_layout.unpack(self.x)
        U = self.u_layout.unpack(self.u)
        angles, rates = self._full_coordinates(X)
        cs = chain.state(
            X["position"],
            X["quaternion"],
            angles,
            X["linear_velocity"],
            X["angular_velocity"],
            rates,
        )
        self.chain_state = cs
        nn = chain.n_nodes
        last = chain.last

        # external body wrenches (node frame, about the node origin)
        fn = [SX.zeros(3, 1) for _ in range(nn)]
        ff = [SX.zeros(3, 1) for _ in range(nn)]
        fn[0] += ca.mtimes(cs.rw[0].T, U["platform_torque"])
        ff[0] += ca.mtimes(cs.rw[0].T, U["platform_force"])
        f_tip = ca.mtimes(cs.rw[last].T, U["tip_force"])
        fn[last] += ca.mtimes(cs.rw[last].T, U["tip_torque"]) + ca.cross(chain.tip_origin, f_tip)
        ff[last] += f_tip

        mode = "tension" if top.variant == "rigid" else "elastic"
        ropes = rope_forces(chain, cs, par, self.derive, U["drive"], U["drive_rate"], mode)
        for i in range(nn):
            fn[i] += ropes.wrench_n[i]
            ff[i] += ropes.wrench_f[i]

        if top.variant == "elastic":
            kc = [
                self.derive(
                    2.0
                    * par["groups.area"][g]
                    * par["groups.youngs_modulus"][g]
                    * par["groups.joint_radius"][g] ** 2
                    / par["groups.spring_length"][g]
                )
                for g in range(top.n_groups)
            ]
            tau, spring_energy = connecting_springs(
                top.coupled_pairs(), angles, rates, kc, par["groups.damping"]
            )
        else:  # rigid connecting ropes: constraint forces only, no energy
            tau, spring_energy = [SX(0.0)] * top.n_joints, SX(0.0)

        quat = X["quaternion"]
        om = X["angular_velocity"]
        qw, qx, qy, qz = quat[0], quat[1], quat[2], quat[3]
        quat_dot = 0.5 * ca.vertcat(
            -qx * om[0] - qy * om[1] - qz * om[2],
            qw * om[0] + qy * om[2] - qz * om[1],
            qw * om[1] + qz * om[0] - qx * om[2],
            qw * om[2] + qx * om[1] - qy * om[0],
        )
        pos_dot = ca.mtimes(cs.rw[0], X["linear_velocity"])
        rates_name = "group_rates" if top.formulation == "reduced" else "joint_rates"
        self.kinematic_rates = ca.vertcat(pos_dot, quat_dot, X[rates_name])

        self.xdot = None
        self.expansion_parts = None
        if top.formulation == "aba":
            self.qdd = aba(chain, cs, fn, ff, tau)
            self.xdot = ca.vertcat(self.kinematic_rates, self.qdd)
        elif top.formulation == "reduced":
            mass = crba(chain, cs)
            bias = rnea_bias(chain, cs, fn, ff, tau)
            t = group_matrix(top)
            cols = [np.nonzero(t[:, c])[0] for c in range(t.shape[1])]
            m_r = [
                [
                    sum((mass[i][j] for i in cols[a] for j in cols[b]), SX(0.0))
                    for b in range(len(cols))
                ]
                for a in range(len(cols))
            ]
            for a in range(len(cols)):
                for b in range(a):
                    m_r[a][b] = m_r[b][a]
            rhs = [sum((bias[i] for i in cols[a]), SX(0.0)) for a in range(len(cols))]
            self.qdd = ca.vertcat(*sp.cholesky_solve(m_r, rhs))
            self.xdot = ca.vertcat(self.kinematic_rates, self.qdd)
        else:  # expansion: the solve happens in an MX function (see functions())
            mass = crba(chain, cs)
            self.mass_matrix_expr = ca.vertcat(*[ca.horzcat(*row) for row in mass])
            self.bias_expr = rnea_bias(chain, cs, fn, ff, tau)
            g = constraint_matrix(top)
            q_angles = ca.vertcat(*angles)
            v_all = self.x[self.top.nq :]
            gq = ca.mtimes(g[:, 6:], q_angles)
            gv = ca.mtimes(g, v_all)
            self.stab_rhs = -par["stabilization.alpha"] * gv - par["stabilization.beta"] * gq

        # diagnostics
        ke, lin, ang_o, mass_tot, mcom = (
            SX(0.0),
            SX.zeros(3, 1),
            SX.zeros(3, 1),
            SX(0.0),
            SX.zeros(3, 1),
        )
        for b in range(top.n_links + 1):
            i = link_node(b)
            hn, hf = sp.inertia_times(chain.inertia[i], cs.w[i], cs.v[i])
            ke = ke + 0.5 * (ca.dot(cs.w[i], hn) + ca.dot(cs.v[i], hf))
            pf = ca.mtimes(cs.rw[i], hf)
            lin = lin + pf
            ang_o = ang_o + ca.mtimes(cs.rw[i], hn) + ca.cross(cs.pw[i], pf)
            mb = chain.inertia[i][2][0, 0]
            mc = ca.vertcat(
                chain.inertia[i][1][2, 1], chain.inertia[i][1][0, 2], chain.inertia[i][1][1, 0]
            )
            mass_tot = mass_tot + mb
            mcom = mcom + mb * cs.pw[i] + ca.mtimes(cs.rw[i], mc)
        com = mcom / mass_tot
        ang_c = ang_o - ca.cross(com, lin)
        tip_pos = cs.pw[last] + ca.mtimes(cs.rw[last], chain.tip_origin)
        group_bending = []
        for links in top.group_links():
            for axis in (0, 1):
                group_bending.append(sum((angles[2 * k + axis] for k in links), SX(0.0)))
        pairs = [(i0, i1) for _g, i0, i1 in top.coupled_pairs()]
        violation = ca.vertcat(
            _max_abs([angles[j] - angles[i] for i, j in pairs]),
            _max_abs([rates[j] - rates[i] for i, j in pairs]),
        )
        bodies = [link_node(b) for b in range(top.n_links + 1)]
        self.y = ca.vertcat(
            *[cs.pw[i] for i in bodies],
            *[ca.reshape(cs.rw[i].T, 9, 1) for i in bodies],
            tip_pos,
            ca.reshape(cs.rw[last].T, 9, 1),
            *ropes.tensions,
            *ropes.lengths,
            *group_bending,
            violation,
            ke,
            spring_energy,
            ropes.energy,
            lin,
            ang_c,
            com,
        )
        self.kinetic_energy = ke
        self.potential_energy = spring_energy + ropes.energy
        self.joint_forces = ca.vertcat(*tau)
        self.rope_wrenches = ca.vertcat(
            *[ca.vertcat(ropes.wrench_f[i], ropes.wrench_n[i]) for i in bodies]
        )

    # ------------------------------------------------------------------ functions
    def _expansion_ode(self) -> ca.Function:
        """xdot of the expansion formulation: M a = b + G^T lambda, G a = stabilisation."""
        args = [self.x, self.u, self.p, self.d]
        top = self.top
        parts = ca.Function(
            "ropearm_expansion_parts",
            args,
            [self.mass_matrix_expr, self.bias_expr, self.kinematic_rates, self.stab_rhs],
        )
        mx = [ca.MX.sym(n, s.shape) for n, s in zip("xupd", args, strict=True)]
        mass, bias, kin, gamma = parts(*mx)
        g = ca.DM(constraint_matrix(top))
        sol = ca.solve(mass, ca.horzcat(bias, g.T), "ldl")
        free, resp = sol[:, 0], sol[:, 1:]
        lam = ca.solve(ca.mtimes(g, resp), gamma - ca.mtimes(g, free), "ldl")
        acc = free + ca.mtimes(resp, lam)
        return ca.Function(
            "ropearm_ode", mx, [ca.vertcat(kin, acc)], ["x", "u", "p", "d"], ["xdot"]
        )

    def functions(self) -> dict[str, ca.Function]:
        """The CasADi functions that the generated C library exports.

        ``ropearm_derived(p) -> d`` computes the derived parameters once per parameter set;
        ``ropearm_ode(x, u, p, d) -> xdot`` and ``ropearm_outputs(x, u, p, d) -> y``.
        """
        args, names = [self.x, self.u, self.p, self.d], ["x", "u", "p", "d"]
        if self.top.formulation == "expansion":
            ode = self._expansion_ode()
        else:
            ode = ca.Function("ropearm_ode", args, [self.xdot], names, ["xdot"])
        out = {
            "derived": ca.Function("ropearm_derived", [self.p], [self.d_expr], ["p"], ["d"]),
            "ode": ode,
            "outputs": ca.Function("ropearm_outputs", args, [self.y], names, ["y"]),
        }
        if self.top.jacobian:
            dx = SX.sym("dx", self.x.numel())
            out["ode_jvp"] = ca.Function(
                "ropearm_ode_jvp",
                [*args, dx],
                [ca.jtimes(self.xdot, self.x, dx)],
                [*names, "dx"],
                ["jdx"],
            )
        return out

    def with_derived(self, expr: SX) -> SX:
        """``expr`` with the derived parameters substituted, a function of (x, u, p) only."""
        return ca.substitute(expr, self.d, self.d_expr)

    def analysis_functions(self) -> dict[str, ca.Function]:
        """Functions of (x, u, p) for analysis and tests (evaluated by CasADi)."""
        args, names = [self.x, self.u, self.p], ["x", "u", "p"]
        sub = self.with_derived
        exprs = {
            "outputs": sub(self.y),
            "joint_forces": sub(self.joint_forces),
            "rope_wrenches": sub(self.rope_wrenches),
            "kinetic_energy": sub(self.kinetic_energy),
            "potential_energy": sub(self.potential_energy),
        }
        if self.xdot is not None:
            exprs["xdot"] = sub(self.xdot)
            exprs["qdd"] = sub(self.qdd)
        return {k: ca.Function(f"ropearm_{k}", args, [e], names, [k]) for k, e in exprs.items()}
