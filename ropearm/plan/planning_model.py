"""The planning model: the rigid arm in group coordinates with the motor tensions as
controls, in inverse-dynamics form.

Why this model (docs/planning.md, "Formulation"):

* the tension limits are bounds on the controls;
* with both rope kinds rigid the 23 Hz to 1.2 kHz rope modes are out of the problem, so
  collocation on a grid of tenths of a second is accurate for the slow motion it plans;
* the rigid arm is open-loop unstable under constant tensions (24.5 1/s on the paper arm,
  Numerical Example 2), which is no obstacle here: the transcription prescribes the motion
  (the group angles are polynomials) and asks the dynamics only for the tensions that
  produce it, by recursive Newton-Euler (O(N), no mass matrix);
* the elastic replay reproduces the motion: the reel-in of every rope is the one that makes
  the elastic rope carry the planned tension at the planned configuration
  (:attr:`PlanningFunctions.reel_in`).

The functions take the reduced state ``x`` (platform position m, quaternion, group angles
rad, platform velocity m/s and angular velocity rad/s in the platform frame, group rates
rad/s), the motor tensions ``T`` (N) and the accelerations ``acc`` (platform linear m/s^2
and angular rad/s^2 in the platform frame, group rad/s^2), with the model's numbers
embedded and no external wrench.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..compiled import Model, symbolic_model
from ..model.description import ElasticityLaw

PLANNING_VARIANT = ("rigid", "reduced")


@dataclass(frozen=True)
class PlanningFunctions:
    """CasADi functions (SX, parameters embedded) of one planning model.

    * ``residual(x, T, acc)``: ``M a - b`` (platform force N and moment N*m, group torques
      N*m), zero when ``acc`` is the motion the tensions T produce;
    * ``momentum_residual(x, acc)``: its platform rows, the rate of the system's momentum,
      which the ropes (internal forces) do not change: zero when ``acc`` conserves momentum;
    * ``kinematics(x)``: dq/dt (platform velocity in the world, quaternion rate, group
      rates);
    * ``division_tension(x, T)``: the tensions (N) of every division (capstan friction
      distributes T along the rope; without friction all equal T);
    * ``reel_in(x, T)``: the reel-in (m) of every elastic rope that carries T at the
      configuration of x; ``motor(x, T, qdd, Tdot, jerk)``: its rate (m/s) and second rate
      (m/s^2) for the group accelerations qdd (rad/s^2), tension rates Tdot (N/s) and group
      jerks (rad/s^3) (the tension rate constant);
    * ``tip(angles)``: the tip position (m) in the platform frame; ``attitude(x)``: the
      platform rotation vector (rad, twice the quaternion's vector part: exact to third
      order); ``kinetic(x)``: kinetic energy (J).
    """

    model: Model
    residual: ca.Function
    momentum_residual: ca.Function
    kinematics: ca.Function
    division_tension: ca.Function
    reel_in: ca.Function
    motor: ca.Function
    tip: ca.Function
    attitude: ca.Function
    kinetic: ca.Function
    pretension_n: np.ndarray

    @property
    def nx(self) -> int:
        return self.model.nx

    @property
    def n_ropes(self) -> int:
        return self.model.topology.n_ropes

    @property
    def n_groups(self) -> int:
        return self.model.topology.n_groups

    @property
    def angle_slice(self) -> slice:
        return self.model.x_layout.slice("group_angles")

    @property
    def rate_slice(self) -> slice:
        return self.model.x_layout.slice("group_rates")

    @property
    def velocity_slice(self) -> slice:
        return slice(self.model.topology.nq, self.nx)


def planning_model(model: Model) -> Model:
    """``model``'s description as the planning model (both rope kinds rigid, group
    coordinates)."""
    return model.with_variant(*PLANNING_VARIANT)


def straight_state(nx: int) -> np.ndarray:
    """The straight arm at rest, platform frame = world frame."""
    x = np.zeros(nx)
    x[3] = 1.0
    return x


def _input(model: Model, drive: ca.SX) -> ca.SX:
    """The input vector with ``drive`` on the drive channel and nothing else."""
    parts = [
        drive if name == "drive" else ca.SX.zeros(int(np.prod(shape)), 1)
        for name, shape in model.u_layout.blocks
    ]
    return ca.vertcat(*parts)


def _reel_in_expr(model: Model, length: ca.SX, tension: ca.SX, straight: np.ndarray) -> ca.SX:
    """The reel-in (m) at which every elastic rope of path length ``length`` (m) carries the
    motor tension ``tension`` (N): the elasticity law solved for l_drive, with the
    frictionless stretch (the capstan's unequal division tensions are not in it);
    ``straight``: the path lengths (m) of the straight arm, where the reel-in is zero."""
    ropes = model.description.driving_ropes
    out = []
    for r, rope in enumerate(ropes):
        ea = rope.youngs_modulus_pa * rope.area_m2
        strain0 = rope.pretension_n / ea
        if rope.law is ElasticityLaw.HOOKE:
            l0 = straight[r] / (1.0 + strain0)
            stretch = tension[r] * l0 / ea
        else:
            l0 = straight[r] * (1.0 - strain0)
            stretch = tension[r] * length[r] / ea
        out.append(l0 - length[r] + stretch)
    return ca.vertcat(*out)


def planning_functions(model: Model) -> PlanningFunctions:
    """The planning functions of ``model``'s description (a model of any variant)."""
    pm = planning_model(model)
    top = pm.topology
    # the planner moves the arm alone: obstacles are not in its transcription (yet), so it
    # takes the arm's graph and the arm's leading part of the parameter vector
    arm = top.without_obstacles()
    sm = symbolic_model(arm)
    p = ca.DM(pm.p[: sm.p_layout.size])
    x = ca.SX.sym("x", pm.nx)
    tension = ca.SX.sym("T", top.n_ropes)
    acc = ca.SX.sym("acc", 6 + 2 * top.n_groups)
    u = _input(pm, tension)

    def embed(expr: ca.SX) -> ca.SX:
        """``expr`` of (sm.x, sm.u, sm.p) as an expression of (x, T)."""
        return ca.Function("e", [sm.x, sm.u, sm.p], [sm.with_derived(expr)])(x, u, p)

    y = pm.y_layout
    out = embed(sm.y)
    lay = pm.x_layout
    ang, rate = lay.slice("group_angles"), lay.slice("group_rates")
    rot0 = ca.reshape(out[y.slice("body_rotation")][:9], 3, 3).T  # platform to world
    tip_rel = ca.mtimes(rot0.T, out[y.slice("tip_position")] - out[y.slice("body_position")][:3])
    angles = ca.SX.sym("angles", 2 * top.n_groups)
    x_rest = ca.vertcat(ca.DM(straight_state(pm.nx)[: ang.start]), angles)
    x_rest = ca.vertcat(x_rest, ca.DM.zeros(pm.nx - x_rest.numel()))
    length = out[y.slice("rope_length")]
    straight = ca.Function("l", [x, tension], [length])(straight_state(pm.nx), 0.0)
    reel = _reel_in_expr(pm, length, tension, np.array(straight).ravel())
    qdd = ca.SX.sym("qdd", 2 * top.n_groups)
    tdot = ca.SX.sym("Tdot", top.n_ropes)
    q, qd = x[ang], x[rate]
    speed = ca.jtimes(reel, q, qd) + ca.jtimes(reel, tension, tdot)
    accel = ca.jtimes(speed, q, qd) + ca.jtimes(speed, qd, qdd) + ca.jtimes(speed, tension, tdot)
    sm_acc = ca.SX.sym("a", acc.numel())
    residual_fn = ca.Function(
        "r", [sm.x, sm.u, sm.p, sm_acc], [sm.with_derived(sm.inverse_dynamics_residual(sm_acc))]
    )
    residual = residual_fn(x, u, p, acc)
    quat = x[lay.slice("quaternion")]
    return PlanningFunctions(
        model=pm,
        residual=ca.Function(
            "plan_residual", [x, tension, acc], [residual], ["x", "T", "acc"], ["residual"]
        ),
        momentum_residual=ca.Function(
            "plan_momentum_residual",
            [x, acc],
            [residual_fn(x, _input(pm, ca.SX.zeros(top.n_ropes)), p, acc)[:6]],
            ["x", "acc"],
            ["residual"],
        ),
        kinematics=ca.Function("plan_kinematics", [x], [embed(sm.kinematic_rates)]),
        division_tension=ca.Function(
            "plan_division_tension", [x, tension], [out[y.slice("tension")]]
        ),
        reel_in=ca.Function("plan_reel_in", [x, tension], [reel], ["x", "T"], ["l_drive"]),
        motor=ca.Function(
            "plan_motor",
            [x, tension, qdd, tdot],
            [speed, accel],
            ["x", "T", "qdd", "Tdot"],
            ["speed", "accel"],
        ),
        tip=ca.Function("plan_tip", [angles], [ca.substitute(tip_rel, x, x_rest)]),
        attitude=ca.Function("plan_attitude", [x], [2.0 * quat[1:]]),
        kinetic=ca.Function("plan_kinetic", [x], [out[y.slice("kinetic_energy")]]),
        pretension_n=np.array([r.pretension_n for r in pm.description.driving_ropes]),
    )
