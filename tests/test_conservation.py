"""Conservation in time: Numerical Example 1 and a run with a slack rope."""

from __future__ import annotations

import numpy as np
import pytest

import ropearm
from ropearm.sim.state import example1_state


@pytest.mark.slow
def test_numerical_example_1_paper(paper_model):
    """MODEL.md section 6: paper preset, dt = 3e-4 s, 1 s, RK4."""
    result = ropearm.simulate(paper_model, example1_state(paper_model), t_end=1.0, dt=3e-4)
    assert not result.diverged, result.message
    assert result.times[-1] == pytest.approx(1.0, abs=1e-12)
    c = result.conservation()
    assert c["max_rel_err_linear_momentum"] <= 1e-10
    assert c["max_rel_err_angular_momentum"] <= 1e-10
    assert c["max_rel_err_energy"] <= 1e-7
    tension = result.output("tension")
    assert tension.min() > 0.0  # no rope slack
    # the ropes really work: tensions swing around the pretension
    assert tension.max() - tension.min() > 20.0


def test_slack_rope_carries_zero_tension_and_energy_is_conserved(small_model):
    """The three ropes of the last group are reeled out 2 cm (slack, and symmetric so the
    arm stays nearly straight); the others stay taut."""
    model = small_model
    ropes = model.description.driving_ropes
    slack = [r for r, rope in enumerate(ropes) if rope.name.startswith("rope[1,")]
    inputs = {"l_drive": [-0.02 if r in slack else 0.0 for r in range(len(ropes))]}
    result = ropearm.simulate(model, example1_state(model), t_end=0.5, dt=1e-4, inputs=inputs)
    assert not result.diverged, result.message
    tension = result.output("tension")
    starts = np.cumsum([0] + [len(rope.points) - 1 for rope in ropes])
    is_slack = np.zeros(tension.shape[1], dtype=bool)
    for r in slack:
        is_slack[starts[r] : starts[r + 1]] = True
    assert np.all(tension[:, is_slack] == 0.0)
    assert tension[:, ~is_slack].min() > 0.0
    c = result.conservation()
    assert c["max_rel_err_energy"] <= 1e-7
    assert c["max_rel_err_linear_momentum"] <= 1e-10
    assert c["max_rel_err_angular_momentum"] <= 1e-10
