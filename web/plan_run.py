"""A loaded plan: both replays precomputed as :class:`~ropearm.web.run.LoadedRun` frames on
one timeline, and the series the Plan tab compares (no Viser here).

The playback clock runs over the plan replay's frames; the naive replay is shown at the
frame of the same simulated time (:attr:`PlanRun.naive_frame`; the two replays share their
time grid, so it is the same index unless one run is strided or lost non-finite samples).
Every comparison series is on the plan replay's frames.

*Platform attitude change*: the rotation of the platform from its attitude at the first
sample, ``q_rel(t) = conj(q(0)) * q(t)`` (quaternions w, x, y, z of the ``quaternion``
state), as a rotation vector in the initial platform frame and as its angle
``2 atan2(|v|, |w|)`` (rad). The replay figure ``platform_attitude_change_rad`` of
``plan.json`` is this angle at the last sample (the platform starts at the identity).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ropearm.sim.result import SimulationResult

from .plan_files import PlanReplays
from .run import LoadedRun

REPLAYS = ("plan", "naive")


# ---------------------------------------------------------------------- attitude
def quat_conj_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``conj(a) * b`` for quaternions (..., 4) (w, x, y, z): the rotation from ``a`` to ``b``
    in ``a``'s frame."""
    aw, av = a[..., :1], -a[..., 1:]
    bw, bv = b[..., :1], b[..., 1:]
    w = aw * bw - np.sum(av * bv, axis=-1, keepdims=True)
    v = aw * bv + bw * av + np.cross(av, bv)
    return np.concatenate([w, v], axis=-1)


def attitude_rotvec(quat: np.ndarray) -> np.ndarray:
    """Rotation vectors (n, 3) (rad, initial platform frame) of the platform's rotation from
    its first sample, for quaternions (n, 4) (w, x, y, z, any sign and norm)."""
    q = np.asarray(quat, dtype=float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    rel = quat_conj_mul(q[:1], q)
    rel = np.where(rel[:, :1] < 0.0, -rel, rel)  # the short way round
    sin_half = np.linalg.norm(rel[:, 1:], axis=1)
    angle = 2.0 * np.arctan2(sin_half, rel[:, 0])
    scale = np.where(sin_half > 1e-15, angle / np.where(sin_half > 1e-15, sin_half, 1.0), 2.0)
    return rel[:, 1:] * scale[:, None]


def attitude_change(result: SimulationResult) -> np.ndarray:
    """Rotation angle (rad) of the platform from its first sample, at every sample (n,)."""
    return np.linalg.norm(attitude_rotvec(result.state("quaternion")), axis=1)


def predicted_attitude(document: dict[str, Any], times: np.ndarray) -> np.ndarray | None:
    """The planner's predicted attitude change (rad) at ``times`` (s): the norm of the
    document's ``predicted.platform_attitude_rad`` (rotation vectors), linear between its
    nodes and held after the last (the arm is at rest); None if the document has none."""
    pred = document.get("predicted") or {}
    t, rv = pred.get("times_s"), pred.get("platform_attitude_rad")
    if not t or not rv:
        return None
    t = np.asarray(t, dtype=float)
    angle = np.linalg.norm(np.asarray(rv, dtype=float).reshape(len(t), -1), axis=1)
    return np.interp(times, t, angle)


# ---------------------------------------------------------------------- the plan
@dataclass
class PlanRun:
    """Both replays of a plan on the plan replay's timeline (F frames)."""

    label: str
    document: dict[str, Any]
    figures: dict[str, dict[str, float]]  # "plan" / "naive": the replay figures of plan.json
    plan: LoadedRun
    naive: LoadedRun
    naive_frame: np.ndarray  # (F,) the naive frame shown with each plan frame
    attitude_rotvec: dict[str, np.ndarray]  # "plan" / "naive": (F, 3) rad
    attitude_rad: dict[str, np.ndarray]  # "plan" / "naive": (F,) rad, the angle
    predicted_attitude_rad: np.ndarray | None  # (F,) the planner's prediction
    tension_span: dict[str, np.ndarray]  # "plan" / "naive": (F, 2) N, min and max over divisions
    complete: bool = True

    @classmethod
    def from_replays(
        cls, replays: PlanReplays, label: str = "plan", *, complete: bool = True
    ) -> PlanRun:
        """Precompute both replays (:meth:`LoadedRun.from_result`) and the series."""
        plan = LoadedRun.from_result(replays.plan, label=f"{label} (plan replay)")
        naive = LoadedRun.from_result(replays.naive, label=f"{label} (naive replay)")
        naive_frame = np.array([naive.frame_at(t) for t in plan.times], dtype=int)
        rotvec, angle, span = {}, {}, {}
        for name, run, result, frames in (
            ("plan", plan, replays.plan, np.arange(plan.n_frames)),
            ("naive", naive, replays.naive, naive_frame),
        ):
            rv = attitude_rotvec(result.state("quaternion"))[run.samples][frames]
            rotvec[name], angle[name] = rv, np.linalg.norm(rv, axis=1)
            tension = run.tension[frames]
            span[name] = np.stack([tension.min(axis=1), tension.max(axis=1)], axis=1)
        return cls(
            label=label,
            document=replays.document,
            figures=replays.figures,
            plan=plan,
            naive=naive,
            naive_frame=naive_frame,
            attitude_rotvec=rotvec,
            attitude_rad=angle,
            predicted_attitude_rad=predicted_attitude(replays.document, plan.times),
            tension_span=span,
            complete=complete,
        )

    @property
    def n_frames(self) -> int:
        return self.plan.n_frames

    @property
    def times(self) -> np.ndarray:
        return self.plan.times
