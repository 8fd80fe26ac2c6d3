"""Capstan friction: tension ratios along a sliding rope on a bent, static arm.

The angles between divisions come from an independent numpy forward kinematics of the hole
positions; the compiled model must give ``T_(j+1) / T_j = exp(-+mu theta_j)`` at every hole and
``T_anchor / T_motor = exp(-+mu sum(theta))`` for a rope sliding towards / away from the motor.
"""

from __future__ import annotations

import numpy as np
import pytest
from helpers_kinematics import rope_angles, rope_points

from ropearm.sim.state import initial_state


@pytest.mark.parametrize("direction", [+1.0, -1.0])
def test_capstan_tension_ratio(small_capstan_model, direction):
    model = small_capstan_model
    desc = model.description
    top = model.topology
    angles = np.tile([0.06, -0.035], top.n_links) * np.repeat(np.arange(1, top.n_links + 1), 2) / 3
    x = initial_state(model, joint_angles_rad=angles.tolist())  # static: all velocities zero
    u = np.zeros(model.nu)
    # reel in what the bend takes away from each rope's path, so every rope keeps ~T0
    straight = model.outputs(initial_state(model))["rope_length"]
    u[: top.n_ropes] = straight - model.outputs(x)["rope_length"]
    u[top.n_ropes : 2 * top.n_ropes] = direction * 0.1  # reel-in rate (m/s), >> velocity_eps
    tension = model.outputs(x, u)["tension"]
    start = 0
    for r, rope in enumerate(desc.driving_ropes):
        n_div = len(rope.points) - 1
        t = tension[start : start + n_div]
        start += n_div
        mu = np.array(rope.friction)
        theta = rope_angles(rope_points(desc, x, r))
        assert t[0] > 50.0  # taut
        assert np.sum(theta) > 0.05  # really bent
        expected = np.exp(-direction * mu * theta)
        assert np.allclose(t[1:] / t[:-1], expected, rtol=1e-9, atol=0.0)
        ratio = t[-1] / t[0]
        assert abs(ratio / np.exp(-direction * np.sum(mu * theta)) - 1.0) <= 1e-9


def test_no_sliding_no_friction(small_capstan_model):
    """At rest with no reel-in the regularised sign is zero: uniform tension."""
    model = small_capstan_model
    top = model.topology
    x = initial_state(model, joint_angles_rad=0.05)
    t = model.outputs(x)["tension"]
    start = 0
    for rope in model.description.driving_ropes:
        n = len(rope.points) - 1
        assert np.allclose(t[start : start + n], t[start], rtol=1e-14)
        start += n
    assert top.capstan
