"""``/v1/plans`` end to end: a real server with a token, plan jobs submitted, polled and their
files downloaded (plan document, replays, FMU input file), the failure cases (a bad field,
IPOPT not converging, a goal out of reach) and the progress the job process reports. Every
response of the server's client is checked against the OpenAPI document."""

from __future__ import annotations

import io
import math
import time

import httpx
import numpy as np
import pytest
from helpers_service import server, wait_for
from ropearm.service.runner import StoreProgress, plan_dir
from ropearm.service.store import JobStore
from ropearm.service.views import plan_view

import ropearm
from ropearm import jobs

TOKEN = "plans-token"
ZERO_ID = "00000000-0000-0000-0000-000000000000"
#: about 1-2 s with its replay on the small preset
FAST = dict(jobs.QUICK_PLAN)
#: many IPOPT iterations of a fraction of a second each: running for a minute or more
SLOW = {
    "preset": "small",
    "goal": {"tip_position_m": [0.2, 0, 0.85]},
    "duration_s": 5,
    "intervals": 60,
    "settle_s": 0,
    "replay": False,
}
FIGURES = {
    "tip_error_m",
    "platform_attitude_change_rad",
    "residual_vibration_j",
    "min_tension_n",
    "max_tension_n",
}


@pytest.fixture(scope="module")
def live(tmp_path_factory):
    data = tmp_path_factory.mktemp("plans-data")
    with server(data, token=TOKEN, workers=2) as (client, _):
        yield client, data


@pytest.fixture
def api(live):
    """The module server's token client; the test fails if a response broke the document."""
    client, _ = live
    yield client
    if client.contract is not None:
        found = list(dict.fromkeys(client.contract.violations))
        client.contract.violations.clear()
        assert not found, "responses break the OpenAPI contract:\n" + "\n".join(found)


def submit(api, spec: dict) -> dict:
    r = api.post("/v1/plans", json=spec)
    assert r.status_code == 202, r.text
    job = r.json()
    assert r.headers["location"] == job["url"]
    assert job["url"].endswith(f"/v1/plans/{job['id']}") and job["kind"] == "plan"
    return job


def finished(api, job_id: str, timeout: float = 300.0) -> dict:
    return wait_for(api, job_id, timeout=timeout, collection="plans")


def finite(x) -> bool:
    return isinstance(x, int | float) and math.isfinite(x)


def test_a_plan_runs_and_its_files_download(api, live):
    _, data = live
    job = submit(api, FAST)
    assert job["status"] in ("queued", "running") and job["summary"] is None
    done = finished(api, job["id"])
    assert done["status"] == "succeeded", done
    assert done["error"] is None and done["progress"] == 1.0
    # the progress the job process reported: the last stage and IPOPT's last iteration
    assert done["stage"] == "replay"
    assert isinstance(done["iteration"], int) and done["iteration"] >= 1
    assert finite(done["objective"]) and finite(done["constraint_violation"])
    summary = done["summary"]
    assert summary["ipopt_status"] == "Solve_Succeeded"
    assert summary["iterations"] >= 1 and summary["solve_s"] > 0 and finite(summary["objective"])
    assert set(summary["limit_violations"]) == {"tension", "motor_speed", "motor_accel"}
    for which in ("plan", "naive"):
        assert set(summary[which]) >= FIGURES, summary[which]
        assert all(finite(summary[which][k]) for k in FIGURES), summary[which]
        assert 0 < summary[which]["min_tension_n"] <= summary[which]["max_tension_n"]
    jid = job["id"]
    folder = plan_dir(data, jid)  # the layout the viewer reads

    doc = api.get(f"/v1/plans/{jid}/plan.json")
    assert doc.status_code == 200 and "attachment" in doc.headers["content-disposition"]
    plan = doc.json()
    assert plan["kind"] == "ropearm-plan" and plan["ipopt"]["status"] == "Solve_Succeeded"
    assert plan["duration_s"] == FAST["duration_s"] and plan["goal"] == FAST["goal"]
    assert plan["replay"]["plan"]["tip_error_m"] == summary["plan"]["tip_error_m"]
    # the plan's inputs are a simulation's inputs: accepted, and they run
    sim = api.post(
        "/v1/simulations",
        json={"preset": "small", "inputs": plan["inputs"], "t_end": 0.01, "dt": 1e-4},
    )
    assert sim.status_code == 202, sim.text
    assert wait_for(api, sim.json()["id"])["status"] == "succeeded"

    for which in ("plan", "naive"):
        url = f"/v1/plans/{jid}/replay/{which}"
        npz = api.get(url, params={"format": "npz"})
        assert npz.status_code == 200 and "attachment" in npz.headers["content-disposition"]
        assert npz.content == (folder / f"replay_{which}.npz").read_bytes()
        arrays = np.load(io.BytesIO(npz.content))
        times = arrays["times"]
        # the replay covers the manoeuvre and the settling time
        assert times[0] == 0.0 and times[-1] == pytest.approx(1.2, abs=1e-9)
        body = api.get(url).json()
        assert body["times_s"] == times.tolist()
        assert body["summary"]["sim_time_s"] == pytest.approx(1.2, abs=1e-9)
        csv = api.get(url, headers={"Accept": "text/csv"})
        assert csv.headers["content-type"].startswith("text/csv")
        assert csv.text.startswith("time_s,")
        assert len(csv.text.strip().splitlines()) == 1 + times.size
        half = api.get(url, params={"format": "npz", "decimation": 2})
        assert np.array_equal(np.load(io.BytesIO(half.content))["times"], times[::2])
    res = ropearm.SimulationResult.load(folder / "replay_naive.npz")
    assert res.times.size > 1

    table = api.get(f"/v1/plans/{jid}/fmu_inputs.csv")
    assert table.status_code == 200 and table.headers["content-type"].startswith("text/csv")
    assert "attachment" in table.headers["content-disposition"]
    lines = table.text.strip().splitlines()
    header = lines[0].split(",")
    n_ropes = len(ropearm.preset("small").driving_ropes)
    assert header == ["time", *[f"rope[{r}].l_drive" for r in range(n_ropes)]]
    rows = np.array([[float(v) for v in line.split(",")] for line in lines[1:]])
    assert rows.shape[1] == 1 + n_ropes and rows[0, 0] == 0.0
    assert rows[-1, 0] == pytest.approx(FAST["duration_s"]) and np.all(np.diff(rows[:, 0]) > 0)
    refused = api.get(f"/v1/plans/{jid}/fmu_inputs.csv", headers={"Accept": "text/html"})
    assert refused.status_code == 406

    listing = api.get("/v1/plans", params={"status": "succeeded"}).json()
    assert jid in [j["id"] for j in listing["items"]]
    assert all(j["kind"] == "plan" for j in listing["items"])
    assert jid not in [j["id"] for j in api.get("/v1/simulations").json()["items"]]
    bad_which = api.get(f"/v1/plans/{jid}/replay/other")
    assert bad_which.status_code == 422 and bad_which.json()["errors"][0]["loc"] == [
        "path",
        "which",
    ]
    # the plan is not a simulation: the other collections do not know its id
    assert api.get(f"/v1/simulations/{jid}").status_code == 404

    gone = api.delete(f"/v1/plans/{jid}")
    assert gone.status_code == 200 and gone.json()["id"] == jid
    assert api.get(f"/v1/plans/{jid}").status_code == 404
    assert api.get(f"/v1/plans/{jid}/plan.json").status_code == 404
    assert not folder.exists()


BAD = [
    ({**FAST, "duration_s": -1}, "duration_s"),
    ({k: v for k, v in FAST.items() if k != "goal"}, "goal"),
    ({**FAST, "goal": {"group_bending_rad": [[0.1, 0]]}}, "goal.group_bending_rad"),
    ({**FAST, "goal": {"group_bending_rad": [[0.1, 0], [0.1]]}}, "goal.group_bending_rad[1]"),
    ({**FAST, "goal": {"elbow": [1, 2]}}, "goal.elbow"),
    ({**FAST, "intervals": 1}, "intervals"),
    ({**FAST, "weights": {"jerk": -1}}, "weights.jerk"),
    ({**FAST, "preset": "huge"}, "preset"),
    ({**FAST, "colour": "red"}, "colour"),
]


def test_a_bad_spec_is_422_naming_the_field_and_nothing_is_queued(api):
    before = api.get("/v1/plans").json()["total"]
    for spec, field in BAD:
        r = api.post("/v1/plans", json=spec)
        assert r.status_code == 422, (spec, r.text)
        assert r.headers["content-type"].startswith("application/problem+json")
        assert r.json()["field"] == field, (field, r.text)
    assert api.get("/v1/plans").json()["total"] == before


def test_ipopt_that_does_not_converge_fails_the_job_with_its_status(api):
    job = submit(api, {**FAST, "max_iter": 1})
    done = finished(api, job["id"])
    assert done["status"] == "failed", done
    assert done["error"] == "IPOPT: Maximum_Iterations_Exceeded"
    assert "Traceback" not in done["error"]
    summary = done["summary"]
    assert summary["ipopt_status"] == "Maximum_Iterations_Exceeded"
    assert summary["iterations"] == 1 and summary["plan"] is None and summary["naive"] is None
    assert done["stage"] == "plan" and done["iteration"] == 1
    assert done["progress"] == 1.0  # 1 of max_iter 1
    # the unconverged plan stays readable (it says so); there is no replay
    doc = api.get(f"/v1/plans/{job['id']}/plan.json")
    assert doc.status_code == 200 and doc.json()["ipopt"]["success"] is False
    assert "replay" not in doc.json()
    replay = api.get(f"/v1/plans/{job['id']}/replay/plan")
    assert replay.status_code == 409 and "IPOPT" in replay.json()["detail"]


def test_a_plan_without_replay_has_no_replay_files(api):
    job = submit(api, {**FAST, "replay": False})
    done = finished(api, job["id"])
    assert done["status"] == "succeeded", done
    assert done["stage"] == "plan" and done["summary"]["ipopt_status"] == "Solve_Succeeded"
    assert done["summary"]["plan"] is None and done["summary"]["naive"] is None
    assert "replay" not in api.get(f"/v1/plans/{job['id']}/plan.json").json()
    assert api.get(f"/v1/plans/{job['id']}/fmu_inputs.csv").status_code == 200
    for which in ("plan", "naive"):
        r = api.get(f"/v1/plans/{job['id']}/replay/{which}")
        assert r.status_code == 409 and "replay: false" in r.json()["detail"], r.text


def test_a_goal_out_of_reach_fails_naming_the_field_and_the_nearest_point(api):
    job = submit(api, {**FAST, "goal": {"tip_position_m": [5, 0, 0]}})
    done = finished(api, job["id"])
    assert done["status"] == "failed", done
    assert done["error"].startswith("goal.tip_position_m: "), done["error"]
    assert "nearest reachable" in done["error"] and "Traceback" not in done["error"]
    assert done["summary"] is None and done["iteration"] is None
    for path in ("plan.json", "replay/plan", "fmu_inputs.csv"):
        r = api.get(f"/v1/plans/{job['id']}/{path}")
        assert r.status_code == 409 and "goal.tip_position_m" in r.json()["detail"], r.text


def test_a_running_plan_reports_its_iterations_and_can_be_cancelled(api):
    job = submit(api, SLOW)
    jid = job["id"]
    try:
        deadline = time.monotonic() + 240
        while True:
            view = api.get(f"/v1/plans/{jid}").json()
            assert view["status"] in ("queued", "running"), view
            if view["status"] == "running" and (view["iteration"] or 0) >= 2:
                break
            assert time.monotonic() < deadline, f"no IPOPT iteration reported: {view}"
            time.sleep(0.05)
        assert view["stage"] == "plan" and view["summary"] is None
        assert view["progress"] == pytest.approx(view["iteration"] / 500)
        assert finite(view["objective"]) and view["constraint_violation"] >= 0
        assert api.get(f"/v1/plans/{jid}/plan.json").status_code == 409  # not yet
        later = wait_until_iteration(api, jid, view["iteration"] + 1)
        assert later["iteration"] > view["iteration"]
    finally:
        cancelled = api.delete(f"/v1/plans/{jid}")
    assert cancelled.status_code == 200 and cancelled.json()["status"] == "cancelled"
    assert api.get(f"/v1/plans/{jid}").json()["status"] == "cancelled"
    assert api.delete(f"/v1/plans/{jid}").status_code == 200  # deletes it


def wait_until_iteration(api, job_id: str, iteration: int, timeout: float = 120.0) -> dict:
    deadline = time.monotonic() + timeout
    while True:
        view = api.get(f"/v1/plans/{job_id}").json()
        if view["status"] != "running" or (view["iteration"] or 0) >= iteration:
            return view
        assert time.monotonic() < deadline, view
        time.sleep(0.05)


def test_without_the_token_every_plan_route_is_401(api):
    anonymous = httpx.Client(base_url=api.base_url, timeout=30.0)
    if api.contract is not None:
        api.contract.attach(anonymous)
    with anonymous:
        for method, path in (
            ("POST", "/v1/plans"),
            ("GET", "/v1/plans"),
            ("GET", f"/v1/plans/{ZERO_ID}"),
            ("DELETE", f"/v1/plans/{ZERO_ID}"),
            ("GET", f"/v1/plans/{ZERO_ID}/plan.json"),
            ("GET", f"/v1/plans/{ZERO_ID}/replay/plan"),
            ("GET", f"/v1/plans/{ZERO_ID}/fmu_inputs.csv"),
        ):
            r = anonymous.request(method, path, json=FAST if method == "POST" else None)
            assert r.status_code == 401, (method, path, r.text)
            assert r.headers["www-authenticate"].lower().startswith("bearer")
        wrong = anonymous.get("/v1/plans", headers={"Authorization": "Bearer wrong"})
        assert wrong.status_code == 401
    assert api.get("/v1/plans").status_code == 200
    for path in ("", "/plan.json", "/replay/naive", "/fmu_inputs.csv"):
        assert api.get(f"/v1/plans/{ZERO_ID}{path}").status_code == 404
    assert api.get("/v1/plans/not-a-uuid").status_code == 404


def test_store_progress_of_a_plan_job(tmp_path):
    """What the job process writes of a plan's progress: each new stage at once, the
    iterations at most every 0.2 s, the last one on flush; the view reads it back."""
    store = JobStore(tmp_path)
    row, _ = store.create("plan", FAST, 0.0)
    store.set_status(row["id"], "running")
    progress = StoreProgress(store, row["id"], "plan")

    def view() -> dict:
        return plan_view(store.get(row["id"]), "http://h/")

    assert view()["stage"] is None and view()["iteration"] is None
    progress("build: codegen", 0.5, None)
    assert view()["stage"] == "build" and view()["progress"] == 0.5
    progress("plan: iteration 0, objective 0, violation 1.74e+00", 0.0, 0.0)
    got = view()
    assert (got["stage"], got["iteration"], got["objective"]) == ("plan", 0, 0.0)
    assert got["constraint_violation"] == 1.74 and got["progress"] == 0.0
    progress("plan: iteration 1, objective 0.298543, violation 8.21e-06", 0.002, 1.0)
    progress("plan: iteration 2, objective 0.2985, violation nan", 0.004, 2.0)
    assert view()["iteration"] == 0  # held back (0.2 s)
    progress.flush()
    got = view()
    assert got["iteration"] == 2 and got["objective"] == 0.2985
    assert got["constraint_violation"] is None and got["progress"] == 0.004
    progress("replay", 0.25, None)
    got = view()  # the replay keeps the last iteration's figures
    assert (got["stage"], got["iteration"], got["progress"]) == ("replay", 2, 0.25)
    # the other kinds ignore a plan's stages, as before
    other, _ = store.create("simulation", {}, 1.0)
    store.set_status(other["id"], "running")
    sim = StoreProgress(store, other["id"], "simulation")
    sim("build: codegen", 0.5, None)
    sim("plan: iteration 3, objective 1, violation 0", 0.5, 3.0)
    sim("simulate", 0.25, 0.25)
    row = store.get(other["id"])
    assert (row["progress"], row["sim_time"], row["detail"]) == (0.25, 0.25, None)
