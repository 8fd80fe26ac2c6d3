"""The HTTP service end to end: a real uvicorn process on a free loopback port."""

from __future__ import annotations

import io
import json
import os
import signal
import subprocess
import sys
import time

import httpx
import numpy as np
import pytest
from helpers_http_load import concurrent_gets
from helpers_service import free_port, server, wait_for

import ropearm
from ropearm.sim.state import EXAMPLE1_STATE

EXAMPLE1 = {"preset": "small", "t_end": 0.05, "dt": 1e-4, "decimation": 5}


def test_example1_end_to_end_equals_the_library(tmp_path):
    with server(tmp_path) as (client, _):
        r = client.post("/v1/simulations", json=EXAMPLE1)
        assert r.status_code == 202
        job = wait_for(client, r.json()["id"])
        assert job["status"] == "succeeded", job
        assert job["progress"] == 1.0
        jid = job["id"]
        data = client.get(f"/v1/simulations/{jid}/result").json()
        npz = np.load(
            io.BytesIO(
                client.get(f"/v1/simulations/{jid}/result", params={"format": "npz"}).content
            )
        )
        csv = client.get(
            f"/v1/simulations/{jid}/result", headers={"Accept": "text/csv"}
        ).text.splitlines()
        listing = client.get("/v1/simulations", params={"status": "succeeded"}).json()
    model = ropearm.Model(ropearm.preset("small"))
    ref = ropearm.simulate(
        model, ropearm.initial_state(model, EXAMPLE1_STATE), t_end=0.05, dt=1e-4, decimation=5
    )
    assert np.array_equal(npz["states"], ref.states)
    assert np.allclose(
        np.array(data["outputs"]["tip_position"]), ref.output("tip_position"), rtol=0, atol=1e-15
    )
    assert len(csv) == 1 + ref.times.size and csv[0].startswith("time_s,")
    assert listing["total"] == 1 and listing["items"][0]["id"] == jid


BAD = [
    ({**EXAMPLE1, "dt": -1.0}, 422, "dt"),
    ({**EXAMPLE1, "preset": "huge"}, 422, "preset"),
    ({**EXAMPLE1, "t_end": 1e6}, 422, "t_end"),
    ({**EXAMPLE1, "variant": "floppy"}, 422, "variant"),
    ({**EXAMPLE1, "inputs": {"l_drive": [0.0]}}, 422, "inputs.l_drive"),
    ({**EXAMPLE1, "colour": "red"}, 422, "colour"),
]


def error_field(r: httpx.Response) -> str:
    """The field path an error response names: the project's ``field``, or the first
    pydantic error's ``loc`` without ``body`` (and without a union member's type name)."""
    body = r.json()
    if "field" in body:
        return body["field"]
    loc = [str(p) for p in body["detail"][0]["loc"][1:]]
    return ".".join(p for p in loc if p not in ("float", "int", "literal['auto']"))


def test_bad_input_gets_4xx_naming_the_field(tmp_path):
    model = ropearm.preset("small").to_dict()
    model["groups"][0]["links"][1]["mass_kg"] = float("nan")
    with server(tmp_path) as (client, _):
        for body, status, field in BAD:
            r = client.post("/v1/simulations", json=body)
            assert r.status_code == status, (body, r.text)
            assert error_field(r) == field, (field, r.text)
        r = client.post(
            "/v1/simulations",
            content=json.dumps({"model": model, "t_end": 0.01}),
            headers={"Content-Type": "application/json"},
        )
        assert r.status_code == 422 and "groups.0.links.1.mass_kg" in r.text.replace(
            "[", "."
        ).replace("]", "")
        r = client.post(
            "/v1/simulations", content=b"{not json", headers={"Content-Type": "application/json"}
        )
        assert r.status_code == 400  # unreadable, documented as such
        assert r.headers["content-type"] == "application/problem+json"
        assert r.json()["status"] == 400 and r.json()["errors"] == []
        r = client.post(
            "/v1/simulations",
            content=b"x" * 3_000_000,
            headers={"Content-Type": "application/json"},
        )
        assert r.status_code == 413
        assert client.get("/v1/simulations/not-a-uuid").status_code == 404
        assert client.get("/v1/simulations/00000000-0000-0000-0000-000000000000").status_code == 404


def test_idempotency_key_returns_the_same_job(tmp_path):
    with server(tmp_path) as (client, _):
        a = client.post("/v1/simulations", json=EXAMPLE1, headers={"Idempotency-Key": "k1"})
        b = client.post("/v1/simulations", json=EXAMPLE1, headers={"Idempotency-Key": "k1"})
        assert a.status_code == 202 and b.status_code == 200
        assert a.json()["id"] == b.json()["id"]


LONG = {"preset": "small", "t_end": 200.0, "dt": 1e-4, "decimation": 1000}


def test_cancel_kills_the_job_and_frees_the_worker(tmp_path):
    """The DELETE answers once the job process is gone (its view says cancelled, its
    partial result is removed), and the freed slot runs the next job."""
    with server(tmp_path, workers=1, extra_env={"ROPEARM_SNAPSHOT_S": "0"}) as (client, _):
        jid = client.post("/v1/simulations", json=LONG).json()["id"]
        partial = tmp_path / "results" / f"{jid}.partial.npz"
        deadline = time.monotonic() + 120
        while not partial.exists():  # running, and writing its samples so far
            assert time.monotonic() < deadline
            time.sleep(0.05)
        r = client.delete(f"/v1/simulations/{jid}")
        assert r.status_code == 200 and r.json()["status"] == "cancelled"
        assert not partial.exists()
        nxt = client.post("/v1/simulations", json=EXAMPLE1).json()["id"]
        assert wait_for(client, nxt)["status"] == "succeeded"  # the slot was freed
        assert client.get(f"/v1/simulations/{jid}").json()["status"] == "cancelled"


def test_a_running_job_writes_prefixes_of_its_final_result(tmp_path):
    """What a viewer plays of a running job: a partial result, rewritten atomically, whose
    samples grow and are, sample for sample, the first samples of the finished run."""
    run = {"preset": "small", "t_end": 20.0, "dt": 1e-4, "decimation": 100}
    with server(tmp_path, workers=1, extra_env={"ROPEARM_SNAPSHOT_S": "0"}) as (client, _):
        jid = client.post("/v1/simulations", json=run).json()["id"]
        partial = tmp_path / "results" / f"{jid}.partial.npz"
        deadline = time.monotonic() + 300
        seen: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        while client.get(f"/v1/simulations/{jid}").json()["status"] in ("queued", "running"):
            assert time.monotonic() < deadline, "the job did not finish"
            try:
                part = ropearm.SimulationResult.load(partial)
            except (FileNotFoundError, OSError):  # not there yet, or replaced meanwhile
                time.sleep(0.02)
                continue
            assert part.metadata["partial"] is True
            seen[part.times.size] = (part.times, part.states)
        final = ropearm.SimulationResult.load(tmp_path / "results" / f"{jid}.npz")
    assert len(seen) >= 2, "fewer than two partial results were seen"
    for n, (times, states) in seen.items():
        assert n <= final.times.size
        assert np.array_equal(times, final.times[:n]) and np.array_equal(states, final.states[:n])


@pytest.mark.parametrize(
    ("name", "value"),
    [("ROPEARM_WORKERS", "abc"), ("ROPEARM_MAX_QUEUE", "0"), ("ROPEARM_SNAPSHOT_S", "nan")],
)
def test_a_bad_setting_refuses_to_start_naming_the_variable(tmp_path, name, value):
    env = dict(os.environ, ROPEARM_DATA_DIR=str(tmp_path), **{name: value})
    proc = subprocess.run(
        [sys.executable, "-m", "ropearm.service", "--no-viewer", "--port", str(free_port())],
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 2
    assert proc.stderr.startswith(f"ropearm serve: error: {name}: must be"), proc.stderr


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_serve_runs_the_viewer_beside_the_api_and_stops_cleanly(tmp_path, sig):
    """`ropearm serve`: the viewer's page on its own loopback port (tests/test_web.py
    drives it in a browser); SIGTERM or SIGINT ends both, exit status 0, no traceback."""
    viewer_port = free_port()
    with server(tmp_path, workers=1, viewer_port=viewer_port) as (client, proc):
        assert client.get("/v1/presets").status_code == 200
        page = httpx.get(f"http://127.0.0.1:{viewer_port}/", timeout=10.0)
        assert page.status_code == 200 and "<html" in page.text.lower()
        os.killpg(proc.pid, sig)
        assert proc.wait(timeout=20) == 0
        assert "Traceback" not in proc.stderr.read().decode()


def test_restart_after_sigkill_keeps_results(tmp_path):
    with server(tmp_path, workers=1) as (client, proc):
        done = client.post("/v1/simulations", json=EXAMPLE1).json()["id"]
        wait_for(client, done)
        before = client.get(f"/v1/simulations/{done}/result", params={"format": "npz"}).content
        running = client.post("/v1/simulations", json=LONG).json()["id"]
        wait_for(client, running, states=("running",))
        queued = client.post("/v1/simulations", json=EXAMPLE1).json()["id"]
        os.killpg(proc.pid, signal.SIGKILL)  # the server and its job processes
        proc.wait(timeout=10)
    with server(tmp_path, workers=1) as (client, _):
        job = client.get(f"/v1/simulations/{running}").json()
        assert job["status"] == "failed" and job["error"] == "interrupted by restart"
        assert wait_for(client, queued)["status"] == "succeeded"  # re-queued and run
        after = client.get(f"/v1/simulations/{done}/result", params={"format": "npz"}).content
        assert after == before


def test_token_and_binding(tmp_path):
    with server(tmp_path, token="s3cret") as (client, _):
        base = str(client.base_url)
        assert httpx.get(f"{base}/healthz").status_code == 200
        for method, path in (
            ("GET", "/v1/presets"),
            ("GET", "/v1/simulations"),
            ("POST", "/v1/simulations"),
            ("POST", "/v1/modal"),
        ):
            assert httpx.request(method, base + path, json={}).status_code == 401
            assert (
                httpx.request(
                    method, base + path, json={}, headers={"Authorization": "Bearer wrong"}
                ).status_code
                == 401
            )
        assert client.get("/v1/presets").status_code == 200
    # a free port and a data directory of the test's own, so that a regressed refusal
    # could neither take a port the user needs nor write into the checkout
    env = dict(os.environ, ROPEARM_DATA_DIR=str(tmp_path / "refused"))
    env.pop("ROPEARM_API_TOKEN", None)
    api_port = free_port()
    proc = subprocess.run(
        [
            sys.executable,
            *("-m", "ropearm.service", "--host", "0.0.0.0", "--port", str(api_port)),
            *("--viewer-port", str(free_port(avoid=(api_port,)))),
        ],
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 2 and "refusing" in proc.stderr
    assert not (tmp_path / "refused").exists()  # refused before anything was made


def test_analyses_and_presets(tmp_path):
    with server(tmp_path) as (client, _):
        modal = client.post("/v1/modal", json={"preset": "small"}).json()
        st = client.post("/v1/stability", json={"preset": "small"}).json()
        rc = client.post("/v1/modal", json={"preset": "small", "variant": "rigid-connecting"})
        rc = rc.json()
        # the same analysis as the library's, to round-off (same code, another process)
        from ropearm.modal import modal_analysis
        from ropearm.stability import stability_analysis

        model = ropearm.Model(ropearm.preset("small"))
        ref = modal_analysis(model)
        np.testing.assert_allclose(
            modal["frequencies_hz"], ref.frequencies_hz, rtol=1e-12, atol=1e-9
        )
        assert modal["n_rigid_body_modes"] == ref.n_rigid_body_modes == 6
        ref_rc = modal_analysis(model, variant="rigid-connecting")
        assert rc["reduced"]["f_max_hz"] == pytest.approx(ref_rc.reduced.f_max_hz, rel=1e-12)
        lin = client.post("/v1/linearize", json={"preset": "small", "variant": "rigid"}).json()
        ref_lin = ropearm.linearize(
            ropearm.Model(ropearm.preset("small"), variant="rigid"),
            outputs=("group_bending", "group_bending_rate", "tip_position"),
        )
        np.testing.assert_allclose(lin["state_space"]["A"], ref_lin.A, rtol=1e-12, atol=1e-12)
        assert lin["state_space"]["state_names"] == list(ref_lin.state_names)
        assert lin["n_unstable"] == 4
        ref_st = stability_analysis(model)
        assert st["beta_imag"] == pytest.approx(2 * np.sqrt(2), rel=1e-12)
        assert st["predicted_dt_max_s"] == pytest.approx(ref_st.predicted_dt_max_s, rel=1e-12)
        names = [p["name"] for p in client.get("/v1/presets").json()["presets"]]
        assert "paper" in names
        assert client.get("/v1/presets/small").json()["name"] == "small"
        assert client.get("/v1/presets/none").status_code == 404


def _count(client, status: str) -> int:
    return client.get("/v1/simulations", params={"status": status}).json()["total"]


def test_load_status_requests_while_jobs_run(tmp_path):
    """8 jobs queued on 2 workers and 200 status requests in flight at once (5 rounds, one
    keep-alive connection each): no error, and the 99th percentile latency below a generous
    0.5 s (the load generator shares the 2 cores; benchmarks/bench_service.py reports the
    figure, about 40 ms)."""
    with server(tmp_path, workers=2) as (client, _):
        ids = [
            client.post("/v1/simulations", json={**EXAMPLE1, "t_end": 0.5}).json()["id"]
            for _ in range(8)
        ]
        paths = [f"/v1/simulations/{jid}" for jid in ids]
        deadline = time.monotonic() + 60
        while _count(client, "running") == 0:  # the load must meet running jobs
            assert time.monotonic() < deadline
            time.sleep(0.05)
        t0 = time.time()
        results = concurrent_gets(str(client.base_url), paths, 200, rounds=5)
        t1 = time.time()
        assert len(results) == 1000
        assert all(code == 200 for code, _ in results)
        p99 = float(np.percentile([dt for _, dt in results], 99))
        assert p99 <= 0.5
        jobs = [wait_for(client, jid) for jid in ids]
        assert all(j["status"] == "succeeded" for j in jobs)
        # the load met running jobs: some job ran during the whole burst or a part of it
        assert any(j["started"] < t1 and j["finished"] > t0 for j in jobs)


def test_schemathesis_finds_no_server_error_or_schema_violation(tmp_path):
    """Property-based requests generated from the OpenAPI document (schemathesis): no 5xx,
    every status code and content type documented, every response matches its schema and
    carries the headers documented for it.
    The FMU route is left out (each case would build an FMU); a fixed seed keeps CI
    reproducible."""
    limits = {"ROPEARM_MAX_STEPS": "20000", "ROPEARM_MAX_QUEUE": "1000"}
    with server(tmp_path, workers=1, extra_env=limits) as (client, _):
        proc = subprocess.run(
            [
                sys.executable,  # schemathesis of the test's own interpreter, whatever PATH is
                *("-m", "schemathesis.cli", "run"),
                f"{client.base_url}/openapi.json",
                "--max-examples",
                "25",
                "--exclude-path",
                "/v1/fmus",
                "--seed",
                "20261213",
                "--request-timeout",
                "60",
                "--checks",
                "not_a_server_error,response_schema_conformance,"
                "status_code_conformance,content_type_conformance,"
                "response_headers_conformance",
            ],
            capture_output=True,
            text=True,
            timeout=900,
            cwd=tmp_path,  # its cache of found failures stays out of the checkout
        )
    assert proc.returncode == 0, proc.stdout[-5000:]


SWEEP = {
    "name": "service-modal",
    "job": {"kind": "modal", "preset": "small"},
    "parameters": [
        {"path": "kc_scale", "values": [0.5, 1.0, 2.0]},
        {"path": "driving_ropes[*].youngs_modulus_pa", "values": [1e11, 2e11]},
    ],
    "figures": ["f_max_hz"],
}


def test_sweep_job_gives_the_table_of_the_library_run(tmp_path):
    """POST /v1/sweeps: validated before it is queued, run on a local Dask cluster, and its
    table equal to the same sweep run serially by the library (same code, same inputs:
    rel 1e-12)."""
    from ropearm.sweep import run_sweep

    env = {"ROPEARM_SWEEP_WORKERS": "1"}
    with server(tmp_path / "data", workers=1, extra_env=env) as (client, _):
        bad = client.post(
            "/v1/sweeps", json={**SWEEP, "parameters": [{"path": "no_such", "values": [1]}]}
        )
        assert bad.status_code == 422 and bad.json()["field"].startswith("parameters[0]")
        r = client.post("/v1/sweeps", json=SWEEP)
        assert r.status_code == 202, r.text
        job = r.json()
        assert job["tasks_total"] == 6 and r.headers["location"].endswith(f"/v1/sweeps/{job['id']}")
        assert client.get(f"/v1/simulations/{job['id']}").status_code == 404
        done = wait_for(client, job["id"], collection="sweeps", timeout=300)
        assert done["status"] == "succeeded", done
        assert done["tasks_done"] == 6 and done["progress"] == 1.0
        rows = client.get(f"/v1/sweeps/{job['id']}/result").json()["rows"]
        text = client.get(f"/v1/sweeps/{job['id']}/result", params={"format": "csv"}).text
        assert len(text.strip().splitlines()) == 1 + 6
        parquet = client.get(
            f"/v1/sweeps/{job['id']}/result", headers={"Accept": "application/vnd.apache.parquet"}
        )
        import pyarrow.parquet as pq

        assert pq.read_table(io.BytesIO(parquet.content)).num_rows == 6
        listed = client.get("/v1/sweeps").json()
        assert [s["id"] for s in listed["items"]] == [job["id"]]
    ref = run_sweep(SWEEP, tmp_path / "serial", scheduler="serial").rows()
    assert [r["status"] for r in rows] == ["succeeded"] * 6, rows
    by_id = {r["task_id"]: r for r in ref}
    for row in rows:
        assert row["f_max_hz"] == pytest.approx(by_id[row["task_id"]]["f_max_hz"], rel=1e-12)


def _processes_with_data_dir(data_dir) -> list[int]:
    import psutil

    found = []
    for p in psutil.process_iter():
        try:
            if p.environ().get("ROPEARM_DATA_DIR") == str(data_dir) and p.status() != "zombie":
                found.append(p.pid)
        except (psutil.Error, OSError):
            continue
    return found


def test_a_sweep_running_at_a_crash_resumes_after_the_restart(tmp_path):
    """SIGKILL the server while a sweep runs: its job process dies with it (nothing keeps
    writing), the next start queues the sweep again and it resumes from its journal: every
    row arrives, and no task that had finished runs again (journal lines == tasks)."""
    spec = {
        "name": "crash",
        "job": {"kind": "stability", "preset": "small", "measure": True, "t_end": 0.2},
        "parameters": [
            {
                "path": "driving_ropes[*].youngs_modulus_pa",
                "apply": "scale",
                "linspace": [0.5, 2.0, 10],
            }
        ],
        "figures": ["measured_dt_max_s"],
        "batch_size": 1,
    }
    env = {"ROPEARM_SWEEP_WORKERS": "1"}
    with server(tmp_path, workers=1, extra_env=env) as (client, proc):
        r = client.post("/v1/sweeps", json=spec)
        assert r.status_code == 202, r.text
        sid = r.json()["id"]
        deadline = time.monotonic() + 120
        while client.get(f"/v1/sweeps/{sid}").json()["tasks_done"] < 2:
            assert time.monotonic() < deadline, "the sweep did not get going"
            time.sleep(0.05)
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
    deadline = time.monotonic() + 20
    while left := _processes_with_data_dir(tmp_path):  # the job and its Dask workers end
        assert time.monotonic() < deadline, f"still running after the crash: {left}"
        time.sleep(0.05)
    journal = tmp_path / "sweeps" / sid / "journal.jsonl"
    lines = len(journal.read_text().splitlines())
    assert 2 <= lines < 10
    with server(tmp_path, workers=1, extra_env=env) as (client, _):
        done = wait_for(client, sid, collection="sweeps", timeout=300)
        assert done["status"] == "succeeded", done
        assert done["summary"]["resumed"] == lines and done["summary"]["executed"] == 10 - lines
        rows = client.get(f"/v1/sweeps/{sid}/result").json()["rows"]
    assert [r["status"] for r in rows] == ["succeeded"] * 10
    assert len(journal.read_text().splitlines()) == 10


def test_obstacles_in_the_model_run_and_are_reported(tmp_path):
    """A model with obstacles runs as the library runs it, its summary has the contact
    figures; a bad obstacle is a 422 naming the field; one overlapping the start fails the
    job with the obstacle named, before a step is taken (the overlap is a property of the
    run's initial state, known only where the model is built)."""
    model = ropearm.preset("small").to_dict()
    wall = {"name": "wall", "shape": "halfspace", "position_m": [0, 0, 0.9805],
            "quaternion_wxyz": [0, 1, 0, 0]}  # fmt: skip
    model["environment"] = {"obstacles": [wall]}
    body = {"model": model, "t_end": 0.02, "dt": 1e-4, "decimation": 1,
            "inputs": {"tip_force": [0, 0, 5.0]}}  # fmt: skip
    with server(tmp_path) as (client, _):
        r = client.post("/v1/simulations", json=body)
        assert r.status_code == 202, r.text
        job = wait_for(client, r.json()["id"])
        assert job["status"] == "succeeded", job
        data = client.get(f"/v1/simulations/{job['id']}/result").json()
        bad = {**wall, "quaternion_wxyz": [1, 1, 0, 0]}
        r_bad = client.post(
            "/v1/simulations",
            json={**body, "model": {**model, "environment": {"obstacles": [bad]}}},
        )
        deep = {**wall, "position_m": [0, 0, 0.97]}
        r_deep = client.post(
            "/v1/simulations",
            json={**body, "model": {**model, "environment": {"obstacles": [deep]}}},
        )
        assert r_deep.status_code == 202, r_deep.text  # the initial state is the run's
        failed = wait_for(client, r_deep.json()["id"])
    assert data["metadata"]["model"]["environment"]["obstacles"][0]["name"] == "wall"
    assert job["summary"]["min_clearance_m"] < 0 < job["summary"]["max_contact_force_n"]
    assert min(data["outputs"]["min_clearance"]) < 0 < max(data["outputs"]["max_contact_force"])
    desc = ropearm.ModelDescription.from_dict(model)
    ref = ropearm.simulate(ropearm.Model(desc), t_end=0.02, dt=1e-4,
                           inputs={"tip_force": [0, 0, 5.0]})  # fmt: skip
    np.testing.assert_array_equal(np.array(data["outputs"]["min_clearance"]),
                                  ref.output("min_clearance"))  # fmt: skip
    assert r_bad.status_code == 422
    assert error_field(r_bad) == "model.environment.obstacles[0].quaternion_wxyz", r_bad.text
    assert failed["status"] == "failed" and "'wall' overlaps" in failed["error"]
