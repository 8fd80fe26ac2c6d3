"""``manoeuvre``: plan a rest-to-rest manoeuvre to a goal and return it as a drive schedule.

Two stages (docs/planning.md):

1. the motion: group angles (C2 in time) and the platform's reaction, with the momentum
   rows of the dynamics only (the ropes are internal forces, so the motion is free of the
   tensions); the tensions follow from the least-change distribution;
2. only if a tension, motor speed or motor acceleration limit is broken on the grid: the
   full problem with the tensions as variables and every limit as a constraint, warm
   started from stage 1.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import casadi as ca
import numpy as np

from ..compiled import Model
from ..sim.signals import InputSchedule
from .goals import TIP_SCALE_M, Goal, coordinate_bounds, least_bending
from .planning_model import PlanningFunctions, planning_functions
from .trajectory import drive_tables, fine_times, interpolate, tensions_at
from .transcription import ATTITUDE_FLOOR_RAD, Limits, Problem, Transcript, Weights, solve
from .warm_start import interpolator, naive_path

#: ``progress(iteration, objective, constraint_violation)`` of IPOPT
IterationFn = Callable[[int, float, float], None]


@dataclass
class Plan:
    """A planned manoeuvre.

    ``schedule``: the reel-in of every motor (table signals, m) for ``ropearm.simulate``;
    ``times`` (s) with the predicted ``group_bending_rad`` (n x n_groups x 2), platform
    ``attitude_rad`` (rotation vector, n x 3), ``tension_n`` (n x n_ropes), ``tip_m``
    (platform frame, n x 3) and ``l_drive_m`` (n x n_ropes); ``naive_bending_rad``: the end
    of the naive schedule (the least-bending goal configuration); ``ipopt``: status,
    iterations, objective terms and the constraint violation by kind.
    """

    goal: Goal
    duration_s: float
    schedule: InputSchedule
    times: np.ndarray
    group_bending_rad: np.ndarray
    attitude_rad: np.ndarray
    tension_n: np.ndarray
    tip_m: np.ndarray
    l_drive_m: np.ndarray
    motor_speed_m_s: np.ndarray
    motor_accel_m_s2: np.ndarray
    naive_bending_rad: np.ndarray
    limits: Limits
    description: Any = None  # the arm's ModelDescription
    ipopt: dict[str, Any] = field(default_factory=dict)

    @property
    def success(self) -> bool:
        return bool(self.ipopt.get("success"))

    @property
    def status(self) -> str:
        return str(self.ipopt.get("status"))

    def limit_violations(self) -> dict[str, float]:
        """How far the plan's own grid breaks each limit (0: met)."""
        lim = self.limits
        t = self.tension_n
        return {
            "tension": float(
                max(
                    np.max(lim.tension_min_n - t, initial=0.0),
                    np.max(t - lim.tension_max_n, initial=0.0),
                )
            ),
            "motor_speed": float(
                max(np.max(np.abs(self.motor_speed_m_s)) - lim.motor_speed_m_s, 0.0)
            ),
            "motor_accel": float(
                max(np.max(np.abs(self.motor_accel_m_s2)) - lim.motor_accel_m_s2, 0.0)
            ),
        }

    def to_dict(self) -> dict[str, Any]:
        """JSON: ``inputs`` (what ``ropearm simulate --inputs`` and the service take as they
        are), ``predicted`` (the trajectory), ``ipopt``."""
        return {
            "kind": "ropearm-plan",
            "goal": self.goal.to_dict(),
            "duration_s": self.duration_s,
            "inputs": self.schedule.to_dict(),
            "predicted": {
                "times_s": self.times.tolist(),
                "group_bending_rad": self.group_bending_rad.tolist(),
                "platform_attitude_rad": self.attitude_rad.tolist(),
                "tension_n": self.tension_n.tolist(),
                "tip_position_m": self.tip_m.tolist(),
                "l_drive_m": self.l_drive_m.tolist(),
            },
            "naive_bending_rad": self.naive_bending_rad.tolist(),
            "limits": self.limits.__dict__,
            "ipopt": self.ipopt,
        }


def _goal_residual(fns: PlanningFunctions, goal: Goal, q_goal: np.ndarray):
    """The end condition: the tip in mm, or the group coordinates in mrad."""
    if goal.tip_position_m is not None:
        target = ca.DM(goal.tip_position_m)
        return lambda q: (fns.tip(q) - target) / TIP_SCALE_M
    target = ca.DM(q_goal)
    return lambda q: (q - target) / 1e-3


def _finite_rates(times: np.ndarray, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """First and second time derivatives of sampled values (second-order differences)."""
    first = np.gradient(values, times, axis=0)
    return first, np.gradient(first, times, axis=0)


def _assemble(
    fns: PlanningFunctions, goal: Goal, duration: float, tr: Transcript, naive, limits, stages
) -> Plan:
    times = fine_times(tr)
    z = interpolate(tr, times)
    tension = tensions_at(fns, tr, z)
    l_drive, schedule = drive_tables(fns, times, z, tension)
    speed, accel = _finite_rates(times, l_drive)
    q = z[:, fns.angle_slice]
    k = np.repeat([len(g) for g in fns.model.topology.group_links()], 2)
    tip = np.array(fns.tip.map(times.size)(q.T)).T
    attitude = np.array(fns.attitude.map(times.size)(z[:, : fns.nx].T)).T
    return Plan(
        goal=goal,
        duration_s=duration,
        schedule=schedule,
        times=times,
        group_bending_rad=(q * k).reshape(times.size, -1, 2),
        attitude_rad=attitude,
        tension_n=tension,
        tip_m=tip,
        l_drive_m=l_drive,
        motor_speed_m_s=speed,
        motor_accel_m_s2=accel,
        naive_bending_rad=(naive * k).reshape(-1, 2),
        limits=limits,
        description=fns.model.description,
        ipopt={
            "status": tr.status,
            "success": tr.success,
            "iterations": tr.iterations,
            "objective": tr.objective,
            "terms": tr.terms,
            "constraint_violation": tr.constraint_violation,
            "violations": tr.violations,
            "solve_s": tr.solve_s,
            "stages": stages,
            "intervals": tr.node_times.size - 1,
        },
    )


def manoeuvre(
    model: Model,
    goal: Goal,
    duration_s: float,
    *,
    intervals: int = 20,
    weights: Weights | None = None,
    limits: Limits | None = None,
    max_iter: int = 500,
    tol: float = 1e-6,
    progress: IterationFn | None = None,
    functions: PlanningFunctions | None = None,
) -> Plan:
    """Plan a rest-to-rest manoeuvre of ``model``'s arm from straight to ``goal`` in
    ``duration_s`` seconds; see the module docstring. Never raises for a problem IPOPT
    cannot solve: the plan carries IPOPT's status (``Plan.success`` False)."""
    fns = functions or planning_functions(model)
    weights = weights or Weights()
    limits = limits or default_limits(fns)
    q_goal = least_bending(fns, goal)
    t_fine, z_fine = naive_path(fns, q_goal, duration_s)
    warm = interpolator(t_fine, z_fine)
    jerk_ref = 60.0 * max(float(np.max(np.abs(q_goal))), 1e-3) / duration_s**3
    naive_turn = np.array(fns.attitude.map(t_fine.size)(z_fine[:, : fns.nx].T)).T
    turn_norm = np.linalg.norm(naive_turn, axis=1)
    bound = coordinate_bounds(fns)
    prob = Problem(
        duration_s=duration_s,
        intervals=intervals,
        warm_z=warm,
        goal_residual=_goal_residual(fns, goal, q_goal),
        limits=limits,
        weights=weights,
        jerk_ref=jerk_ref,
        attitude_ref_rad=max(float(turn_norm[-1]), ATTITUDE_FLOOR_RAD),
        attitude_path_ref_rad=max(float(np.sqrt(np.mean(turn_norm**2))), ATTITUDE_FLOOR_RAD),
        max_iter=max_iter,
        tol=tol,
        with_tensions=False,
        angle_bound=bound,
    )
    t0 = time.perf_counter()
    tr = solve(fns, prob, progress)
    stages = [{"stage": "motion", "status": tr.status, "iterations": tr.iterations}]
    plan = _assemble(fns, goal, duration_s, tr, q_goal, limits, stages)
    if tr.success and max(plan.limit_violations().values()) > 0.0:
        tr = _with_tensions(fns, prob, tr, plan, progress)
        stages.append({"stage": "tensions", "status": tr.status, "iterations": tr.iterations})
        plan = _assemble(fns, goal, duration_s, tr, q_goal, limits, stages)
    plan.ipopt["solve_s"] = time.perf_counter() - t0
    plan.ipopt["iterations"] = sum(s["iterations"] for s in stages)
    return plan


def _with_tensions(fns, prob: Problem, tr: Transcript, plan: Plan, progress) -> Transcript:
    """Stage 2: the full problem, warm started from the motion and its tensions."""
    times = np.concatenate([tr.node_times, tr.col_times])
    order = np.argsort(times, kind="stable")
    z = np.vstack([tr.z_nodes, tr.z_col])
    tension = tensions_at(fns, tr, z)
    warm = interpolator(times[order], np.hstack([z, tension])[order])
    return solve(fns, replace(prob, with_tensions=True, warm_z=warm), progress)


def default_limits(fns: PlanningFunctions) -> Limits:
    """Tensions within [10 %, 300 %] of the largest pretension; motor speed 0.05 m/s and
    acceleration 0.5 m/s^2 (a small space-qualified winch)."""
    t0 = float(np.max(fns.pretension_n))
    return Limits(0.1 * t0, 3.0 * t0, 0.05, 0.5)
