"""The warm start: the naive path (straight in bending space, the path of
``ropearm.commands.bending_schedule``) timed rest to rest, with the platform's reaction.

The group angles follow ``theta(t) = s(t) theta_goal`` with the quintic ``s = 10 r^3 - 15 r^4
+ 6 r^5`` (r = t / T), which starts and ends at rest with zero acceleration. The platform
moves so that the momentum stays zero: its twist is ``-M_pp^-1 M_pq theta_dot`` (the platform
rows of the mass matrix, read off the momentum residual, which is affine in the
accelerations), and its pose is integrated by RK4 on a fine grid. So the warm start meets the
dynamics from the first iteration and IPOPT starts from a feasible point.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from .planning_model import PlanningFunctions, straight_state

FINE_STEPS = 400


def quintic(r: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """s, ds/dr, d2s/dr2 of the rest-to-rest quintic at r in [0, 1] (clipped)."""
    r = np.clip(r, 0.0, 1.0)
    return (
        10 * r**3 - 15 * r**4 + 6 * r**5,
        30 * r**2 - 60 * r**3 + 30 * r**4,
        60 * r - 180 * r**2 + 120 * r**3,
    )


def platform_twist_function(fns: PlanningFunctions) -> ca.Function:
    """``(x) -> platform velocity (linear m/s, angular rad/s, platform frame)`` that keeps
    the momentum zero for the group rates in x (the platform velocities in x are ignored)."""
    x = ca.SX.sym("x", fns.nx)
    acc = ca.SX.sym("acc", 6 + 2 * fns.n_groups)
    jac = ca.jacobian(fns.momentum_residual(x, acc), acc)  # [M_pp, M_pq]: acc-independent
    jac = ca.substitute(jac, acc, ca.DM.zeros(acc.numel()))
    vel = fns.velocity_slice
    x0 = ca.vertcat(x[: vel.start], ca.SX.zeros(6), x[fns.rate_slice])
    jac = ca.substitute(jac, x, x0)
    twist = -ca.solve(jac[:, :6], ca.mtimes(jac[:, 6:], x[fns.rate_slice]))
    return ca.Function("plan_platform_twist", [x], [twist])


def naive_path(
    fns: PlanningFunctions, goal_angles: np.ndarray, duration_s: float, detour=None
) -> tuple[np.ndarray, np.ndarray]:
    """The warm-start trajectory on a fine grid: times (s) and augmented states
    ``(x, qdd, T)`` (the tensions at the pretension)."""
    twist_fn = platform_twist_function(fns)
    kin = fns.kinematics
    times = np.linspace(0.0, duration_s, FINE_STEPS + 1)
    nx, ng2 = fns.nx, 2 * fns.n_groups
    goal = np.asarray(goal_angles, float).ravel()
    vel = fns.velocity_slice

    def state(t: float, pose: np.ndarray) -> np.ndarray:
        s, ds, _ = quintic(np.array(t / duration_s))
        x = straight_state(nx)
        x[:7] = pose
        x[fns.angle_slice] = s * goal
        x[fns.rate_slice] = ds / duration_s * goal
        if detour is not None:
            d0, d1, _ = detour(t)
            x[fns.angle_slice] += d0
            x[fns.rate_slice] += d1
        x[vel.start : vel.start + 6] = np.array(twist_fn(x)).ravel()
        return x

    def pose_rate(t: float, pose: np.ndarray) -> np.ndarray:
        return np.array(kin(state(t, pose))).ravel()[:7]

    poses = [straight_state(nx)[:7]]
    dt = times[1] - times[0]
    for t in times[:-1]:
        p = poses[-1]
        k1 = pose_rate(t, p)
        k2 = pose_rate(t + dt / 2, p + dt / 2 * k1)
        k3 = pose_rate(t + dt / 2, p + dt / 2 * k2)
        k4 = pose_rate(t + dt, p + dt * k3)
        poses.append(p + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4))
    z = np.zeros((times.size, nx + ng2 + fns.n_ropes))
    for i, t in enumerate(times):
        z[i, :nx] = state(t, poses[i])
        z[i, nx : nx + ng2] = quintic(np.array(t / duration_s))[2] / duration_s**2 * goal
        if detour is not None:
            z[i, nx : nx + ng2] += detour(t)[2]
        z[i, nx + ng2 :] = fns.pretension_n
    return times, z


def interpolator(times: np.ndarray, z: np.ndarray):
    """``t -> z(t)`` by linear interpolation of every component."""

    def at(t: np.ndarray) -> np.ndarray:
        t = np.atleast_1d(t)
        return np.stack([np.interp(t, times, z[:, k]) for k in range(z.shape[1])], axis=1)

    return at
