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

:meth:`SymbolicModel._build` runs the steps in order: full joint coordinates and the chain
state from the state vector, kinematic rates, external wrenches, rope wrenches,
connecting-rope torques, the formulation (``aba``, ``reduced`` or ``expansion``), the
diagnostics (:mod:`.diagnostics`: energies, momenta, centre of mass) and the output vector.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from . import contact
from . import diagnostics as diag
from . import spatial as sp
from .algorithms import aba, crba, crba_mapped, inverse_dynamics, rnea_bias
from .chain import Chain, ChainState, link_node
from .derived import DerivedParameters
from .exports import ARG_NAMES, exported_functions, saddle_point_accelerations
from .interface import SymbolicDynamics
from .layout import input_layout, output_layout, parameter_layout, state_layout
from .outputs import check_expressions
from .rope_network import RopeForces, rope_forces
from .ropes import connecting_springs, connecting_stiffness
from .topology import Topology, constraint_matrix, group_matrix

SX = ca.SX


@dataclass
class BodyWrenches:
    """Applied (non-inertial) wrench on every chain node: moment about the node origin (N*m)
    and force (N), node coordinates."""

    n: list
    f: list

    @classmethod
    def zeros(cls, n_nodes: int) -> BodyWrenches:
        return cls(
            [SX.zeros(3, 1) for _ in range(n_nodes)], [SX.zeros(3, 1) for _ in range(n_nodes)]
        )

    def add(self, n: list, f: list) -> None:
        """Add a wrench to every node."""
        for i in range(len(self.n)):
            self.n[i] += n[i]
            self.f[i] += f[i]


def world_wrench_in_body(rot, force, torque, point=None) -> tuple:
    """A wrench given in the world frame (``force`` N, ``torque`` N*m, acting at ``point``
    of the body, m, body frame; None: the body origin) as the body-frame moment about the
    body origin and force; ``rot`` is the body's orientation (body to world)."""
    n, f = sp.force_to_child(torque, force, rot)
    return (n if point is None else n + ca.cross(point, f)), f


def external_wrenches(chain: Chain, cs: ChainState, inputs: dict) -> BodyWrenches:
    """The input wrenches (world frame: platform wrench at the platform origin, tip wrench at
    the tip frame origin) as node wrenches of the platform and the last link."""
    w = BodyWrenches.zeros(chain.n_nodes)
    last = chain.last
    n0, f0 = world_wrench_in_body(cs.rw[0], inputs["platform_force"], inputs["platform_torque"])
    n1, f1 = world_wrench_in_body(
        cs.rw[last], inputs["tip_force"], inputs["tip_torque"], chain.tip_origin
    )
    w.n[0] += n0
    w.f[0] += f0
    w.n[last] += n1
    w.f[last] += f1
    return w


def quaternion_rate(quat: SX, omega: SX) -> SX:
    """dq/dt of the platform quaternion (w, x, y, z) for the body-frame angular velocity."""
    qw, qx, qy, qz = quat[0], quat[1], quat[2], quat[3]
    return 0.5 * ca.vertcat(
        -qx * omega[0] - qy * omega[1] - qz * omega[2],
        qw * omega[0] + qy * omega[2] - qz * omega[1],
        qw * omega[1] + qz * omega[0] - qx * omega[2],
        qw * omega[2] + qx * omega[1] - qy * omega[0],
    )


def reduced_accelerations(top: Topology, chain: Chain, cs: ChainState, bias: SX) -> SX:
    """Group-coordinate accelerations of ``T^T M T a_r = T^T b`` (T = :func:`group_matrix`):
    the mass matrix in group coordinates directly (:func:`crba_mapped`, one force walk per
    group coordinate), by an unrolled Cholesky factorisation."""
    t = group_matrix(top)
    m_r = crba_mapped(chain, cs, t)
    cols = [np.nonzero(t[:, c])[0] for c in range(t.shape[1])]
    rhs = [sum((t[i, a] * bias[i] for i in cols[a]), SX(0.0)) for a in range(len(cols))]
    return ca.vertcat(*sp.cholesky_solve(m_r, rhs))


class SymbolicModel(SymbolicDynamics):
    """Symbols, expressions and CasADi functions of one topology (and variant), unrolled
    (the :class:`~ropearm.dynamics.interface.SymbolicDynamics` of an unrolled topology)."""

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
        par["obstacles"] = [
            {
                "position": par["obstacles.position"][3 * o : 3 * o + 3],
                "rotation": ca.reshape(par["obstacles.rotation"][9 * o : 9 * o + 9], 3, 3).T,
                "size": par["obstacles.size"][3 * o : 3 * o + 3],
                **{law: par[f"obstacles.{law}"][o] for law in contact.LAW},
            }
            for o in range(top.n_obstacles)
        ]
        return par

    # ------------------------------------------------------------------ build
    def _build(self) -> None:
        """The expression graph, step by step."""
        par = self._params()
        self.chain = Chain(self.top, par, self.derive)
        X = self.x_layout.unpack(self.x)
        U = self.u_layout.unpack(self.u)
        self.angles, self.rates = self._full_coordinates(X)
        self.chain_state = self._chain_state(X)
        self.kinematic_rates = self._kinematic_rates(X)
        wrenches = external_wrenches(self.chain, self.chain_state, U)
        self.ropes = self._rope_wrenches(par, U)
        wrenches.add(self.ropes.wrench_n, self.ropes.wrench_f)
        self._contact_inputs(par, wrenches)
        tau, spring_energy = self._connecting_torques(par)
        self.applied = (wrenches, tau)
        self._formulation(par, wrenches, tau)
        self._diagnostics(spring_energy)
        self.joint_forces = ca.vertcat(*tau)
        self.rope_wrenches = ca.vertcat(
            *[
                ca.vertcat(self.ropes.wrench_f[i], self.ropes.wrench_n[i])
                for i in diag.body_nodes(self.chain)
            ]
        )
        self.y = self._outputs(spring_energy)

    # ------------------------------------------------------------------ state
    def _full_coordinates(self, X: dict) -> tuple[list, list]:
        """Angles (rad) and rates (rad/s) of every joint, expanded from the group ones if the
        formulation is reduced."""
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

    def _chain_state(self, X: dict) -> ChainState:
        """Poses and velocities of every node at the state (blocks ``X``)."""
        return self.chain.state(
            X["position"],
            X["quaternion"],
            self.angles,
            X["linear_velocity"],
            X["angular_velocity"],
            self.rates,
        )

    def _kinematic_rates(self, X: dict) -> SX:
        """dq/dt: the platform origin velocity (world), the quaternion rate and the joint (or
        group) rates."""
        rates = X["group_rates" if self.top.formulation == "reduced" else "joint_rates"]
        return ca.vertcat(
            ca.mtimes(self.chain_state.rw[0], X["linear_velocity"]),
            quaternion_rate(X["quaternion"], X["angular_velocity"]),
            rates,
        )

    # ------------------------------------------------------------------ forces
    def _rope_wrenches(self, par: dict, U: dict) -> RopeForces:
        """Driving-rope tensions and node wrenches: elastic ropes with the reel-in length as
        input, or (``rigid`` variant) the motor tension as input."""
        mode = "tension" if self.top.variant == "rigid" else "elastic"
        return rope_forces(
            self.chain,
            self.chain_state,
            par,
            self.derive,
            U["drive"],
            U["drive_rate"],
            mode,
            rates=self.rates,
        )

    def _capsules(self, par: dict) -> list[tuple[int, SX, SX, SX]]:
        """Every arm contact capsule: (node, axis start, axis end in node coordinates, radius)
        of every link, then the tip's (on the last link)."""
        chain, n = self.chain, self.top.n_links
        out = [
            (link_node(k + 1), SX.zeros(3, 1), ca.vertcat(0, 0, par["links.length"][k]),
             par["arm.radius"][k])
            for k in range(n)
        ]  # fmt: skip
        tip_start = chain.tip_origin - ca.vertcat(0, 0, par["arm.tip_length"])
        return [*out, (chain.last, tip_start, chain.tip_origin, par["arm.radius"][n])]

    def _contact_inputs(self, par: dict, wrenches: BodyWrenches) -> None:
        """With obstacles: the contact wrench of the platform and of every link as a symbol
        (``contact_w``, 6 per body in body order: moment about the body origin, force; body
        coordinates; the massless crosses get none, so the recursion keeps their structural
        zeros) added to the applied wrenches. The contacts themselves are kernel calls of the
        graph around this one (:class:`~ropearm.dynamics.contact_graph.ContactGraph`),
        which feeds them in."""
        self.contact_w = None
        self.capsules = self._capsules(par) if self.top.obstacles else []
        if not self.top.obstacles:
            return
        bodies = diag.body_nodes(self.chain)
        self.contact_w = SX.sym("contact_wrench", 6 * len(bodies))
        for k, node in enumerate(bodies):
            wrenches.n[node] += self.contact_w[6 * k : 6 * k + 3]
            wrenches.f[node] += self.contact_w[6 * k + 3 : 6 * k + 6]

    def _connecting_torques(self, par: dict) -> tuple[list, SX]:
        """Joint torques (N*m) and elastic energy (J) of the connecting ropes: torsion springs
        in the elastic variant; constraint forces only (no torque, no energy) otherwise."""
        top = self.top
        if top.variant != "elastic":
            return [SX(0.0)] * top.n_joints, SX(0.0)
        kc = [
            self.derive(
                connecting_stiffness(
                    par["groups.area"][g],
                    par["groups.youngs_modulus"][g],
                    par["groups.joint_radius"][g],
                    par["groups.spring_length"][g],
                )
            )
            for g in range(top.n_groups)
        ]
        return connecting_springs(
            top.coupled_pairs(), self.angles, self.rates, kc, par["groups.damping"]
        )

    # ------------------------------------------------------------------ formulations
    def _formulation(self, par: dict, wrenches: BodyWrenches, tau: list) -> None:
        """The accelerations: sets ``qdd`` and ``xdot`` (aba, reduced) or the parts of the
        expansion's saddle-point system ``mass_matrix_expr``, ``bias_expr``, ``stab_rhs``."""
        self.qdd = self.xdot = None
        self.mass_matrix_expr = self.bias_expr = self.stab_rhs = None
        chain, cs = self.chain, self.chain_state
        if self.top.formulation == "aba":
            self.qdd = aba(chain, cs, wrenches.n, wrenches.f, tau)
        elif self.top.formulation == "reduced":
            bias = rnea_bias(chain, cs, wrenches.n, wrenches.f, tau)
            self.qdd = reduced_accelerations(self.top, chain, cs, bias)
        else:  # expansion: the solve happens in an MX function (see functions())
            self._expansion_parts(par, wrenches, tau)
            return
        self.xdot = ca.vertcat(self.kinematic_rates, self.qdd)

    def _expansion_parts(self, par: dict, wrenches: BodyWrenches, tau: list) -> None:
        """M, b and the Baumgarte-stabilised constraint acceleration ``G a = -alpha G v -
        beta G q`` of the expansion formulation."""
        chain, cs = self.chain, self.chain_state
        self.mass_matrix_expr = ca.vertcat(*[ca.horzcat(*row) for row in crba(chain, cs)])
        self.bias_expr = rnea_bias(chain, cs, wrenches.n, wrenches.f, tau)
        g = constraint_matrix(self.top)
        gq = ca.mtimes(g[:, 6:], ca.vertcat(*self.angles))
        gv = ca.mtimes(g, self.x[self.top.nq :])
        self.stab_rhs = -par["stabilization.alpha"] * gv - par["stabilization.beta"] * gq

    def inverse_dynamics_residual(self, acc: SX) -> SX:
        """``M(q) a - b(x, u)`` in the formulation's velocity coordinates for the accelerations
        ``acc`` (platform linear m/s^2 and angular rad/s^2 in the platform frame, then the
        joint or group accelerations rad/s^2), by recursive Newton-Euler: O(N), no mass
        matrix. Zero exactly when ``acc`` is the formulation's acceleration (``qdd``);
        the expansion formulation's constraint forces are not in it."""
        wrenches, tau = self.applied
        if self.top.formulation == "reduced":
            t = ca.DM(group_matrix(self.top))
            full = inverse_dynamics(
                self.chain, self.chain_state, wrenches.n, wrenches.f, tau, ca.mtimes(t, acc)
            )
            return ca.mtimes(t.T, full)
        return inverse_dynamics(self.chain, self.chain_state, wrenches.n, wrenches.f, tau, acc)

    def mass_matrix(self) -> SX:
        """M(q) in full coordinates (platform twist, joint rates) by the composite-rigid-body
        algorithm: O(N^2) entries, exact."""
        return ca.vertcat(*[ca.horzcat(*row) for row in crba(self.chain, self.chain_state)])

    def full_residual(self, acc: SX) -> SX:
        """``M(q) a - b(x, u)`` in full coordinates for full-coordinate accelerations ``acc``
        (platform linear m/s^2 and angular rad/s^2, platform frame; joints rad/s^2), by
        recursive Newton-Euler with every applied force (constraint forces excluded)."""
        wrenches, tau = self.applied
        return inverse_dynamics(self.chain, self.chain_state, wrenches.n, wrenches.f, tau, acc)

    # ------------------------------------------------------------------ diagnostics
    def _diagnostics(self, spring_energy: SX) -> None:
        """Energies (J), momenta (world; angular about the centre of mass) and the centre of
        mass (m, world)."""
        chain, cs = self.chain, self.chain_state
        momenta = diag.body_momenta(chain, cs)
        self.kinetic_energy = diag.kinetic_energy(cs, momenta)
        self.potential_energy = spring_energy + self.ropes.energy
        self.linear_momentum, angular_origin = diag.momentum(cs, momenta)
        self.com = diag.centre_of_mass(chain, cs)
        self.angular_momentum = diag.angular_momentum_about(
            self.com, self.linear_momentum, angular_origin
        )

    def _outputs(self, spring_energy: SX) -> SX:
        """The output vector y: every block declared in
        :data:`~ropearm.dynamics.outputs.OUTPUTS`, in the order of :func:`output_layout`."""
        chain, cs, top = self.chain, self.chain_state, self.top
        last, nodes = chain.last, diag.body_nodes(chain)
        blocks = {
            "body_position": [cs.pw[i] for i in nodes],
            "body_rotation": [ca.reshape(cs.rw[i].T, 9, 1) for i in nodes],
            "tip_position": [cs.pw[last] + ca.mtimes(cs.rw[last], chain.tip_origin)],
            "tip_rotation": [ca.reshape(cs.rw[last].T, 9, 1)],
            "tension": self.ropes.tensions,
            "rope_length": self.ropes.lengths,
            "group_bending": diag.group_bending(top, self.angles),
            "constraint_violation": [diag.constraint_violation(top, self.angles, self.rates)],
            "kinetic_energy": [self.kinetic_energy],
            "spring_energy": [spring_energy],
            "rope_energy": [self.ropes.energy],
            "linear_momentum": [self.linear_momentum],
            "angular_momentum": [self.angular_momentum],
            "com": [self.com],
        }
        # the arm's outputs; with obstacles the contact blocks follow them (ContactGraph)
        check_expressions(blocks, "SymbolicModel", top.without_obstacles())
        parts = []
        for name, shape in output_layout(top.without_obstacles()).blocks:
            block = ca.vertcat(*blocks[name]) if blocks[name] else SX(0, 1)
            if block.numel() != int(np.prod(shape)):
                raise AssertionError(f"output {name}: {block.numel()} values for shape {shape}")
            parts.append(block)
        return ca.vertcat(*parts)

    # ------------------------------------------------------------------ functions
    def _capsule_points(self, cs: ChainState) -> tuple[list[SX], list[tuple[int, int, SX]]]:
        """The capsules' axis ends in the world once each: the joint centres (link k's axis
        runs from its own origin to link k + 1's), the last link's end and the tip capsule's
        two ends; and every capsule as (start index, end index, radius)."""
        n, last = self.top.n_links, self.chain.last
        points = [cs.pw[link_node(k + 1)] for k in range(n)]
        points.append(cs.pw[last] + ca.mtimes(cs.rw[last], self.capsules[n - 1][2]))
        _node, tip_a, tip_b, tip_r = self.capsules[n]
        points += [cs.pw[last] + ca.mtimes(cs.rw[last], e) for e in (tip_a, tip_b)]
        pairs = [(k, k + 1, self.capsules[k][3]) for k in range(n)]
        return points, [*pairs, (n + 1, n + 2, tip_r)]

    def contact_kinematics(self) -> ca.Function:
        """``(x, p, d) ->`` the inputs of the contact kernels: every capsule's body motion
        (18 x capsules: rotation column major, origin, twist), axis ends and radius (7 x
        capsules), every obstacle's :data:`~.contact.OBSTACLE_COLUMN` and the platform's
        motion (18)."""
        cs, par = self.chain_state, self._params()

        def motion(i: int) -> SX:
            return ca.vertcat(ca.reshape(cs.rw[i], 9, 1), cs.pw[i], cs.w[i], cs.v[i])

        bodies = ca.horzcat(*[motion(node) for node, _a, _b, _r in self.capsules])
        ends = ca.horzcat(*[ca.vertcat(a, b, r) for _node, a, b, r in self.capsules])
        columns = contact.obstacle_columns(par, self.top.n_obstacles)
        return ca.Function(
            "ropearm_contact_kinematics", [self.x, self.p, self.d],
            [bodies, ends, columns, motion(0)],
        )  # fmt: skip

    def contact_margins(self) -> ca.Function:
        """``(x, p, d) ->`` every pair's :func:`~.contact.capsule_margins_at` (obstacles x
        capsules, positive where the pair cannot touch), inline from the poses alone."""
        cs, par = self.chain_state, self._params()
        platform = contact.BodyMotion(cs.rw[0], cs.pw[0], cs.w[0], cs.v[0])
        points, pairs = self._capsule_points(cs)
        margins = SX.zeros(self.top.n_obstacles, len(self.capsules))
        for o, ((shape, frame), ob) in enumerate(zip(self.top.obstacles, par["obstacles"],
                                                     strict=True)):  # fmt: skip
            c, rot = contact.obstacle_in_world(frame, ob["position"], ob["rotation"], platform)
            for k, m in enumerate(contact.capsule_margins_at(shape, points, pairs, c, rot,
                                                             ob["size"])):  # fmt: skip
                margins[o, k] = m
        return ca.Function("ropearm_contact_margins", [self.x, self.p, self.d], [margins])

    def _expansion_ode(self) -> ca.Function:
        """xdot of the expansion formulation: M a = b + G^T lambda, G a = stabilisation."""
        args = [self.x, self.u, self.p, self.d]
        parts = ca.Function(
            "ropearm_expansion_parts",
            args,
            [self.mass_matrix_expr, self.bias_expr, self.kinematic_rates, self.stab_rhs],
        )
        mx = [ca.MX.sym(n, s.shape) for n, s in zip("xupd", args, strict=True)]
        mass, bias, kin, gamma = parts(*mx)
        acc = saddle_point_accelerations(mass, bias, constraint_matrix(self.top), gamma)
        return ca.Function("ropearm_ode", mx, [ca.vertcat(kin, acc)], ARG_NAMES, ["xdot"])

    def functions(self) -> dict[str, ca.Function]:
        """The CasADi functions that the generated C library exports
        (:func:`~ropearm.dynamics.exports.exported_functions`)."""
        self._refuse_contact_inputs("functions")
        if self.top.formulation == "expansion":
            ode = self._expansion_ode()
        else:
            ode = ca.Function(
                "ropearm_ode", [self.x, self.u, self.p, self.d], [self.xdot], ARG_NAMES, ["xdot"]
            )
        derived = ca.Function("ropearm_derived", [self.p], [self.d_expr], ["p"], ["d"])
        return exported_functions(self, derived, ode)

    def _refuse_contact_inputs(self, what: str) -> None:
        if self.contact_w is not None:
            raise TypeError(
                f"{what}: with obstacles the unrolled arm takes its contact wrenches as inputs; "
                "the complete graph is ContactGraph (ropearm.dynamics.graphs.expression_graph)"
            )

    def with_derived(self, expr: SX) -> SX:
        """``expr`` with the derived parameters substituted, a function of (x, u, p) only."""
        return ca.substitute(expr, self.d, self.d_expr)

    def analysis_functions(self) -> dict[str, ca.Function]:
        """Functions of (x, u, p) for analysis and tests (evaluated by CasADi); the
        expansion formulation's ``xdot`` and ``qdd`` are MX functions around its ODE."""
        self._refuse_contact_inputs("analysis_functions")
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
        out = {k: ca.Function(f"ropearm_{k}", args, [e], names, [k]) for k, e in exprs.items()}
        if self.xdot is None:
            out.update(self._expansion_analysis())
        return out

    def _expansion_analysis(self) -> dict[str, ca.Function]:
        """``ropearm_xdot`` and ``ropearm_qdd`` of (x, u, p) for the expansion formulation:
        its ODE (MX) with the derived parameters computed from p."""
        derived = ca.Function("ropearm_derived", [self.p], [self.d_expr])
        x, u, p = (ca.MX.sym(n, s.shape) for n, s in zip("xup", (self.x, self.u, self.p),
                                                         strict=True))  # fmt: skip
        xdot = self._expansion_ode()(x, u, p, derived(p))
        values = {"xdot": xdot, "qdd": xdot[self.top.nq :]}
        return {
            k: ca.Function(f"ropearm_{k}", [x, u, p], [v], ["x", "u", "p"], [k])
            for k, v in values.items()
        }
