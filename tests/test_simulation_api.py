"""The simulation API: results and files, input signals, validation, divergence."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

import ropearm
from ropearm.model import ModelError
from ropearm.sim.signals import InputSchedule, Ramp, Sine, Table


def test_result_round_trip_npz_and_csv(small_model, tmp_path):
    result = ropearm.simulate(small_model, t_end=0.01, dt=1e-4, decimation=7)
    # every 7th step and the last one: 100 steps -> samples at 0, 7, ..., 98, 100
    assert result.steps == 100
    assert np.allclose(result.times, np.r_[np.arange(0, 99, 7), 100] * 1e-4, rtol=0, atol=1e-15)
    path = result.save(tmp_path / "run.npz")
    again = ropearm.SimulationResult.load(path)
    assert np.array_equal(again.states, result.states)
    assert np.array_equal(again.outputs, result.outputs)
    assert again.metadata["ropearm_version"] == ropearm.__version__
    assert again.model_description() == small_model.description
    assert again.metadata["settings"]["dt_s"] == 1e-4
    csv_path = result.to_csv(tmp_path / "run.csv", columns=["tension", "kinetic_energy"])
    with open(csv_path) as fh:
        rows = list(csv.reader(fh))
    assert rows[0][0] == "time_s" and rows[0][1].startswith("y.tension[")
    assert len(rows) == 1 + result.times.size
    assert float(rows[-1][0]) == pytest.approx(0.01)
    meta = json.loads((tmp_path / "run.csv.meta.json").read_text())
    assert meta["model"]["name"] == "small"


def test_last_step_is_shortened_to_reach_t_end(small_model):
    result = ropearm.simulate(small_model, t_end=1e-3, dt=3e-4)
    assert result.steps == 4
    assert result.times[-1] == pytest.approx(1e-3, abs=1e-15)


def test_signals_in_c_match_their_definition(small_model):
    """The C evaluation of each signal kind and of its time derivative (the reel-in rate)."""
    n = small_model.topology.n_ropes
    sigs = [
        Ramp(0.1, 0.3, 0.0, 2e-3),
        Sine(1e-3, 2.0, 0.3, 5e-4),
        Table((0.0, 0.2, 0.5), (0.0, 1e-3, -1e-3)),
    ] + [ropearm.Constant(1e-4)] * (n - 3)
    sched = InputSchedule(
        drive=tuple(sigs), tip_force=(Sine(2.0, 1.0), ropearm.Constant(), ropearm.Constant(-1.0))
    )
    table = sched.encode()
    for t in (0.0, 0.05, 0.15, 0.25, 0.35, 0.6):
        u = small_model.library.inputs(table, n, t)
        ramp = np.clip((t - 0.1) / 0.2, 0, 1) * 2e-3
        ramp_rate = 2e-3 / 0.2 if 0.1 < t < 0.3 else 0.0
        w = 2 * np.pi * 2.0
        table_v = np.interp(t, [0.0, 0.2, 0.5], [0.0, 1e-3, -1e-3])
        table_rate = 1e-3 / 0.2 if t < 0.2 else (-2e-3 / 0.3 if t < 0.5 else 0.0)
        assert u[0] == pytest.approx(ramp, abs=1e-15)
        assert u[n] == pytest.approx(ramp_rate, abs=1e-12)
        assert u[1] == pytest.approx(5e-4 + 1e-3 * np.sin(w * t + 0.3), abs=1e-15)
        assert u[n + 1] == pytest.approx(1e-3 * w * np.cos(w * t + 0.3), abs=1e-12)
        assert u[2] == pytest.approx(table_v, abs=1e-15)
        assert u[n + 2] == pytest.approx(table_rate, abs=1e-12)
        tip = u[2 * n + 6 : 2 * n + 9]
        assert tip == pytest.approx([2.0 * np.sin(2 * np.pi * t), 0.0, -1.0], abs=1e-14)


def test_external_tip_force_changes_momentum_by_its_impulse(small_model):
    """Linear momentum changes at exactly the applied force (Newton), 1e-9 relative."""
    force = np.array([0.5, -0.2, 1.0])
    inputs = {"tip_force": force.tolist()}
    result = ropearm.simulate(small_model, t_end=0.05, dt=1e-4, inputs=inputs)
    p = result.output("linear_momentum")
    dp = p[-1] - p[0]
    assert np.allclose(dp, force * 0.05, rtol=1e-9, atol=0)


@pytest.mark.parametrize(
    "kwargs,field",
    [
        ({"t_end": -1.0, "dt": 1e-4}, "t_end"),
        ({"t_end": 0.1, "dt": 0.0}, "dt"),
        ({"t_end": 0.1, "dt": 1.0}, "dt"),
        ({"t_end": 0.1, "dt": 1e-4, "decimation": 0}, "decimation"),
        ({"t_end": 0.1, "dt": float("nan")}, "dt"),
        ({"t_end": 0.1, "dt": 1e-4, "inputs": {"l_drive": [0.0] * 3}}, "inputs.l_drive"),
        (
            {
                "t_end": 0.1,
                "dt": 1e-4,
                "inputs": {
                    "tip_force": [
                        {"kind": "ramp", "t_start_s": 1.0, "t_end_s": 0.5, "start": 0, "end": 1},
                        0,
                        0,
                    ]
                },
            },
            "inputs.tip_force[0].t_end_s",
        ),
        ({"t_end": 0.1, "dt": 1e-4, "inputs": {"wind": [0, 0, 0]}}, "inputs.wind"),
    ],
)
def test_bad_settings_name_the_field(small_model, kwargs, field):
    with pytest.raises(ModelError) as info:
        ropearm.simulate(small_model, **kwargs)
    assert info.value.field == field


def test_bad_initial_state(small_model):
    with pytest.raises(ModelError) as info:
        ropearm.initial_state(small_model, joint_angles_rad=[0.0] * 5)
    assert info.value.field == "initial_state.joint_angles_rad"
    with pytest.raises(ModelError, match="unknown key"):
        ropearm.initial_state(small_model, joint_speed=1.0)


def test_divergence_stops_with_time_and_hint(small_model):
    result = ropearm.simulate(small_model, t_end=0.5, dt=2e-3)
    assert result.diverged
    assert "diverged at t = " in result.message and "stability bound" in result.message
    assert result.times[-1] < 0.5
    assert np.all(np.isfinite(result.states))


def test_snapshots_are_prefixes_of_the_final_run(small_model, monkeypatch):
    """A running job's partial results (what a viewer of a running job plays) are exactly
    the first samples of the finished run."""
    import ropearm.sim.simulate as sim

    monkeypatch.setattr(sim, "CHUNK_STEPS", 50)  # several chunks in a short run
    parts = []
    result = ropearm.simulate(
        small_model, t_end=0.03, dt=1e-4, decimation=5, snapshot=parts.append, snapshot_every_s=0
    )
    assert len(parts) >= 5
    for part in parts:
        n = part.times.size
        assert part.metadata["partial"] is True
        assert 1 < n < result.times.size or part is parts[-1]
        assert np.array_equal(part.times, result.times[:n])
        assert np.array_equal(part.states, result.states[:n])
        assert np.array_equal(part.outputs, result.outputs[:n])
    assert [p.times.size for p in parts] == sorted({p.times.size for p in parts})
