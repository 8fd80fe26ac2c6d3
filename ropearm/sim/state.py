"""Initial states: validated construction of the state vector ``x = [q, v]``.

Layout and frames (``ropearm.dynamics.layout``): ``q = [platform position (world, m),
quaternion (w, x, y, z), joint angles (rad)]``, ``v = [linear velocity of the platform frame
origin (platform frame, m/s), angular velocity (platform frame, rad/s), joint rates (rad/s)]``.
Joint angles are ordered ``alpha_1, beta_1, alpha_2, beta_2, ...`` (about x, then y, of each
universal joint).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from ..model import checks as ck
from ..model.errors import ModelError

STATE_FIELDS = (
    "position_m",
    "quaternion_wxyz",
    "joint_angles_rad",
    "linear_velocity_m_s",
    "platform_com_velocity_m_s",
    "angular_velocity_rad_s",
    "joint_rates_rad_s",
)


def _per_joint(field: str, value: Any, n: int) -> np.ndarray:
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return np.full(n, ck.number(field, value))
    seq = ck.sequence(field, value)
    if len(seq) != n:
        raise ModelError(field, f"must be a number or a list of {n} numbers, got {len(seq)}")
    return np.array([ck.number(f"{field}[{i}]", v) for i, v in enumerate(seq)])


def initial_state(model, spec: Mapping[str, Any] | None = None, **fields: Any) -> np.ndarray:
    """The state vector of ``model`` from named fields (SI units, defaults zero / identity).

    ``platform_com_velocity_m_s`` (velocity of the platform's centre of mass, platform frame)
    may be given instead of ``linear_velocity_m_s`` (of the platform frame origin).
    ``joint_angles_rad`` and ``joint_rates_rad_s`` take one number for all joints or a list.
    """
    return state_vector(model.topology, model.description, dict(spec or {}, **fields))


def state_vector(top, description, spec: Mapping[str, Any]) -> np.ndarray:
    """:func:`initial_state` from a topology and a model description (nothing compiled): the
    state vector of the topology's formulation, every field validated by name."""
    spec = dict(spec)
    ck.mapping("initial_state", spec, [], STATE_FIELDS)
    nj = top.n_joints
    pos = ck.vec3("initial_state.position_m", spec.get("position_m", [0.0, 0.0, 0.0]))
    quat = ck.quaternion(
        "initial_state.quaternion_wxyz", spec.get("quaternion_wxyz", [1.0, 0.0, 0.0, 0.0])
    )
    ang = _per_joint("initial_state.joint_angles_rad", spec.get("joint_angles_rad", 0.0), nj)
    omega = np.array(
        ck.vec3(
            "initial_state.angular_velocity_rad_s",
            spec.get("angular_velocity_rad_s", [0.0, 0.0, 0.0]),
        )
    )
    if "platform_com_velocity_m_s" in spec:
        if "linear_velocity_m_s" in spec:
            raise ModelError(
                "initial_state.linear_velocity_m_s",
                "give either linear_velocity_m_s or platform_com_velocity_m_s",
            )
        vcom = np.array(
            ck.vec3("initial_state.platform_com_velocity_m_s", spec["platform_com_velocity_m_s"])
        )
        com = np.array(description.platform.com_m)
        lin = vcom - np.cross(omega, com)
    else:
        lin = np.array(
            ck.vec3(
                "initial_state.linear_velocity_m_s",
                spec.get("linear_velocity_m_s", [0.0, 0.0, 0.0]),
            )
        )
    rates = _per_joint("initial_state.joint_rates_rad_s", spec.get("joint_rates_rad_s", 0.0), nj)
    if top.formulation == "reduced":
        ang = _to_groups(top, ang, "initial_state.joint_angles_rad")
        rates = _to_groups(top, rates, "initial_state.joint_rates_rad_s")
    return np.concatenate([pos, quat, ang, lin, omega, rates])


def _to_groups(top, values: np.ndarray, field: str) -> np.ndarray:
    """Group values (alpha_g, beta_g) of per-joint values that the rigid connecting ropes
    allow: equal inside each group, per axis."""
    out = np.zeros(2 * top.n_groups)
    for g, links in enumerate(top.group_links()):
        for axis in (0, 1):
            vals = values[[2 * k + axis for k in links]]
            if np.max(np.abs(vals - vals[0])) > 1e-12 * max(1.0, float(np.max(np.abs(vals)))):
                raise ModelError(
                    field,
                    f"must be equal inside every group for the rigid "
                    f"connecting ropes (group {g}, axis {'xy'[axis]} differs)",
                )
            out[2 * g + axis] = vals[0]
    return out


def full_joint_values(top, values: np.ndarray) -> np.ndarray:
    """Per-joint values from group values (reduced formulation) or unchanged."""
    if top.formulation != "reduced":
        return np.asarray(values)
    values = np.asarray(values)
    idx = [
        2 * g + axis for g, links in enumerate(top.group_links()) for _k in links for axis in (0, 1)
    ]
    return values[..., idx]


EXAMPLE1_STATE = {
    "platform_com_velocity_m_s": [0.1, 0.2, 0.3],
    "angular_velocity_rad_s": [0.1, 0.2, 0.3],
    "joint_angles_rad": 0.0,
    "joint_rates_rad_s": 0.01,
}


def example2_inputs(model) -> dict:
    """Numerical Example 2 as the paper states it, and the rigid variant's default input:
    every motor tension constant at the rope's pretension T0 (N). ``model``: a Model or a
    ModelDescription."""
    from ..model.description import ModelDescription

    desc = model if isinstance(model, ModelDescription) else model.description
    return {"motor_tension": [r.pretension_n for r in desc.driving_ropes]}


def example1_state(model) -> np.ndarray:
    """Numerical Example 1 (MODEL.md section 6): platform CoM velocity (0.1, 0.2, 0.3) m/s,
    angular velocity (0.1, 0.2, 0.3) rad/s, straight arm, every joint rate 0.01 rad/s."""
    return initial_state(model, EXAMPLE1_STATE)


def check_state(model, x: Any) -> np.ndarray:
    """A state vector of the right size, finite, with a non-zero quaternion."""
    arr = np.asarray(x, dtype=float).reshape(-1)
    if arr.size != model.nx:
        raise ModelError("initial_state", f"must have {model.nx} values, got {arr.size}")
    if not np.all(np.isfinite(arr)):
        raise ModelError("initial_state", "must be finite")
    if np.linalg.norm(arr[3:7]) < 1e-12:
        raise ModelError("initial_state.quaternion_wxyz", "must have a norm > 0")
    arr = arr.copy()
    arr[3:7] /= np.linalg.norm(arr[3:7])
    return arr
