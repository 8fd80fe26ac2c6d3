"""Sensor blocks: named LINEAR functions ``y = S x`` of the state, for feedback laws.

Part of the run-time law (:mod:`.feedback`); re-exported by ``ropearm.control``.

Every block reads only what the arm's own sensors give (joint encoders and their rates): the
platform pose and twist are never sensors (MODEL.md section 6). The matrix depends on the
model's formulation (full joint coordinates, or group coordinates when reduced), never on the
state, so the compiled loop evaluates a law as one matrix product.

Blocks (per group g, axis a in (x, y): alpha, beta):

* ``group_bending`` (rad): sum of the group's joint angles about the axis (the output block
  ``group_bending``); ``group_bending_rate`` (rad/s) its rate;
* ``group_angles`` (rad) / ``group_rates`` (rad/s): mean joint angle (rate) of the group per
  axis (the state's group angles when reduced);
* ``joint_angles`` (rad) / ``joint_rates`` (rad/s): every joint, order alpha_1, beta_1,
  alpha_2, ... (when reduced: the group coordinate of the joint's group).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..model.errors import ModelError

#: sensor block name -> (unit, one-line description)
SENSORS: dict[str, tuple[str, str]] = {
    "group_bending": ("rad", "sum of the group's joint angles about x and y"),
    "group_bending_rate": ("rad/s", "rate of group_bending"),
    "group_angles": ("rad", "mean joint angle of the group about x and y"),
    "group_rates": ("rad/s", "rate of group_angles"),
    "joint_angles": ("rad", "every joint angle (alpha_1, beta_1, alpha_2, ...)"),
    "joint_rates": ("rad/s", "every joint rate"),
}

_AXES = ("x", "y")


def _joint_map(model) -> tuple[np.ndarray, np.ndarray]:
    """(angles, rates): matrices n_joints x nx mapping the state to every joint's angle (rad)
    and rate (rad/s)."""
    top, lay = model.topology, model.x_layout
    nx, nj = model.nx, top.n_joints
    ang, rate = np.zeros((nj, nx)), np.zeros((nj, nx))
    if top.formulation == "reduced":
        ka, kr = lay.slice("group_angles").start, lay.slice("group_rates").start
        for g, links in enumerate(top.group_links()):
            for k in links:
                for axis in (0, 1):
                    ang[2 * k + axis, ka + 2 * g + axis] = 1.0
                    rate[2 * k + axis, kr + 2 * g + axis] = 1.0
    else:
        ka, kr = lay.slice("joint_angles").start, lay.slice("joint_rates").start
        ang[np.arange(nj), ka + np.arange(nj)] = 1.0
        rate[np.arange(nj), kr + np.arange(nj)] = 1.0
    return ang, rate


def _group_sum(model, mean: bool) -> np.ndarray:
    """2 n_groups x n_joints: sum (or mean) over every group's joints per axis."""
    top = model.topology
    out = np.zeros((2 * top.n_groups, top.n_joints))
    for g, links in enumerate(top.group_links()):
        w = 1.0 / len(links) if mean else 1.0
        for k in links:
            for axis in (0, 1):
                out[2 * g + axis, 2 * k + axis] = w
    return out


def block_size(top, name: str) -> int:
    """The number of values of sensor block ``name`` for a topology (no model needed)."""
    if name in ("joint_angles", "joint_rates"):
        return top.n_joints
    if name not in SENSORS:
        raise KeyError(name)
    return 2 * top.n_groups


def sensor_block(model, name: str) -> tuple[np.ndarray, list[str]]:
    """The matrix (n x nx) and labels (``group_bending[0].x``) of one sensor block."""
    top = model.topology
    ang, rate = _joint_map(model)
    if name in ("joint_angles", "joint_rates"):
        m = ang if name == "joint_angles" else rate
        return m, [f"{name}[{k // 2}].{_AXES[k % 2]}" for k in range(top.n_joints)]
    if name not in SENSORS:
        raise KeyError(name)
    mean = name in ("group_angles", "group_rates")
    rates = name in ("group_bending_rate", "group_rates")
    m = _group_sum(model, mean) @ (rate if rates else ang)
    return m, [f"{name}[{i // 2}].{_AXES[i % 2]}" for i in range(2 * top.n_groups)]


def sensor_matrix(
    model, names: Sequence[str], path: str = "inputs.feedback.sensors"
) -> tuple[np.ndarray, list[str]]:
    """``(S, labels)`` with ``y = S x`` (S: n_y x nx) stacking the sensor blocks ``names`` in
    order for ``model``'s formulation; units per block in :data:`SENSORS`. An unknown name
    raises :class:`ModelError` naming ``path[i]`` and listing the known ones."""
    blocks, labels = [], []
    for i, name in enumerate(names):
        if not isinstance(name, str) or name not in SENSORS:
            raise ModelError(
                f"{path}[{i}]", f"unknown sensor {name!r}; known sensors are {sorted(SENSORS)}"
            )
        m, lab = sensor_block(model, name)
        blocks.append(m)
        labels += lab
    S = np.vstack(blocks) if blocks else np.zeros((0, model.nx))
    return S, labels
