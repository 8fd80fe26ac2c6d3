"""The expression graph of one topology in looped form (CasADi MX over SX kernels).

The same model as :class:`ropearm.dynamics.symbolic.SymbolicModel`, the same inputs,
outputs and variants, but every repeated structure is one kernel called in a loop
(``map`` for independent steps, ``mapaccum`` for the recursions along the chain and the
scans along a rope), so the generated C grows with the number of kernel kinds, not with the
number of links and rope divisions. The recursions stay O(N): the joint-space dynamics is
the articulated-body algorithm (``aba``), or for the ``reduced`` rigid formulations the
group-coordinate mass matrix from one unit-acceleration Newton-Euler pass per group
coordinate (``T^T M T``) and Newton-Euler for the bias.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from .. import contact, steps
from .. import diagnostics as diag
from .. import spatial as sp
from ..exports import (
    ARG_NAMES,
    analysis_functions_mx,
    exported_functions,
    saddle_point_accelerations,
)
from ..interface import SymbolicDynamics
from ..layout import input_layout, output_layout, parameter_layout, state_layout
from ..outputs import check_expressions
from ..topology import Topology, constraint_matrix, group_matrix, looped_routing_problem
from . import chain_kernels as ck
from .derived import derived_function, derived_pack, joint_frames
from .indexing import RopeIndex, group_sum, pair_difference, sparse_dm
from .ropes import rope_network

SX, MX = ca.SX, ca.MX

#: the row-major order of a column-major 3 x 3 (``body_rotation`` output)
ROW_MAJOR = [0, 3, 6, 1, 4, 7, 2, 5, 8]


def _platform_kernel() -> ca.Function:
    """Platform rotation (column major), origin velocity in the world and quaternion rate."""
    from ..symbolic import quaternion_rate

    quat, lin, ang = SX.sym("quat", 4), SX.sym("lin", 3), SX.sym("ang", 3)
    rot = sp.quat_to_matrix(quat)
    return ca.Function(
        "ropearm_k_platform",
        [quat, lin, ang],
        [ca.reshape(rot, 9, 1), ca.mtimes(rot, lin), quaternion_rate(quat, ang)],
    )


def _external_kernel() -> ca.Function:
    """The input wrenches (world) as body wrenches of the platform and the last link."""
    rw0, rwl, tip = SX.sym("rw0", 9), SX.sym("rw_last", 9), SX.sym("tip_origin", 3)
    fp, tp, ft, tt = (SX.sym(n, 3) for n in ("fp", "tp", "ft", "tt"))
    from ..symbolic import world_wrench_in_body

    platform = world_wrench_in_body(ck.mat3(rw0), fp, tp)
    last = world_wrench_in_body(ck.mat3(rwl), ft, tt, tip)
    return ca.Function(
        "ropearm_k_external",
        [rw0, rwl, tip, fp, tp, ft, tt],
        [ca.vertcat(*platform), ca.vertcat(*last)],
    )


def _aba_root_kernel() -> ca.Function:
    """The platform's acceleration: its articulated inertia with the chain's, solved."""
    inertia, w, v = SX.sym("inertia", ck.INERTIA), SX.sym("w", 3), SX.sym("v", 3)
    fn, ff = SX.sym("fn", 3), SX.sym("ff", 3)
    carry, c = ck.ARTICULATED.sym("chain")
    body = ck.inertia_of(inertia)
    ia = sp.ArticulatedInertia.of_body(body) + ck.articulated_of(c["ia"])
    pn, pf = steps.body_bias(body, w, v, fn, ff)
    aw, av = steps.aba_root(ia, pn + c["pn"], pf + c["pf"])
    return ca.Function("ropearm_k_aba_root", [inertia, w, v, fn, ff, carry], [aw, av])


def _rnea_root_kernel() -> ca.Function:
    """The platform's generalized force (force, moment; platform frame) in Newton-Euler."""
    inertia, w, v = SX.sym("inertia", ck.INERTIA), SX.sym("w", 3), SX.sym("v", 3)
    fn, ff, acc = SX.sym("fn", 3), SX.sym("ff", 3), SX.sym("acc", 6)
    carry = SX.sym("chain", 6)
    body = ck.inertia_of(inertia)
    pn, pf = steps.body_bias(body, w, v, fn, ff)
    an, af = body.times(acc[0:3], acc[3:6])
    pn, pf = pn + an + carry[0:3], pf + af + carry[3:6]
    return ca.Function("ropearm_k_rnea_root", [inertia, w, v, fn, ff, acc, carry], [pf, pn])


def _body_diagnostics_kernel() -> ca.Function:
    """Kinetic energy (J), world momenta (linear; angular about the world origin), mass
    (kg) and world first moment (kg*m) of one body."""
    inertia, w, v = SX.sym("inertia", ck.INERTIA), SX.sym("w", 3), SX.sym("v", 3)
    rw, pw = SX.sym("rw", 9), SX.sym("pw", 3)
    body, rot = ck.inertia_of(inertia), ck.mat3(rw)
    hn, hf = body.times(w, v)
    lin, ang = diag.body_world_momentum(rot, pw, hn, hf)
    return ca.Function(
        "ropearm_k_body_diagnostics",
        [inertia, w, v, rw, pw],
        [ca.vertcat(diag.body_kinetic_energy(w, v, hn, hf), lin, ang, body.mass,
                    diag.body_world_first_moment(rot, pw, body))],
    )  # fmt: skip


def _cholesky_kernel(n: int) -> ca.Function:
    """``x`` with ``M x = b`` for a symmetric positive definite n x n M (unrolled)."""
    m, b = SX.sym("M", n, n), SX.sym("b", n)
    rows = [[m[i, j] for j in range(n)] for i in range(n)]
    x = sp.cholesky_solve(rows, [b[i] for i in range(n)])
    return ca.Function("ropearm_k_cholesky", [m, b], [ca.vertcat(*x)])


def _reversed(m: MX) -> MX:
    return m[:, list(range(m.size2() - 1, -1, -1))]


def _column(v: MX, n: int) -> MX:
    """``v`` as an n x 1 column (a list index of a 1 x 1 block gives a row)."""
    return ca.reshape(v, n, 1)


def _first(arrays: list[MX]) -> list[MX]:
    """The mount joint's column of every per-joint array."""
    return [a[:, 0] for a in arrays]


def _rest(arrays: list[MX]) -> list[MX]:
    """The columns of the joints after the mount."""
    return [a[:, 1:] for a in arrays]


def _join(first: list[MX], rest: list[MX]) -> list[MX]:
    """Per-joint results of the mount joint and of the others, one column per joint."""
    return [ca.horzcat(a, b) for a, b in zip(first, rest, strict=True)] if rest else first


def _outward_pass(kernel_of, name: str, carry: MX, mount: list[MX], chain: list[MX]):
    """A recursion from the mount outwards: ``kernel_of(True)`` over the mount joint, then
    ``kernel_of(False)`` by ``mapaccum`` over the others (``mount``, ``chain``: their
    per-step arguments). The results (carries first) of the mount joint and of the others
    (empty if there are none), one column per joint."""
    first = kernel_of(True).call([carry, *mount])
    n = chain[0].size2()
    rest = kernel_of(False).mapaccum(name, n).call([first[0], *chain]) if n else []
    return first, rest


def _inward_pass(kernel_of, name: str, carry: MX, mount: list[MX], chain: list[MX]):
    """A recursion from the tip inwards: ``kernel_of(False)`` by ``mapaccum`` over the joints
    after the mount, from the last, then ``kernel_of(True)`` over the mount joint. The carry
    it hands the platform, and the per-step results of the mount joint and of the others
    (in joint order; empty if there are none)."""
    n = chain[0].size2()
    rest = []
    if n:
        loop = kernel_of(False).mapaccum(name, n)
        carries, *rest = loop.call([carry, *[_reversed(a) for a in chain]])
        carry = carries[:, n - 1]
    final, *first = kernel_of(True).call([carry, *mount])
    return final, first, [_reversed(r) for r in rest]


class LoopedModel(SymbolicDynamics):
    """Symbols, expressions and CasADi functions of one topology (and variant), looped
    (the :class:`~ropearm.dynamics.interface.SymbolicDynamics` of a looped topology)."""

    def __init__(self, top: Topology) -> None:
        problem = looped_routing_problem(top)
        if problem:
            raise ValueError(f"codegen: {problem}")
        self.top = top
        self.x_layout = state_layout(top)
        self.u_layout = input_layout(top)
        self.p_layout = parameter_layout(top)
        self.y_layout = output_layout(top)
        self.index = RopeIndex.of(top)
        self.d_pack = derived_pack(top, self.index)
        self.x = MX.sym("x", self.x_layout.size)
        self.u = MX.sym("u", self.u_layout.size)
        self.p = MX.sym("p", self.p_layout.size)
        self.d = MX.sym("d", self.d_pack.size)
        self.derived = derived_function(top, self.index)
        self._build()

    # ------------------------------------------------------------------ build
    def _build(self) -> None:
        top, n = self.top, self.top.n_links
        X, U = self.x_layout.unpack(self.x), self.u_layout.unpack(self.u)
        par = self.p_layout.unpack(self.p)
        D = {name: self.d[a:b] for name, (a, b) in self.d_pack.offsets.items()}
        self.inertia = ca.reshape(D["inertia"], ck.INERTIA, n + 1)
        self.angles, self.rates = self._full_coordinates(X)
        rw0, pos_rate, quat_rate = _platform_kernel()(
            X["quaternion"], X["linear_velocity"], X["angular_velocity"]
        )
        self.offsets, fixed = joint_frames(top, par)
        self._outward(X, rw0, fixed)
        ropes_mode = "tension" if top.variant == "rigid" else "elastic"
        self.ropes = rope_network(
            top, self.index, par, D, self.joint_geometry, self.twists, U["drive"],
            U["drive_rate"], ropes_mode,
        )  # fmt: skip
        self.tip_origin = ca.vertcat(0, 0, par["links.length"][n - 1]) + par["tip.offset"]
        self.wrenches = self.ropes.wrenches + self._external(U)
        self.contacts = (
            contact.capsule_pairs(top.obstacles, self._capsule_columns(par))
            if top.obstacles
            else None
        )
        if self.contacts is not None:
            self.wrenches = self.wrenches + self._contact_wrenches(par)
        self.tau, self.spring_energy = self._connecting_torques(par, D)
        rates = X["group_rates" if top.formulation == "reduced" else "joint_rates"]
        self.kinematic_rates = ca.vertcat(pos_rate, quat_rate, rates)
        self._formulation(par)
        self._diagnostics()
        self.joint_forces = self.tau
        self.rope_wrenches = ca.vec(
            ca.vertcat(self.ropes.wrenches[3:6, :], self.ropes.wrenches[0:3, :])
        )
        self.y = self._outputs()

    def _full_coordinates(self, X: dict) -> tuple[MX, MX]:
        if self.top.formulation != "reduced":
            return X["joint_angles"], X["joint_rates"]
        t = sparse_dm(group_matrix(self.top)[6:, 6:])
        return ca.mtimes(t, X["group_angles"]), ca.mtimes(t, X["group_rates"])

    def _outward(self, X: dict, rw0: MX, fixed: MX) -> None:
        """Poses, twists and velocity-product accelerations of every joint and body, and
        the :data:`~.chain_kernels.JOINT` columns the later passes take (:attr:`joints`:
        the mount joint's, and the others' one column per joint)."""
        top, n = self.top, self.top.n_links
        angle, rate = ca.reshape(self.angles, 2, n), ca.reshape(self.rates, 2, n)
        carry = [rw0, X["position"], X["angular_velocity"], X["linear_velocity"]]
        if top.capstan:
            carry.append(MX.zeros(6, 1))
        mount_in = {"angle": angle[:, 0], "rate": rate[:, 0], "offset": self.offsets[:, 0],
                    "fixed": fixed[:, 0]}  # fmt: skip
        chain_in = {"angle": angle[:, 1:], "rate": rate[:, 1:], "length": self.offsets[2, 1:]}
        first, rest = _outward_pass(
            lambda mount: ck.outward_kernel(top.capstan, mount), "ropearm_outward",
            ca.vertcat(*carry), ck.JOINT_IN[True].args(mount_in), ck.JOINT_IN[False].args(chain_in),
        )  # fmt: skip
        self.joints = {"mount": first[1], "chain": rest[1] if rest else MX(ck.JOINT[False].size, 0)}
        links = _join(first[:1], rest[:1])[0]
        self.rw = ca.horzcat(rw0, links[0:9, :])
        self.pw = ca.horzcat(X["position"], links[9:12, :])
        self.w = ca.horzcat(X["angular_velocity"], links[12:15, :])
        self.v = ca.horzcat(X["linear_velocity"], links[15:18, :])
        self.twists = ca.horzcat(MX.zeros(6, 1), links[18:24, :]) if top.capstan else None
        self.joint_geometry = {
            kind: self.joints[kind][0 : ck.GEOMETRY[kind == "mount"].size, :]
            for kind in ("mount", "chain")
        }

    def _external(self, U: dict) -> MX:
        n = self.top.n_links
        platform, last = _external_kernel()(
            self.rw[:, 0], self.rw[:, n], self.tip_origin, U["platform_force"],
            U["platform_torque"], U["tip_force"], U["tip_torque"],
        )  # fmt: skip
        return ca.horzcat(platform, MX.zeros(6, n - 1), last)

    def _capsule_columns(self, par: dict) -> contact.CapsuleColumns:
        """The contact kernels' inputs (:class:`~..contact.CapsuleColumns`): the links'
        capsules, then the tip's on the last link."""
        n = self.top.n_links
        bodies = [*range(1, n + 1), n]
        a = ca.horzcat(MX.zeros(3, n), self.tip_origin - ca.vertcat(0, 0, par["arm.tip_length"]))
        b = ca.horzcat(ca.vertcat(MX.zeros(2, n), par["links.length"].T), self.tip_origin)
        columns = contact.obstacle_columns(par, self.top.n_obstacles)
        platform = (self.rw[:, 0], self.pw[:, 0], self.w[:, 0], self.v[:, 0])
        return contact.CapsuleColumns(
            self.rw[:, bodies], self.pw[:, bodies], self.w[:, bodies], self.v[:, bodies], a, b,
            par["arm.radius"].T, columns, platform,
        )  # fmt: skip

    def _contact_wrenches(self, par: dict) -> MX:
        """The contact wrench of every body (6 x bodies, as :attr:`wrenches`)."""
        n, obstacles = self.top.n_links, self.top.obstacles
        cols = self._capsule_columns(par)
        on_capsules, on_platform = contact.capsule_wrenches(
            obstacles, cols, contact.capsule_bounds(obstacles, cols)
        )
        return ca.horzcat(on_platform, on_capsules[:, :n]) + ca.horzcat(
            MX.zeros(6, n), on_capsules[:, n]
        )

    def _connecting_torques(self, par: dict, D: dict) -> tuple[MX, MX]:
        """Joint torques (N*m) and elastic energy (J) of the connecting ropes."""
        top = self.top
        pairs = top.coupled_pairs()
        if top.variant != "elastic" or not pairs:
            return MX.zeros(top.n_joints, 1), MX(0.0)
        c = pair_difference(top)
        groups = [g for g, _i0, _i1 in pairs]
        dq = ca.mtimes(sparse_dm(c), self.angles)
        dr = ca.mtimes(sparse_dm(c), self.rates)
        kc, damping = (_column(v[groups], len(groups)) for v in (D["kc"], par["groups.damping"]))
        t = kc * (dq + damping * dr)
        tau = ca.mtimes(sparse_dm(-c.T), t)
        return tau, ca.sum1(0.5 * kc * dq * dq)

    # ------------------------------------------------------------------ dynamics
    def _link_loads(self) -> dict[str, MX]:
        """Every link's :data:`~.chain_kernels.LINK_LOAD` (one column per link)."""
        return {
            "inertia": self.inertia[:, 1:],
            "fn": self.wrenches[0:3, 1:],
            "ff": self.wrenches[3:6, 1:],
            "w": self.w[:, 1:],
            "v": self.v[:, 1:],
        }

    def _formulation(self, par: dict) -> None:
        self.xdot = self.mass_matrix_expr = self.bias_expr = self.stab_rhs = None
        if self.top.formulation == "aba":
            self.qdd = self._aba()
        elif self.top.formulation == "reduced":
            self.qdd = self._reduced()
        else:  # expansion: M a = b + G^T lambda, G a = stabilisation
            self._expansion_parts(par)
            self.qdd = saddle_point_accelerations(
                self.mass_matrix_expr, self.bias_expr, constraint_matrix(self.top),
                self.stab_rhs,
            )  # fmt: skip
        self.xdot = ca.vertcat(self.kinematic_rates, self.qdd)

    def _aba(self) -> MX:
        n = self.top.n_links
        loads = [*ck.LINK_LOAD.args(self._link_loads()), ca.reshape(self.tau, 2, n)]
        carry, first, rest = _inward_pass(
            ck.aba_inward_kernel, "ropearm_aba_inward", MX.zeros(ck.ARTICULATED.size, 1),
            [*_first(loads), self.joints["mount"]], [*_rest(loads), self.joints["chain"]],
        )  # fmt: skip
        aw, av = _aba_root_kernel()(
            self.inertia[:, 0], self.w[:, 0], self.v[:, 0], self.wrenches[0:3, 0],
            self.wrenches[3:6, 0], carry,
        )  # fmt: skip
        first, rest = _outward_pass(
            ck.aba_outward_kernel, "ropearm_aba_outward", ca.vertcat(aw, av),
            [self.joints["mount"], *first], [self.joints["chain"], *rest],
        )  # fmt: skip
        qdd = _join(first[1:], rest[1:])[0]
        return ca.vertcat(av, aw, ca.vec(qdd))

    def _rnea(
        self, acc: MX, loads: dict, platform: dict, joints: dict, with_rates: bool = True
    ) -> MX:
        """``M a - b`` (without the joint forces) by Newton-Euler for the accelerations
        ``acc`` (platform linear, angular, joints) with the link ``loads``, the platform's
        ``inertia``, twist (``w``, ``v``) and ``wrench`` and the :data:`~.chain_kernels.JOINT`
        columns ``joints`` (as :attr:`joints`; ``with_rates=False``: without their
        velocity products, for unit-acceleration passes)."""
        n = self.top.n_links
        platform_acc = ca.vertcat(acc[3:6], acc[0:3])
        qdd = ca.reshape(acc[6:], 2, n)
        first, rest = _outward_pass(
            lambda mount: ck.rnea_outward_kernel(mount, with_rates), "ropearm_rnea_outward",
            platform_acc, [joints["mount"], qdd[:, 0]], [joints["chain"], qdd[:, 1:]],
        )  # fmt: skip
        loads = ck.LINK_LOAD.args(loads)
        carry, gen_first, gen_rest = _inward_pass(
            ck.rnea_inward_kernel, "ropearm_rnea_inward", MX.zeros(6, 1),
            [*_first(loads), first[0], joints["mount"]],
            [*_rest(loads), *rest[:1], joints["chain"]],
        )  # fmt: skip
        pf, pn = _rnea_root_kernel()(
            platform["inertia"], platform["w"], platform["v"], platform["wrench"][0:3],
            platform["wrench"][3:6], platform_acc, carry,
        )  # fmt: skip
        return ca.vertcat(pf, pn, ca.vec(_join(gen_first, gen_rest)[0]))

    def _bias(self) -> MX:
        """``b = Q - C(q, v)`` (generalized forces, full coordinates)."""
        return -self.full_residual(MX.zeros(6 + self.top.n_joints, 1))

    def _mass_columns(self, columns: np.ndarray) -> MX:
        """``M(q) columns`` (full coordinates) by one unit-acceleration Newton-Euler pass per
        column, mapped over the columns: no velocities, no applied forces."""
        n = self.top.n_links
        inertia = MX.sym("inertia", self.inertia.shape)
        joints = {kind: MX.sym(kind, self.joints[kind].shape) for kind in ("mount", "chain")}
        acc = MX.sym("acc", columns.shape[0])
        zero = MX.zeros(3, n)
        loads = {"inertia": inertia[:, 1:], "fn": zero, "ff": zero, "w": zero, "v": zero}
        platform = {"inertia": inertia[:, 0], "w": MX.zeros(3, 1), "v": MX.zeros(3, 1),
                    "wrench": MX.zeros(6, 1)}  # fmt: skip
        column = self._rnea(acc, loads, platform, joints, with_rates=False)
        f = ca.Function(
            "ropearm_mass_column", [inertia, joints["mount"], joints["chain"], acc], [column]
        )
        return f.map(columns.shape[1])(
            self.inertia, self.joints["mount"], self.joints["chain"], ca.DM(columns)
        )

    def _reduced(self) -> MX:
        """Group-coordinate accelerations of ``T^T M T a_r = T^T b``."""
        t = group_matrix(self.top)
        m_r = ca.mtimes(sparse_dm(t.T), self._mass_columns(t))
        rhs = ca.mtimes(sparse_dm(t.T), self._bias())
        return _cholesky_kernel(t.shape[1])(m_r, rhs)

    def _expansion_parts(self, par: dict) -> None:
        nv = 6 + self.top.n_joints
        self.mass_matrix_expr = self._mass_columns(np.eye(nv))
        self.bias_expr = self._bias()
        g = constraint_matrix(self.top)
        gq = ca.mtimes(sparse_dm(g[:, 6:]), self.angles)
        gv = ca.mtimes(sparse_dm(g), self.x[self.top.nq :])
        self.stab_rhs = -par["stabilization.alpha"] * gv - par["stabilization.beta"] * gq

    def mass_matrix(self) -> MX:
        """M(q) in full coordinates (platform twist, joint rates): one unit-acceleration
        Newton-Euler pass per column, O(N^2)."""
        return self._mass_columns(np.eye(6 + self.top.n_joints))

    def inverse_dynamics_residual(self, acc: MX) -> MX:
        """``M(q) a - b(x, u)`` in the formulation's velocity coordinates (as
        :meth:`SymbolicModel.inverse_dynamics_residual`): ``T^T`` times the full residual of
        ``T acc`` when reduced."""
        if self.top.formulation != "reduced":
            return self.full_residual(acc)
        t = group_matrix(self.top)
        return ca.mtimes(sparse_dm(t.T), self.full_residual(ca.mtimes(sparse_dm(t), acc)))

    def full_residual(self, acc: MX) -> MX:
        """``M(q) a - b(x, u)`` in full coordinates for full-coordinate accelerations ``acc``
        (as :meth:`SymbolicModel.full_residual`)."""
        platform = {"inertia": self.inertia[:, 0], "w": self.w[:, 0], "v": self.v[:, 0],
                    "wrench": self.wrenches[:, 0]}  # fmt: skip
        residual = self._rnea(acc, self._link_loads(), platform, self.joints)
        return residual - ca.vertcat(MX.zeros(6, 1), self.tau)

    def with_derived(self, expr: MX) -> MX:
        """``expr`` with the derived parameters computed from p: a function of (x, u, p)."""
        return ca.substitute(expr, self.d, self.derived(self.p))

    # ------------------------------------------------------------------ diagnostics
    def _diagnostics(self) -> None:
        nb = self.top.n_links + 1
        per_body = _body_diagnostics_kernel().map(nb)(self.inertia, self.w, self.v, self.rw,
                                                      self.pw)  # fmt: skip
        totals = ca.sum2(per_body)
        self.kinetic_energy = totals[0]
        self.linear_momentum = totals[1:4]
        angular_origin = totals[4:7]
        self.com = totals[8:11] / totals[7]
        self.angular_momentum = angular_origin - ca.cross(self.com, self.linear_momentum)
        self.contact_energy = (
            ca.sum1(ca.sum2(self.contacts["energy"])) if self.contacts is not None else MX(0.0)
        )
        self.potential_energy = self.spring_energy + self.ropes.energy + self.contact_energy

    def _constraint_violation(self) -> MX:
        top = self.top
        if not top.coupled_pairs():
            return MX.zeros(2, 1)
        c = sparse_dm(pair_difference(top))
        return ca.vertcat(
            ca.fmax(0.0, ca.mmax(ca.fabs(ca.mtimes(c, self.angles)))),
            ca.fmax(0.0, ca.mmax(ca.fabs(ca.mtimes(c, self.rates)))),
        )

    def _outputs(self) -> MX:
        """The output vector y: every block declared in
        :data:`~ropearm.dynamics.outputs.OUTPUTS`, in the order of :func:`output_layout`."""
        top, n = self.top, self.top.n_links
        last_rot = ck.mat3(self.rw[:, n])
        blocks = {
            "body_position": ca.vec(self.pw),
            "body_rotation": ca.vec(self.rw[ROW_MAJOR, :]),
            "tip_position": self.pw[:, n] + ca.mtimes(last_rot, self.tip_origin),
            "tip_rotation": self.rw[ROW_MAJOR, n],
            "tension": self.ropes.tensions,
            "rope_length": self.ropes.lengths,
            "group_bending": ca.mtimes(sparse_dm(group_sum(top)), self.angles),
            "constraint_violation": self._constraint_violation(),
            "kinetic_energy": self.kinetic_energy,
            "spring_energy": self.spring_energy,
            "rope_energy": self.ropes.energy,
            "linear_momentum": self.linear_momentum,
            "angular_momentum": self.angular_momentum,
            "com": self.com,
        }
        if top.obstacles:
            blocks.update(contact.contact_outputs(top.obstacles, self.contacts))
        check_expressions(blocks, "LoopedModel", top)
        parts = []
        for name, shape in self.y_layout.blocks:
            block = blocks[name]
            if block.numel() != int(np.prod(shape)):
                raise AssertionError(f"output {name}: {block.numel()} values for shape {shape}")
            parts.append(ca.vec(block))
        return ca.vertcat(*parts)

    # ------------------------------------------------------------------ functions
    def _ode(self) -> ca.Function:
        return ca.Function(
            "ropearm_ode", [self.x, self.u, self.p, self.d], [self.xdot], ARG_NAMES, ["xdot"]
        )

    def functions(self) -> dict[str, ca.Function]:
        """The CasADi functions the generated C library exports
        (:func:`~ropearm.dynamics.exports.exported_functions`)."""
        return exported_functions(self, self.derived, self._ode())

    def analysis_functions(self) -> dict[str, ca.Function]:
        """Functions of (x, u, p) for analysis and tests (the derived parameters computed
        inside), as :meth:`SymbolicModel.analysis_functions`
        (:func:`~..exports.analysis_functions_mx`)."""
        return analysis_functions_mx(self)
