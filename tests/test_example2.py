"""Numerical Example 2 as MODEL.md section 6 restates it (the benchmark: rigid ropes, motor
tensions T0 + an LQR feedback of the group bending, 100 s at 0.1 s) and as the paper states
it (constant tensions: the arm buckles at the linearization's growth rate)."""

from __future__ import annotations

import itertools
import json
import subprocess
import sys

import numpy as np
import pytest

import ropearm
from ropearm import examples, jobs


@pytest.fixture(scope="module")
def inputs_small() -> dict:
    return examples.example2_inputs(ropearm.preset("small"))


def run(inputs: dict, dt: float, formulation: str = "reduced", state=None, t_end=100.0):
    fields = {
        "preset": "small",
        "variant": "rigid",
        "formulation": formulation,
        "dt": dt,
        "t_end": t_end,
        "inputs": inputs,
        "decimation": max(1, round(0.1 / dt)),
    }
    if state is not None:
        fields["initial_state"] = state
    outcome = jobs.run(jobs.parse("simulation", fields))
    assert outcome.ok, outcome.message
    return outcome.value


def test_momentum_drift_shrinks_like_rk4s_order(inputs_small):
    """The ropes' forces are internal: momentum is conserved up to the integrator's error,
    which falls as h^4 (RK4): a factor 16 per halving (measured 16.7 and 16.3)."""
    drifts = []
    for dt in (0.1, 0.05, 0.025):
        c = run(inputs_small, dt).conservation()
        drifts.append(max(c["max_rel_err_linear_momentum"], c["max_rel_err_angular_momentum"]))
    assert drifts[0] < 1e-7
    for coarse, fine in itertools.pairwise(drifts):
        assert 12.0 < coarse / fine < 22.0, drifts


def test_the_benchmark_run_agrees_with_a_fine_step_and_keeps_every_rope_taut(inputs_small):
    coarse = run(inputs_small, 0.1)
    fine = run(inputs_small, 1e-3)
    np.testing.assert_allclose(coarse.times, fine.times, rtol=1e-12, atol=1e-12)
    err = np.abs(coarse.output("group_bending") - fine.output("group_bending")).max()
    assert err < 1e-4  # measured 6.6e-6 rad
    law = inputs_small["feedback"]
    assert coarse.output("tension").min() >= law["drive_min"]
    assert fine.output("tension").min() >= law["drive_min"]


def test_expansion_keeps_the_joints_of_each_group_equal(inputs_small):
    reduced = run(inputs_small, 0.1)
    expansion = run(inputs_small, 0.1, "expansion")
    assert np.max(expansion.output("constraint_violation")[:, 0]) < 1e-9
    b_e, b_r = expansion.output("group_bending"), reduced.output("group_bending")
    assert np.abs(b_e - b_r).max() < 1e-9  # the same motion in either formulation


def test_the_arm_returns_to_straight(inputs_small):
    """From Example 1's joint rates the law brings the arm back to straight: group bending
    below 1e-6 rad by 30 s. (Example 1's full state also spins the platform at 0.37 rad/s;
    the centrifugal load then holds the arm at a bent, tumbling equilibrium that no law on
    bending alone can remove: there it stays bounded, see docs/control.md.)"""
    res = run(inputs_small, 0.1, state={"joint_rates_rad_s": 0.01}, t_end=30.0)
    bending = np.abs(res.output("group_bending")).reshape(len(res.times), -1).max(axis=1)
    assert bending.max() > 1e-3 and bending[-1] < 1e-6
    spinning = run(inputs_small, 0.1)
    late = np.abs(spinning.output("group_bending")[spinning.times >= 30.0]).max()
    assert late < 0.05  # bounded near the tumbling equilibrium (measured 0.025 rad)


def simulate_example_json(example: str) -> dict:
    """``ropearm simulate --example EXAMPLE --json`` (paper preset): exit 0, its JSON."""
    proc = subprocess.run(
        [sys.executable, "-m", "ropearm", "simulate", "--example", example, "--json",
         "--no-progress"],
        capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout)


def test_open_loop_growth_rate_is_the_linearization(paper_model):
    """The paper's literal case (constant T0) on the paper preset, resolved in time: the
    measured growth rate is within 2 % of the fastest unstable eigenvalue (24.5 1/s; MODEL.md
    section 6); measured +1.9 % (the spinning platform's forcing)."""
    out = simulate_example_json("2-open-loop")
    assert out["unstable_modes"] == 10
    assert out["growth_rate_predicted_per_s"] == pytest.approx(24.53, abs=0.01)
    assert out["growth_rate_measured_per_s"] == pytest.approx(
        out["growth_rate_predicted_per_s"], rel=0.02
    )


def test_the_cli_runs_the_paper_benchmark():
    out = simulate_example_json("2")
    assert out["steps"] == 1000 and out["dt"] == 0.1 and not out["diverged"]
    assert out["min_tension_n"] >= 10.0
    assert max(out["max_rel_err_linear_momentum"], out["max_rel_err_angular_momentum"]) < 1e-5
    assert out["final_max_group_bending_rad"] < 0.05


def test_a_controlled_run_shows_its_command_in_the_viewer(inputs_small, tmp_path):
    """The viewer plays the commanded tension of every motor (the loop's record, equal to
    the law recomputed from the states) and the bending target of the law."""
    from ropearm.web.run import LoadedRun

    from ropearm.control import drive_command

    res = run(inputs_small, 0.1, t_end=5.0)
    rigid = ropearm.Model(ropearm.preset("small"), variant="rigid")
    np.testing.assert_allclose(res.drive_command, drive_command(rigid, res), rtol=1e-12)
    loaded = LoadedRun.from_result(res, "example 2")
    np.testing.assert_allclose(loaded.drive_command, res.drive_command[:: loaded.stride])
    assert loaded.drive_unit == "N" and np.all(loaded.bending_target_deg == 0.0)
    saved = ropearm.SimulationResult.load(res.save(tmp_path / "run.npz"))
    np.testing.assert_array_equal(saved.drive_command, res.drive_command)
