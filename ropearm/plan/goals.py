"""Manoeuvre goals: group bending angles, or a tip position in the platform frame.

A tip goal is checked for reachability (group bending within +-``MAX_BENDING_RAD`` per
group and axis, the limit of ``ropearm.commands``); the naive schedule's end is the
least-bending configuration that reaches it (:func:`least_bending`).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..commands import MAX_BENDING_RAD
from ..model import checks as ck
from ..model.errors import ModelError
from .planning_model import PlanningFunctions

#: a tip goal closer than this to the nearest reachable point counts as reachable (m)
REACH_TOL_M = 1e-4
TIP_SCALE_M = 1e-3  # the goal rows in mm


@dataclass(frozen=True)
class Goal:
    """``tip_position_m`` (3, platform frame) or ``group_bending_rad`` (n_groups x 2: total
    bending of every group about x and y)."""

    tip_position_m: tuple[float, float, float] | None = None
    group_bending_rad: tuple[tuple[float, float], ...] | None = None

    def to_dict(self) -> dict:
        if self.tip_position_m is not None:
            return {"tip_position_m": list(self.tip_position_m)}
        return {"group_bending_rad": [list(b) for b in self.group_bending_rad]}


def parse_goal(d, n_groups: int, path: str = "goal") -> Goal:
    """A goal from JSON, every value checked, errors naming the field."""
    d = ck.mapping(path, d, [], ["tip_position_m", "group_bending_rad"])
    if len(d) != 1:
        raise ModelError(path, "must have exactly one of 'tip_position_m', 'group_bending_rad'")
    if "tip_position_m" in d:
        p = ck.vec3(f"{path}.tip_position_m", d["tip_position_m"])
        for i, v in enumerate(p):
            ck.number(f"{path}.tip_position_m[{i}]", float(v), lo=-100.0, hi=100.0)
        return Goal(tip_position_m=tuple(float(v) for v in p))
    rows = ck.sequence(f"{path}.group_bending_rad", d["group_bending_rad"])
    if len(rows) != n_groups:
        raise ModelError(
            f"{path}.group_bending_rad",
            f"must have one (alpha, beta) pair per group ({n_groups}), got {len(rows)}",
        )
    out = []
    for g, row in enumerate(rows):
        pair = ck.sequence(f"{path}.group_bending_rad[{g}]", row)
        if len(pair) != 2:
            raise ModelError(f"{path}.group_bending_rad[{g}]", "must be a pair (alpha, beta)")
        out.append(
            tuple(
                ck.number(
                    f"{path}.group_bending_rad[{g}][{a}]",
                    v,
                    lo=-MAX_BENDING_RAD,
                    hi=MAX_BENDING_RAD,
                )
                for a, v in enumerate(pair)
            )
        )
    return Goal(group_bending_rad=tuple(out))


def links_per_coordinate(fns: PlanningFunctions) -> np.ndarray:
    """Number of joints behind every group coordinate (group bending = this x the group
    coordinate)."""
    counts = [len(links) for links in fns.model.topology.group_links()]
    return np.repeat(np.asarray(counts, float), 2)


def bending_to_coordinates(fns: PlanningFunctions, bending) -> np.ndarray:
    """Group coordinates (rad per joint) of total group bending (rad)."""
    return np.asarray(bending, float).ravel() / links_per_coordinate(fns)


def coordinate_bounds(fns: PlanningFunctions) -> np.ndarray:
    """The bound on every group coordinate (rad per joint) of the bending limit."""
    return MAX_BENDING_RAD / links_per_coordinate(fns)


def _solve_ik(fns: PlanningFunctions, target: np.ndarray, exact: bool) -> tuple[np.ndarray, str]:
    """Least total bending reaching ``target`` (exact) or the bending nearest to it."""
    n = 2 * fns.n_groups
    q = ca.SX.sym("q", n)
    k = links_per_coordinate(fns)
    miss = (fns.tip(q) - target) / TIP_SCALE_M
    bending = ca.sumsqr(q * k)
    nlp = {"x": q, "f": bending if exact else ca.sumsqr(miss)}
    if exact:
        nlp["g"] = miss
    solver = ca.nlpsol(
        "ropearm_ik", "ipopt", nlp, {"ipopt": {"print_level": 0, "sb": "yes"}, "print_time": False}
    )
    bound = coordinate_bounds(fns)
    # start bent towards the goal (the straight arm is a stationary point of the tip's miss)
    direction = np.array([-target[1], target[0]])
    start = np.tile(direction / max(np.linalg.norm(direction), 1e-9) * 0.1, fns.n_groups) / k
    args = {"x0": start, "lbx": -bound, "ubx": bound}
    if exact:
        args.update(lbg=0.0, ubg=0.0)
    sol = solver(**args)
    return np.array(sol["x"]).ravel(), str(solver.stats()["return_status"])


def least_bending(fns: PlanningFunctions, goal: Goal, path: str = "goal") -> np.ndarray:
    """The group coordinates (rad per joint) of the goal: as given, or for a tip goal the
    least total bending that puts the tip there; an unreachable tip goal is a
    :class:`ModelError` naming the nearest reachable point."""
    if goal.group_bending_rad is not None:
        return bending_to_coordinates(fns, goal.group_bending_rad)
    target = np.asarray(goal.tip_position_m, float)
    q, status = _solve_ik(fns, target, exact=True)
    miss = float(np.linalg.norm(np.array(fns.tip(q)).ravel() - target))
    if status == "Solve_Succeeded" and miss <= REACH_TOL_M:
        return q
    near_q, _ = _solve_ik(fns, target, exact=False)
    near = np.array(fns.tip(near_q)).ravel()
    dist = float(np.linalg.norm(near - target))
    if dist <= REACH_TOL_M:
        return near_q
    goal_text = [round(float(v), 4) for v in target]
    raise ModelError(
        f"{path}.tip_position_m",
        f"{goal_text} m is not reachable with at most {MAX_BENDING_RAD} rad of bending per "
        f"group and axis; the nearest reachable point is "
        f"{[round(float(v), 4) for v in near]} m ({dist:.4f} m away)",
    )
