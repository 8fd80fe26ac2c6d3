"""Verification of a plan on the full model: replay it and the naive schedule of the same
duration on the elastic arm (RK4 at 0.9 x its stability bound) and compare.

Figures of each replay (:func:`replay_figures`), at the end of the replay (the schedule's
duration plus ``settle_s``):

* ``tip_error_m``: distance of the tip (platform frame) from the goal's tip position;
* ``platform_attitude_change_rad``: rotation angle of the platform from its start;
* ``residual_vibration_j``: mechanical energy (kinetic + connecting + driving ropes) above
  the rest state under the final reel-in (:func:`ropearm.statics.equilibrium`); the elastic
  arm has no damping unless the model gives its connecting ropes some, so this is the
  energy the manoeuvre leaves ringing;
* ``min_tension_n`` / ``max_tension_n``: over every division of every rope and the whole
  replay.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..commands import bending_schedule
from ..compiled import Model
from ..model.errors import ModelError
from ..sim.result import SimulationResult
from ..sim.simulate import simulate
from ..sim.state import initial_state
from .planner import Plan

SAMPLES = 2000  # kept samples per replay, about


@dataclass
class Replay:
    """The replays of a plan and of the naive schedule, and their figures."""

    plan: SimulationResult
    naive: SimulationResult
    figures: dict[str, dict[str, float]]
    dt_s: float
    settle_s: float

    def to_dict(self) -> dict[str, Any]:
        return {**self.figures, "dt_s": self.dt_s, "settle_s": self.settle_s}


def _rotation_angle(quat: np.ndarray) -> float:
    """Rotation angle (rad) of a unit quaternion (w, x, y, z)."""
    return float(2.0 * np.arctan2(np.linalg.norm(quat[1:]), abs(quat[0])))


def tip_in_platform(result: SimulationResult) -> np.ndarray:
    """The tip position (m) in the platform frame at every sample (n x 3)."""
    rot0 = result.output("body_rotation")[:, 0].reshape(-1, 3, 3)
    rel = result.output("tip_position") - result.output("body_position")[:, 0]
    return np.einsum("nji,nj->ni", rot0, rel)


def mechanical_energy(result: SimulationResult) -> np.ndarray:
    """Kinetic + connecting-rope + driving-rope energy (J) at every sample."""
    names = ("kinetic_energy", "spring_energy", "rope_energy")
    return sum(result.output(n).reshape(-1) for n in names)


def _rest_energy(model: Model, result: SimulationResult) -> float:
    """Potential energy (J) of the rest state under the final drive."""
    from ..statics import equilibrium

    u = np.zeros(model.nu)
    u[model.u_layout.slice("drive")] = result.drive_command[-1]
    eq = equilibrium(model, u, result.states[-1])
    out = model.outputs(eq.state, u)
    return float(out["spring_energy"] + out["rope_energy"])


def replay_figures(
    model: Model, result: SimulationResult, tip_goal: np.ndarray
) -> dict[str, float]:
    """The figures of one replay (module docstring)."""
    tension = result.output("tension")
    return {
        "tip_error_m": float(np.linalg.norm(tip_in_platform(result)[-1] - tip_goal)),
        "platform_attitude_change_rad": _rotation_angle(result.state("quaternion")[-1]),
        "residual_vibration_j": float(mechanical_energy(result)[-1]) - _rest_energy(model, result),
        "min_tension_n": float(np.min(tension)),
        "max_tension_n": float(np.max(tension)),
    }


def replay(
    model: Model,
    plan: Plan,
    *,
    settle_s: float = 1.0,
    dt: float | None = None,
    progress: Callable[[float], None] | None = None,
    max_steps: int | None = None,
) -> Replay:
    """Replay ``plan`` and the naive schedule (straight reel-in ramps to the least-bending
    goal configuration, ``ropearm.commands.bending_schedule``) on ``model``'s elastic arm;
    more than ``max_steps`` steps per replay is a ModelError naming ``duration_s``."""
    from ..stability import auto_step

    elastic = model if model.variant == "elastic" else model.with_variant("elastic")
    dt = dt or auto_step(elastic, "rk4")
    t_end = plan.duration_s + settle_s
    if max_steps is not None and t_end / dt > max_steps:
        raise ModelError(
            "duration_s",
            f"duration_s + settle_s = {t_end:g} s is {t_end / dt:.3g} replay steps of "
            f"{dt:.3g} s, over the limit of {max_steps}",
        )
    decimation = max(1, int(t_end / dt / SAMPLES))
    x0 = initial_state(elastic)
    naive = bending_schedule(
        elastic,
        [(0.0, np.zeros_like(plan.naive_bending_rad)), (plan.duration_s, plan.naive_bending_rad)],
    )
    tip_goal = (
        plan.tip_m[-1] if plan.goal.tip_position_m is None else np.array(plan.goal.tip_position_m)
    )
    results, figures = {}, {}
    for i, (name, schedule) in enumerate((("plan", plan.schedule), ("naive", naive))):
        fraction = None
        if progress is not None:

            def fraction(f: float, _t: float, i: int = i) -> None:
                progress((i + f) / 2.0)

        res = simulate(
            elastic,
            x0,
            t_end=t_end,
            dt=dt,
            inputs=schedule,
            decimation=decimation,
            progress=fraction,
        )
        results[name] = res
        figures[name] = replay_figures(elastic, res, tip_goal)
    return Replay(results["plan"], results["naive"], figures, dt, settle_s)
