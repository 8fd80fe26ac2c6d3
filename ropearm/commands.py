"""Commanding the arm by group bending angles instead of raw rope lengths or tensions.

A group's bending angle is its total bend about x and y, the sum over its joints (every
joint of the group takes an equal share: constant curvature).

* :func:`drive_for_bending` (elastic ropes): the motor reel-in lengths that bend every group
  to the requested (alpha_g, beta_g). Kinematically each rope is reeled in by what
  the bend takes off its path, ``l_drive = l(straight) - l(bent)``, so every rope keeps its
  straight-arm stretch; the elastic rest state under these inputs is then within a small
  fraction of a degree of the request (the ropes' geometric moments are not exactly
  balanced, ``ropearm.statics.equilibrium`` tells by how much).
* :func:`tensions_for_bending` (rigid ropes): motor tensions that hold the bent arm in
  equilibrium, the least change from the pretensions T0: ``min |T - T0|`` subject to
  ``T^T J_l^T T_motor = 0`` (no generalized force on the group coordinates).
* :func:`bending_schedule`: a drive law (piecewise-linear tables) through a list of
  ``(time_s, group angles)`` targets.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence

import numpy as np

from .compiled import Model
from .model import checks as ck
from .model.errors import ModelError
from .sim.signals import InputSchedule, Table
from .sim.state import initial_state

MAX_BENDING_RAD = 1.5  # per group and axis


def _angles(model: Model, group_bending_rad) -> np.ndarray:
    g = model.topology.n_groups
    arr = np.asarray(group_bending_rad, dtype=float)
    if arr.shape != (g, 2):
        raise ModelError(
            "group_bending_rad",
            f"must be {g} pairs (alpha, beta) of total group bending in rad, got shape {arr.shape}",
        )
    for i, v in np.ndenumerate(arr):
        ck.number(
            f"group_bending_rad[{i[0]}][{i[1]}]", float(v), lo=-MAX_BENDING_RAD, hi=MAX_BENDING_RAD
        )
    return arr


def bent_state(model: Model, group_bending_rad) -> np.ndarray:
    """The rest state with group g bent by (alpha_g, beta_g) in equal shares per joint."""
    arr = _angles(model, group_bending_rad)
    top = model.topology
    per_joint = np.concatenate(
        [np.tile(arr[g] / len(links), len(links)) for g, links in enumerate(top.group_links())]
    )
    return initial_state(model, joint_angles_rad=per_joint.tolist())


def drive_for_bending(model: Model, group_bending_rad) -> np.ndarray:
    """Motor reel-in lengths (m) that bend every group by ``group_bending_rad``."""
    if model.variant == "rigid":
        raise ModelError(
            "variant", "the rigid variant takes motor tensions: use tensions_for_bending"
        )
    straight = model.outputs(initial_state(model))["rope_length"]
    bent = model.outputs(bent_state(model, group_bending_rad))["rope_length"]
    return straight - bent


def tensions_for_bending(model: Model, group_bending_rad) -> np.ndarray:
    """Motor tensions (N) that hold the rigid arm bent by ``group_bending_rad``."""
    from .dynamics.topology import group_matrix
    from .modal import analysis_functions

    x = bent_state(model, group_bending_rad)
    top = model.topology
    elastic = model if model.variant == "elastic" else model.with_variant("elastic")
    full = initial_state(elastic, joint_angles_rad=_per_joint(top, x))
    jl, _lengths, _acc = (
        np.array(v)
        for v in analysis_functions(elastic)["Jl"](full, np.zeros(elastic.nu), elastic.p)
    )
    t = group_matrix(top)[6:, 6:]
    a = (jl @ t).T  # generalized force on the group coordinates per unit motor tension
    t0 = np.array([r.pretension_n for r in model.description.driving_ropes])
    tension = t0 - np.linalg.pinv(a) @ (a @ t0)
    if np.any(tension < 0.0):
        raise ModelError(
            "group_bending_rad",
            "needs a negative rope tension (ropes only pull); ask for less bending",
        )
    return tension


def _per_joint(top, x: np.ndarray) -> list[float]:
    from .sim.state import full_joint_values

    return full_joint_values(top, x[7 : top.nq]).tolist()


def bending_schedule(model: Model, targets: Sequence[tuple[float, object]]) -> InputSchedule:
    """A drive law through ``targets`` = [(time_s, group bending (n_groups x 2)), ...]:
    piecewise-linear reel-in lengths (elastic) or motor tensions (rigid) per rope."""
    if not targets:
        raise ModelError("targets", "must have at least one (time_s, group angles) pair")
    times = [ck.number(f"targets[{i}].time_s", t, lo=0.0) for i, (t, _) in enumerate(targets)]
    if any(b <= a for a, b in itertools.pairwise(times)):
        raise ModelError("targets", "times must be strictly increasing")
    rigid = model.variant == "rigid"
    fn = tensions_for_bending if rigid else drive_for_bending
    values = np.array([fn(model, angles) for _, angles in targets])
    drive = tuple(
        Table(tuple(times), tuple(float(v) for v in values[:, r]))
        for r in range(model.topology.n_ropes)
    )
    return InputSchedule(drive=drive, drive_key="motor_tension" if rigid else "l_drive")
