"""Motion planning (ropearm.plan): the planning model against the dynamics it stands for,
IPOPT's plans on their own grid, their replays on the elastic model, and bad input."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from ropearm import jobs
from ropearm.compiled import Model
from ropearm.model.errors import ModelError
from ropearm.plan import parse_goal
from ropearm.plan.files import plan_inputs, save_outcome
from ropearm.plan.planning_model import planning_functions, straight_state
from ropearm.plan.warm_start import naive_path
from ropearm.sim.signals import InputSchedule

FAST = {
    "preset": "small",
    "goal": {"tip_position_m": [0.1, 0.05, 0.9]},
    "duration_s": 2.0,
    "intervals": 8,
    "settle_s": 0.3,
}


@pytest.fixture(scope="module")
def small():
    return Model.from_preset("small")


@pytest.fixture(scope="module")
def fns(small):
    return planning_functions(small)


def _bent_moving_state(fns, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    x = straight_state(fns.nx)
    x[fns.angle_slice] = rng.uniform(-0.03, 0.03, 2 * fns.n_groups)
    x[fns.velocity_slice] = rng.uniform(-0.05, 0.05, fns.nx - fns.velocity_slice.start)
    return x


def test_inverse_dynamics_residual_vanishes_at_the_forward_dynamics(fns):
    """The planning model's RNEA residual is zero at the accelerations of the rigid model's
    forward dynamics (Cholesky of the group mass matrix): two algorithms, one physics."""
    rigid = fns.model
    x = _bent_moving_state(fns)
    tension = fns.pretension_n + np.linspace(-20.0, 30.0, fns.n_ropes)
    u = np.zeros(rigid.nu)
    u[rigid.u_layout.slice("drive")] = tension
    qdd = np.array(rigid.symbolic().analysis_functions()["qdd"](x, u, rigid.p)).ravel()
    res = np.array(fns.residual(x, tension, qdd)).ravel()
    scale = np.max(np.abs(np.array(fns.residual(x, tension, np.zeros_like(qdd)))))
    assert np.max(np.abs(res)) <= 1e-10 * scale


def test_reel_in_makes_the_elastic_rope_carry_the_planned_tension(small, fns):
    """At a bent configuration, the elastic model with the planned reel-in carries exactly
    the planned motor tension in every (frictionless) rope."""
    x = _bent_moving_state(fns, seed=1)
    x[fns.velocity_slice] = 0.0
    tension = fns.pretension_n + np.linspace(-40.0, 40.0, fns.n_ropes)
    l_drive = np.array(fns.reel_in(x, tension)).ravel()
    rc = small.with_variant("rigid-connecting", "reduced")
    u = np.zeros(rc.nu)
    u[rc.u_layout.slice("drive")] = l_drive
    out = rc.outputs(x, u)
    first = np.cumsum([0, *[len(b) - 1 for b in rc.topology.rope_bodies[:-1]]])
    np.testing.assert_allclose(out["tension"][first], tension, rtol=1e-9)


def test_warm_start_conserves_momentum(fns):
    """The naive path with the platform's reaction: the rigid model's momenta stay zero."""
    goal = np.array([0.02, -0.01, 0.015, 0.01])
    _, z = naive_path(fns, goal, 2.0)
    rigid = fns.model
    u = np.zeros(rigid.nu)
    u[rigid.u_layout.slice("drive")] = fns.pretension_n
    outputs = rigid.symbolic().analysis_functions()["outputs"]
    lay = rigid.y_layout
    for row in z[:: len(z) // 8]:
        y = np.array(outputs(row[: fns.nx], u, rigid.p)).ravel()
        assert np.max(np.abs(y[lay.slice("angular_momentum")])) < 1e-12
        assert np.max(np.abs(y[lay.slice("linear_momentum")])) < 1e-12


@pytest.fixture(scope="module")
def fast_outcome():
    return jobs.run(jobs.parse("plan", FAST))


def test_small_plan_converges_meets_its_grid_and_replays_within_limits(fast_outcome):
    out = fast_outcome
    plan, rp = out.value.plan, out.value.replay
    assert out.ok and plan.status == "Solve_Succeeded"
    # on its own grid: dynamics, goal and rest to IPOPT's tolerance, every limit met
    assert max(plan.ipopt["violations"].values()) < 1e-6
    assert max(plan.limit_violations().values()) == 0.0
    assert np.linalg.norm(plan.tip_m[-1] - FAST["goal"]["tip_position_m"]) < 1e-6
    lim = plan.limits
    for name in ("plan", "naive"):
        assert rp.figures[name]["min_tension_n"] > 0.0  # taut throughout
    assert lim.tension_min_n <= rp.figures["plan"]["min_tension_n"]
    assert rp.figures["plan"]["max_tension_n"] <= lim.tension_max_n
    # the smooth plan rings less than the linear ramps and ends nearer the goal
    assert rp.figures["plan"]["residual_vibration_j"] < rp.figures["naive"]["residual_vibration_j"]
    assert rp.figures["plan"]["tip_error_m"] < 1e-3


def test_tension_limits_that_bind_are_enforced_by_the_second_stage():
    spec = dict(FAST, limits={"tension_min_n": 170.0, "tension_max_n": 235.0})
    out = jobs.run(jobs.parse("plan", spec))
    plan, figures = out.value.plan, out.value.replay.figures["plan"]
    assert [s["stage"] for s in plan.ipopt["stages"]] == ["motion", "tensions"]
    assert plan.status == "Solve_Succeeded"
    assert plan.tension_n.min() >= 170.0 - 1e-6 and plan.tension_n.max() <= 235.0 + 1e-6
    assert figures["min_tension_n"] >= 170.0 and figures["max_tension_n"] <= 235.0


def test_plan_document_is_an_input_everywhere(fast_outcome, small, tmp_path):
    paths = save_outcome(fast_outcome.value, tmp_path)
    doc = json.loads(paths["plan"].read_text())
    sched = InputSchedule.parse(plan_inputs(doc), small.topology.n_ropes)
    assert sched.drive == fast_outcome.value.plan.schedule.drive
    job = jobs.parse("simulation", {"preset": "small", "inputs": doc["inputs"], "t_end": 0.1})
    jobs.check(job)
    from ropearm.fmu.variables import variables

    names = {
        v.name for v in variables(small, fmi=2, internal_step_s=1e-3, method=0, has_implicit=False)
    }
    header = paths["fmu_inputs"].read_text().splitlines()[0].split(",")
    assert header[0] == "time" and set(header[1:]) <= names


def test_ipopt_failure_is_a_status_not_a_traceback(tmp_path):
    spec = dict(FAST, max_iter=1)
    out = jobs.run(jobs.parse("plan", spec))
    assert not out.ok and out.message == "IPOPT: Maximum_Iterations_Exceeded"
    assert out.summary["ipopt_status"] == "Maximum_Iterations_Exceeded"
    spec_file = tmp_path / "spec.json"
    spec_file.write_text(json.dumps(spec))
    run = subprocess.run(
        [
            sys.executable,
            "-m",
            "ropearm",
            "plan",
            str(spec_file),
            "--out",
            str(tmp_path / "p.json"),
            "--json",
            "--no-progress",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert run.returncode == 3 and "Traceback" not in run.stderr
    assert json.loads(run.stdout)["ipopt_status"] == "Maximum_Iterations_Exceeded"


def test_unreachable_goal_names_the_nearest_reachable_point(fns):
    with pytest.raises(ModelError) as err:
        jobs.run(jobs.parse("plan", dict(FAST, goal={"tip_position_m": [5.0, 0.0, 0.0]})))
    assert err.value.field == "goal.tip_position_m"
    assert "nearest reachable point" in err.value.reason
    text = err.value.reason.split("nearest reachable point is ")[1]
    near = np.array(json.loads(text.split(" m")[0]))
    away = float(text.split("(")[1].split(" m away")[0])
    goal = np.array([5.0, 0.0, 0.0])
    straight_tip = np.array(fns.tip(np.zeros(2 * fns.n_groups))).ravel()
    # a point of the workspace, nearer the goal than the straight arm's tip, as reported
    assert np.linalg.norm(near - goal) < np.linalg.norm(straight_tip - goal)
    assert abs(np.linalg.norm(near - goal) - away) < 1e-3


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"duration_s": -1.0}, "duration_s"),
        ({"duration_s": 5e-324}, "duration_s"),
        ({"goal": None}, "goal"),
        ({"goal": {"group_bending_rad": [[0.1, 0.0]]}}, "goal.group_bending_rad"),
        ({"goal": {"group_bending_rad": [[0.1, 0.0], [2.0, 0.0]]}}, "goal.group_bending_rad[1][0]"),
        ({"goal": {"tip_position_m": [0.1, 0.0]}}, "goal.tip_position_m"),
        ({"goal": {"tip_position_m": [0, 0, 1], "group_bending_rad": []}}, "goal"),
        ({"limits": {"tension_min_n": 300.0, "tension_max_n": 100.0}}, "limits.tension_max_n"),
        ({"intervals": 1}, "intervals"),
        ({"weights": {"jerk": -1.0}}, "weights.jerk"),
        ({"max_iter": 0}, "max_iter"),
    ],
)
def test_bad_specs_are_refused_naming_the_field(change, field):
    spec = {k: v for k, v in {**FAST, **change}.items() if v is not None}
    with pytest.raises(ModelError) as err:
        jobs.check(jobs.parse("plan", spec))
    assert err.value.field == field


def test_plan_size_is_bounded_before_anything_runs():
    with pytest.raises(ModelError) as err:
        jobs.check(
            jobs.parse("plan", dict(FAST, intervals=200)), jobs.JobLimits(max_plan_points=1000)
        )
    assert err.value.field == "intervals"


def test_goal_parsing_rejects_nonsense():
    with pytest.raises(ModelError):
        parse_goal({"tip_position_m": [float("nan"), 0, 1]}, 2)
    with pytest.raises(ModelError):
        parse_goal("up", 2)


@pytest.mark.slow
def test_paper_arm_tip_goal_replayed_on_the_elastic_model():
    """Paper arm, a tip goal 0.3 m off the straight axis, 10 s (issue 16): the replay ends
    within 1 cm of the goal and rings at least 5 x less than the naive ramps. The platform
    rotation is at best a few per cent below the naive schedule's: for this arm it is
    nearly a function of the final shape (docs/planning.md, "Why the platform still
    turns"), so the test asserts only that the plan does not turn it more."""
    spec = {"preset": "paper", "goal": {"tip_position_m": [0.3, 0.0, 2.35]}, "duration_s": 10.0}
    out = jobs.run(jobs.parse("plan", spec))
    plan, figures = out.value.plan, out.value.replay.figures
    assert out.ok and plan.status == "Solve_Succeeded"
    assert figures["plan"]["tip_error_m"] < 0.01
    assert 5.0 * figures["plan"]["residual_vibration_j"] < figures["naive"]["residual_vibration_j"]
    turn_plan = figures["plan"]["platform_attitude_change_rad"]
    assert turn_plan <= figures["naive"]["platform_attitude_change_rad"]
    lim = plan.limits
    assert lim.tension_min_n <= figures["plan"]["min_tension_n"]
    assert figures["plan"]["max_tension_n"] <= lim.tension_max_n


def test_fmu_driven_by_the_plan_files_follows_the_replay(fast_outcome, small, tmp_path):
    """The FMU importer's route: the elastic FMU with fmu_start_values.json and
    fmu_inputs.csv (fmpy, 1 ms communication steps, inputs interpolated linearly) ends
    where the plan's replay ends."""
    from fmpy import simulate_fmu
    from fmpy.util import read_csv

    from ropearm.fmu import build_fmu

    paths = save_outcome(fast_outcome.value, tmp_path)
    fmu = build_fmu(small, tmp_path / "arm.fmu", fmi=2)
    tip = [f"tip.position[{i}]" for i in range(3)]
    replay = fast_outcome.value.replay.plan
    res = simulate_fmu(
        str(fmu),
        stop_time=float(replay.times[-1]),
        step_size=1e-3,
        input=read_csv(str(paths["fmu_inputs"])),
        start_values=json.loads(paths["fmu_start_values"].read_text()),
        output=tip,
    )
    end = np.array([res[name][-1] for name in tip])
    # two RK4 integrations of the ringing arm at different steps (the FMU's 1/3 ms, the
    # replay's 0.9 x bound): they agree to a few micrometres of a 0.1 m move
    np.testing.assert_allclose(end, replay.output("tip_position")[-1], atol=2e-5)


def test_replay_steps_are_bounded():
    """2.3 s at the small arm's RK4 step (~0.4 ms) is ~5500 steps per replay."""
    with pytest.raises(ModelError) as err:
        jobs.run(jobs.parse("plan", FAST), limits=jobs.JobLimits(max_steps=1000))
    assert err.value.field == "duration_s" and "over the limit of 1000" in err.value.reason
