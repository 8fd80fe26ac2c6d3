"""The unrolled expression graph of a topology with obstacles: :class:`ContactGraph`.

The arm is :class:`~ropearm.dynamics.symbolic.SymbolicModel` as ever, one SX expression,
except that its nodes' contact wrenches are an input (``contact_w``). Around it, in MX, the
contacts are kernel calls mapped over the capsules (:mod:`.contact`), as in the looped
graph: the exact kernel for the outputs and the analyses, the broad-phase one (a real
branch in the C: a pair that cannot touch costs a bounding-sphere test) for the exported
right-hand side and its Jacobian. So the generated code grows with the kinds of obstacle,
not with links x obstacles, and an obstacle far from the arm costs next to nothing per step.

It is a complete :class:`~ropearm.dynamics.interface.SymbolicDynamics` (MX expressions in
MX symbols ``x``, ``u``, ``p``, ``d``; ``d`` packed as the arm's).
"""

from __future__ import annotations

import casadi as ca

from . import contact
from .exports import (
    ARG_NAMES,
    analysis_functions_mx,
    exported_functions,
    saddle_point_accelerations,
)
from .interface import SymbolicDynamics
from .layout import input_layout, output_layout, parameter_layout, state_layout
from .outputs import check_expressions
from .symbolic import SymbolicModel
from .topology import Topology, constraint_matrix

MX, SX = ca.MX, ca.SX

#: the arm's expressions the graph evaluates with the contact wrenches fed in
ARM_VALUES = (
    "kinematic_rates",
    "y",
    "kinetic_energy",
    "potential_energy",
    "linear_momentum",
    "angular_momentum",
    "com",
    "joint_forces",
    "rope_wrenches",
)


class ContactGraph(SymbolicDynamics):
    """Symbols, expressions and CasADi functions of one topology with obstacles, unrolled."""

    def __init__(self, top: Topology) -> None:
        if not top.obstacles:
            raise ValueError("ContactGraph: the topology has no obstacles; use SymbolicModel")
        self.top = top
        self.arm = arm = SymbolicModel(top)
        self.x_layout, self.u_layout = state_layout(top), input_layout(top)
        self.p_layout, self.y_layout = parameter_layout(top), output_layout(top)
        self.x, self.u = MX.sym("x", arm.x.numel()), MX.sym("u", arm.u.numel())
        self.p, self.d = MX.sym("p", arm.p.numel()), MX.sym("d", arm.d.numel())
        self.derived = ca.Function("ropearm_derived", [arm.p], [arm.d_expr], ["p"], ["d"])
        self._columns = self._capsule_columns()
        self.contacts = contact.capsule_pairs(top.obstacles, self._columns)
        self.exact_w = exact_w = self._node_wrenches(
            self.contacts["capsule_wrench"], self.contacts["platform_wrench"]
        )
        self.ode_w = self._ode_wrenches()
        values = self._arm_function(ARM_VALUES)(*self._arm_args(exact_w))
        v = dict(zip(ARM_VALUES, values, strict=True))
        blocks = contact.contact_outputs(top.obstacles, self.contacts)
        check_expressions(
            [*(n for n, _ in output_layout(top.without_obstacles()).blocks), *blocks],
            "ContactGraph",
            top,
        )
        self.y = ca.vertcat(v["y"], *[ca.vec(blocks[n]) for n in self._contact_block_names()])
        self.kinematic_rates = v["kinematic_rates"]
        self.kinetic_energy = v["kinetic_energy"]
        self.potential_energy = v["potential_energy"] + blocks["contact_energy"]
        for name in ("linear_momentum", "angular_momentum", "com", "joint_forces",
                     "rope_wrenches"):  # fmt: skip
            setattr(self, name, v[name])
        self.xdot = self._xdot(exact_w)
        self.qdd = self.xdot[top.nq :]

    # ------------------------------------------------------------------ contacts
    def _contact_block_names(self) -> list[str]:
        arm = {n for n, _ in output_layout(self.top.without_obstacles()).blocks}
        return [n for n, _ in self.y_layout.blocks if n not in arm]

    def _capsule_columns(self) -> contact.CapsuleColumns:
        """The kernels' inputs from the arm's kinematics (SX, one call)."""
        bodies, ends, columns, pl = self.arm.contact_kinematics()(self.x, self.p, self.d)
        return contact.CapsuleColumns.of_kinematics(bodies, ends, columns, pl)

    def _ode_wrenches(self) -> MX:
        """The contact wrenches of the exported right-hand side: one branch in the C on every
        pair's margin (:meth:`SymbolicModel.contact_margins`, inline from the poses): when
        every pair clears, the usual case, they are zero at once; else the kinematics and
        :func:`~.contact.capsule_wrenches` (a branch per obstacle, then per pair) run."""
        arm = self.arm
        x, p, d = (MX.sym(n, s.sparsity()) for n, s in zip("xpd", (arm.x, arm.p, arm.d),
                                                           strict=True))  # fmt: skip
        margins = MX.sym("margins", self.top.n_obstacles, self.top.n_capsules)
        bodies, ends, columns, pl = arm.contact_kinematics()(x, p, d)
        cols = contact.CapsuleColumns.of_kinematics(bodies, ends, columns, pl)
        w = self._node_wrenches(*contact.capsule_wrenches(self.top.obstacles, cols, margins))
        near = ca.Function("ropearm_contact_near", [x, p, d, margins], [w])
        far = ca.Function("ropearm_contact_far", [x, p, d, margins], [MX.zeros(w.shape)])
        branch = ca.Function.if_else("ropearm_contact", far, near)
        m = arm.contact_margins()(self.x, self.p, self.d)
        return branch(ca.mmin(m) > 0, self.x, self.p, self.d, m)

    def _node_wrenches(self, on_capsules: MX, on_platform: MX) -> MX:
        """The capsules' wrenches and the platform's reaction as the arm's ``contact_w`` (6
        per body: the platform, then every link; the tip's capsule is on the last link)."""
        n = self.top.n_links
        last = on_capsules[:, n - 1] + on_capsules[:, n]
        return ca.vertcat(on_platform, ca.vec(on_capsules[:, : n - 1]), last)

    # ------------------------------------------------------------------ the arm
    def _arm_function(self, names, extra: list[SX] = ()) -> ca.Function:
        """The arm's expressions ``names`` as a function of (x, u, p, d, contact_w, *extra)."""
        arm = self.arm
        exprs = [getattr(arm, n) for n in names]
        return ca.Function("ropearm_arm", [*self._arm_inputs(), *extra], exprs)

    def _arm_inputs(self) -> list[SX]:
        """The arm's symbols: (x, u, p, d, contact wrenches)."""
        arm = self.arm
        return [arm.x, arm.u, arm.p, arm.d, arm.contact_w]

    def _arm_args(self, w: MX) -> list[MX]:
        """The values of :meth:`_arm_inputs` with the contact wrenches ``w``."""
        return [self.x, self.u, self.p, self.d, w]

    def _xdot(self, w: MX) -> MX:
        """dx/dt with the contact wrenches ``w`` (the node layout of ``contact_w``)."""
        arm, top = self.arm, self.top
        if top.formulation != "expansion":
            core = ca.Function("ropearm_ode_core", self._arm_inputs(), [arm.xdot])
            return core(*self._arm_args(w))
        parts = ca.Function(
            "ropearm_expansion_parts",
            self._arm_inputs(),
            [arm.mass_matrix_expr, arm.bias_expr, arm.kinematic_rates, arm.stab_rhs],
        )
        mass, bias, kin, gamma = parts(*self._arm_args(w))
        acc = saddle_point_accelerations(mass, bias, constraint_matrix(top), gamma)
        return ca.vertcat(kin, acc)

    # ------------------------------------------------------------------ protocol
    def mass_matrix(self) -> MX:
        arm = self.arm
        f = ca.Function("ropearm_mass_matrix", [arm.x, arm.p, arm.d], [arm.mass_matrix()])
        return f(self.x, self.p, self.d)

    def full_residual(self, acc: MX) -> MX:
        """``M(q) a - b(x, u)`` in full coordinates, contact included (as
        :meth:`SymbolicModel.full_residual`)."""
        return self._residual(acc, full=True)

    def inverse_dynamics_residual(self, acc: MX) -> MX:
        """``M(q) a - b(x, u)`` in the formulation's coordinates, contact included."""
        return self._residual(acc, full=False)

    def _residual(self, acc: MX, full: bool) -> MX:
        arm = self.arm
        n = self.top.nv if not full else 6 + self.top.n_joints
        a = SX.sym("acc", n)
        expr = arm.full_residual(a) if full else arm.inverse_dynamics_residual(a)
        f = ca.Function("ropearm_residual", [*self._arm_inputs(), a], [expr])
        return f(*self._arm_args(self.exact_w), acc)

    def with_derived(self, expr: MX) -> MX:
        """``expr`` with the derived parameters computed from p: a function of (x, u, p)."""
        return ca.substitute(expr, self.d, self.derived(self.p))

    def functions(self) -> dict[str, ca.Function]:
        """The exported functions: the right-hand side behind the broad phase, its
        Jacobian-vector product through the branches, the exact outputs."""
        ode = ca.Function("ropearm_ode", [self.x, self.u, self.p, self.d],
                          [self._xdot(self.ode_w)], ARG_NAMES, ["xdot"])  # fmt: skip
        return exported_functions(self, self.derived, ode, jvp_of_ode=True)

    def analysis_functions(self) -> dict[str, ca.Function]:
        """Functions of (x, u, p) (the derived parameters computed inside), exact contact
        (:func:`~.exports.analysis_functions_mx`)."""
        return analysis_functions_mx(self)


__all__ = ["ContactGraph"]
