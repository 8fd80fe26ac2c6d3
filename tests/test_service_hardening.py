"""The service as an attacker and a careless user would try it: bounded resources, intact
downloads, one validation path, server bugs as 500, retention, and the smaller rules (issue
13). Each test sets up the situation it needs and waits for real conditions."""

from __future__ import annotations

import http.client
import json
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from urllib.parse import urlsplit

import httpx
import numpy as np
from helpers_service import server, wait_for

import ropearm

SMALL = {"preset": "small", "t_end": 0.02, "dt": 1e-4, "decimation": 5}


def total(client, collection: str = "simulations") -> int:
    return client.get(f"/v1/{collection}").json()["total"]


def huge_model(n_groups: int) -> dict:
    """The small preset's ropes on a chain of ``n_groups`` one-link groups (a 100 kB body)."""
    d = ropearm.preset("small").to_dict()
    group = d["groups"][0]
    group["links"] = group["links"][:1]
    d["groups"] = [json.loads(json.dumps(group)) for _ in range(n_groups)]
    return d


class Latency:
    """/healthz polled every 20 ms on a new connection each time (a plain http.client
    request: the client's own cost stays out of the figure), in a thread; the answer
    times (s) and the failures."""

    def __init__(self, base: str) -> None:
        url = urlsplit(base)
        self.host, self.port, self.times, self.errors = url.hostname, url.port, [], 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _get(self) -> bool:
        conn = http.client.HTTPConnection(self.host, self.port, timeout=10)
        try:
            conn.request("GET", "/healthz")
            resp = conn.getresponse()
            resp.read()
            return resp.status == 200
        except OSError:
            return False
        finally:
            conn.close()

    def _run(self) -> None:
        while not self._stop.is_set():
            t0 = time.perf_counter()
            ok = self._get()
            self.times.append(time.perf_counter() - t0)
            self.errors += not ok
            time.sleep(0.02)

    def __enter__(self) -> Latency:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join(timeout=20)


def assert_responsive(lat: Latency) -> None:
    """/healthz answered throughout: 95 % of the answers within 100 ms and none after
    0.5 s. A blocked event loop (a whole result encoded at once, a job run in the server
    process) holds every answer for as long as it blocks, which is seconds at these sizes;
    a shared 2-core machine can hold a single answer just past 100 ms (0.104 s once, in a
    CI run)."""
    times = sorted(lat.times)
    p95 = times[int(0.95 * (len(times) - 1))]
    assert p95 < 0.1 and times[-1] < 0.5, times[-5:]


# ------------------------------------------------------------------ bounded resources
def test_an_oversized_model_is_refused_before_anything_is_generated(tmp_path):
    cache = tmp_path / "cache"
    env = {"ROPEARM_CACHE_DIR": str(cache), "ROPEARM_MAX_LINKS": "50"}
    model = huge_model(60)
    with server(tmp_path / "data", extra_env=env) as (client, _):
        for path, body in (
            ("/v1/modal", {"model": model}),
            ("/v1/stability", {"model": model}),
            ("/v1/simulations", {"model": model, "t_end": 0.01}),
            (
                "/v1/sweeps",
                {
                    "job": {"kind": "modal", "model": model},
                    "parameters": [{"path": "kc_scale", "values": [1.0]}],
                },
            ),
        ):
            t0 = time.monotonic()
            r = client.post(path, json=body)
            assert r.status_code == 422, (path, r.text)
            assert (
                r.json()["field"].endswith("model")
                and "60 links" in r.json()["errors"][0]["message"]
            )
            assert time.monotonic() - t0 < 5.0  # refused at once, nothing compiled
        assert total(client) == 0 and total(client, "sweeps") == 0
    assert not any(p.name.endswith(".lock") for p in cache.rglob("*"))  # no build began


def test_a_job_over_its_memory_limit_fails_saying_so_while_the_api_answers(tmp_path):
    """A simulation whose samples need about 1 GB in a job process capped at 600 MB: the
    job ends as failed with the reason, and /healthz answers throughout
    (:func:`assert_responsive`)."""
    env = {
        "ROPEARM_MAX_JOB_MEMORY_BYTES": str(600 * 2**20),
        "ROPEARM_MAX_OUTPUT_BYTES": str(10**10),
    }
    big = {"preset": "small", "t_end": 60.0, "dt": 1e-4, "decimation": 1}
    with server(tmp_path, workers=1, extra_env=env) as (client, _):
        with Latency(str(client.base_url)) as lat:
            jid = client.post("/v1/simulations", json=big).json()["id"]
            job = wait_for(client, jid, timeout=300)
        assert job["status"] == "failed"
        assert "memory limit" in job["error"], job["error"]
        assert len(lat.times) > 10 and lat.errors == 0
        assert_responsive(lat)
        assert client.get("/healthz").json()["max_job_memory_bytes"] == 600 * 2**20


# ------------------------------------------------------------------ intact downloads
def test_twenty_parallel_fmu_downloads_are_identical_to_the_file(tmp_path):
    with server(tmp_path, workers=2) as (client, _):
        base = str(client.base_url)

        def download(_: int) -> bytes:
            r = httpx.get(f"{base}/v1/fmus", params={"preset": "small"}, timeout=300)
            assert r.status_code == 200, r.text
            return r.content

        with ThreadPoolExecutor(20) as pool:
            bodies = list(pool.map(download, range(20)))
        files = list((tmp_path / "results").glob("*.fmu"))
        assert len(files) == 1  # one build for all of them
        reference = files[0].read_bytes()
        assert all(b == reference for b in bodies)
        again = download(0)  # later requests reuse the build
        assert again == reference and len(list((tmp_path / "results").glob("*.fmu"))) == 1


def test_healthz_stays_fast_while_four_large_json_results_download(tmp_path):
    run = {"preset": "small", "t_end": 1.0, "dt": 1e-4, "decimation": 1}  # 10001 samples
    with server(tmp_path, workers=1) as (client, _):
        jid = client.post("/v1/simulations", json=run).json()["id"]
        assert wait_for(client, jid, timeout=300)["status"] == "succeeded"
        base = str(client.base_url)
        sizes = []

        def download(_: int) -> None:
            n = 0
            with httpx.stream("GET", f"{base}/v1/simulations/{jid}/result", timeout=120) as r:
                assert r.status_code == 200
                for chunk in r.iter_bytes():
                    n += len(chunk)
            sizes.append(n)

        with Latency(base) as lat, ThreadPoolExecutor(4) as pool:
            list(pool.map(download, range(4)))
        assert min(sizes) > 30e6  # each about 40 MB of JSON
        assert lat.errors == 0 and len(lat.times) > 5
        assert_responsive(lat)
        data = client.get(f"/v1/simulations/{jid}/result", params={"decimation": 1000}).json()
        assert len(data["times_s"]) == 11  # the streamed JSON is whole and parses


def test_a_json_result_over_the_limit_is_refused_naming_what_to_change(tmp_path):
    env = {"ROPEARM_MAX_JSON_RESULT_BYTES": "100000"}
    with server(tmp_path, extra_env=env) as (client, _):
        jid = client.post("/v1/simulations", json=SMALL).json()["id"]
        wait_for(client, jid)
        r = client.get(f"/v1/simulations/{jid}/result")
        assert r.status_code == 422 and r.json()["field"] == "decimation"
        assert client.get(f"/v1/simulations/{jid}/result", params={"format": "npz"}).is_success


# ------------------------------------------------------------------ one validation path
RAW_BAD = [  # body, the field the error must name
    (b'{"preset": "small", "t_end": NaN}', "t_end"),
    (b'{"preset": "small", "t_end": Infinity}', "t_end"),
    (b'{"preset": "small", "t_end": 1e999}', "t_end"),
    (b'{"preset": "small", "dt": -Infinity}', "dt"),
    (b'{"preset": "small", "t_end": true}', "t_end"),
    (b'{"preset": "small", "t_end": "1.0"}', "t_end"),
    (b'{"preset": "small", "decimation": 2.5}', "decimation"),
    (b'{"preset": "small", "initial_state": {"joint_rates_rad_s": NaN}}', "joint_rates_rad_s"),
    (b'{"preset": "small", "t_end": 1e6, "dt": "auto"}', "t_end"),
]


def _field(r: httpx.Response) -> str:
    body = r.json()
    if "field" in body:
        return body["field"]
    return ".".join(str(p) for p in body["detail"][0]["loc"][1:])


def test_non_finite_and_non_numbers_are_refused_naming_the_field_and_nothing_is_stored(
    tmp_path,
):
    model = ropearm.preset("small").to_dict()
    model["groups"][0]["links"][1]["mass_kg"] = "NaN-marker"
    raw_model = json.dumps({"model": model, "t_end": 0.01}).replace('"NaN-marker"', "NaN")
    with server(tmp_path) as (client, _):
        cases = [*RAW_BAD, (raw_model.encode(), "model.groups[0].links[1].mass_kg")]
        for body, field in cases:
            r = client.post(
                "/v1/simulations", content=body, headers={"Content-Type": "application/json"}
            )
            assert r.status_code == 422, (body, r.text)
            assert field in _field(r), (body, r.text)
            assert "Infinity" not in r.text.replace("-Infinity (", "").replace("Infinity (", "")
        r = client.post(
            "/v1/modal", content=b'{"kc_scale": NaN}', headers={"Content-Type": "application/json"}
        )
        assert r.status_code == 422 and _field(r) == "kc_scale"
        assert total(client) == 0  # nothing refused was stored or run


def test_a_server_bug_is_a_500_with_an_id_and_a_model_without_ropes_runs(tmp_path, caplog):
    from fastapi.testclient import TestClient
    from ropearm.service.app import create_app
    from ropearm.service.settings import Settings

    app = create_app(Settings(data_dir=tmp_path, workers=1))
    no_ropes = ropearm.preset("small").to_dict()
    no_ropes["driving_ropes"] = []
    with TestClient(app, base_url="http://127.0.0.1", raise_server_exceptions=False) as client:
        r = client.post("/v1/simulations", json={"model": no_ropes, "t_end": 0.01, "dt": 1e-4})
        assert r.status_code == 202, r.text
        job = wait_for(client, r.json()["id"], timeout=120)
        assert job["status"] == "succeeded", job
        result = client.get(f"/v1/simulations/{job['id']}/result")
        assert result.status_code == 200 and result.json()["summary"]["min_tension_n"] is None

        def broken(*a, **k):
            raise RuntimeError("a bug in the store")

        # a server without Dask refuses sweeps at submission, stores nothing
        import importlib.util

        real_find_spec = importlib.util.find_spec

        def no_dask(name, *a, **k):
            return None if name == "distributed" else real_find_spec(name, *a, **k)

        importlib.util.find_spec = no_dask
        try:
            sweep = {"job": {"kind": "modal"}, "parameters": [{"path": "kc_scale", "values": [1]}]}
            r = client.post("/v1/sweeps", json=sweep)
        finally:
            importlib.util.find_spec = real_find_spec
        assert r.status_code == 501 and "dask" in r.text
        assert client.get("/v1/sweeps").json()["total"] == 0

        app.state.store.list = broken
        with caplog.at_level("ERROR", logger="ropearm.service"):
            r = client.get("/v1/simulations")
        assert r.status_code == 500
        error_id = r.json()["detail"].split("id ")[1].split(",")[0]
        assert any(error_id in rec.getMessage() for rec in caplog.records)


# ------------------------------------------------------------------ retention
def test_delete_removes_a_finished_job_and_its_files(tmp_path):
    with server(tmp_path, workers=1) as (client, _):
        jid = client.post("/v1/simulations", json=SMALL).json()["id"]
        wait_for(client, jid)
        result = tmp_path / "results" / f"{jid}.npz"
        assert result.is_file()
        r = client.delete(f"/v1/simulations/{jid}")
        assert r.status_code == 200 and r.json()["status"] == "succeeded"
        assert not result.exists() and client.get(f"/v1/simulations/{jid}").status_code == 404
        assert client.delete(f"/v1/simulations/{jid}").status_code == 404


def test_leftovers_are_cleaned_at_start(tmp_path):
    """A partial result of a job that is gone, an unfinished write, and the build folder
    of a compiler killed midway are removed when the server starts."""
    import subprocess

    dead = subprocess.Popen(["true"])
    dead.wait()
    cache = tmp_path / "cache"
    abandoned = cache / f".scratch.{dead.pid}.somekey.x1"
    abandoned.mkdir(parents=True)
    results = tmp_path / "data" / "results"
    results.mkdir(parents=True)
    partial = results / "0b0e3a34-0000-4000-8000-000000000000.partial.npz"
    partial.write_bytes(b"x")
    unfinished = results / ".abc.npz.k2.tmp"
    unfinished.write_bytes(b"x")
    with server(tmp_path / "data", extra_env={"ROPEARM_CACHE_DIR": str(cache)}) as (client, _):
        assert client.get("/healthz").status_code == 200
    assert not partial.exists() and not unfinished.exists() and not abandoned.exists()


def test_finished_jobs_older_than_the_maximum_age_are_deleted(tmp_path):
    with server(tmp_path, workers=1) as (client, _):
        jid = client.post("/v1/simulations", json=SMALL).json()["id"]
        wait_for(client, jid)
    time.sleep(0.01)
    with server(tmp_path, workers=1, extra_env={"ROPEARM_MAX_AGE_S": "0.001"}) as (client, _):
        assert client.get(f"/v1/simulations/{jid}").status_code == 404
        assert not (tmp_path / "results" / f"{jid}.npz").exists()


# ------------------------------------------------------------------ the smaller rules
def test_host_accept_bearer_and_idempotency_rules(tmp_path):
    env = {"ROPEARM_MAX_QUEUE": "1"}
    with server(tmp_path, token="s3cret", workers=1, extra_env=env) as (client, _):
        base = str(client.base_url)
        forged = httpx.get(
            f"{base}/v1/presets", headers={"Host": "evil.example", "Authorization": "Bearer s3cret"}
        )
        assert forged.status_code == 421  # a rebound DNS name gets nothing
        assert httpx.get(
            f"{base}/v1/presets", headers={"Authorization": "bearer s3cret"}
        ).is_success
        assert httpx.get(
            f"{base}/v1/presets", headers={"Authorization": "BEARER  s3cret"}
        ).is_success
        long = {"preset": "small", "t_end": 100.0, "dt": 1e-4, "decimation": 1000}
        a = client.post("/v1/simulations", json=long, headers={"Idempotency-Key": "k"})
        assert a.status_code == 202 and a.headers["location"].startswith(base)
        status_url = f"{base}/v1/simulations/{a.json()['id']}"  # the polled, fastest route
        assert httpx.get(status_url).status_code == 401  # behind the token like any other
        assert httpx.get(status_url, headers={"Host": "evil.example"}).status_code == 421
        wait_for(client, a.json()["id"], states=("running",))
        b = client.post("/v1/simulations", json=long, headers={"Idempotency-Key": "k2"})
        c = client.post("/v1/simulations", json=long, headers={"Idempotency-Key": "k3"})
        assert (b.status_code, c.status_code) == (202, 429)  # the queue (1) is full
        again = client.post("/v1/simulations", json=long, headers={"Idempotency-Key": "k"})
        assert again.status_code == 200 and again.json()["id"] == a.json()["id"]  # not 429
        other = client.post("/v1/simulations", json=SMALL, headers={"Idempotency-Key": "k"})
        assert other.status_code == 422 and other.json()["field"] == "Idempotency-Key"
        client.delete(f"/v1/simulations/{a.json()['id']}")
        client.delete(f"/v1/simulations/{b.json()['id']}")
        done = client.post("/v1/simulations", json=SMALL).json()["id"]
        wait_for(client, done, timeout=300)
        res = f"/v1/simulations/{done}/result"
        assert client.get(res, headers={"Accept": "text/html"}).status_code == 406
        csv_q = client.get(res, headers={"Accept": "application/json;q=0.2, text/csv"})
        assert csv_q.headers["content-type"].startswith("text/csv")
        json_q = client.get(res, headers={"Accept": "text/csv;q=0.1, application/json"})
        assert json_q.headers["content-type"].startswith("application/json")
        for bad in ("", "nope"):
            r = client.get("/v1/fmus", params={"preset": bad})
            assert r.status_code == 422 and "preset" in r.json()["field"], r.text
        r = client.post("/v1/simulations", json={**SMALL, "formulation": "reduced"})
        assert r.status_code == 422 and "aba" not in r.json()["errors"][0]["message"]
        big = client.post(
            "/v1/simulations",
            content=b"x" * 3_000_000,
            headers={"Content-Type": "application/json"},
        )
        assert big.status_code == 413 and big.json()["status"] == 413


def test_dt_auto_is_checked_against_the_step_limit_at_submission(tmp_path):
    with server(tmp_path, extra_env={"ROPEARM_MAX_STEPS": "1000"}) as (client, _):
        r = client.post("/v1/simulations", json={"preset": "small", "dt": "auto", "t_end": 10.0})
        assert r.status_code == 422 and r.json()["field"] == "t_end", r.text
        assert "auto" in r.json()["errors"][0]["message"]
        assert total(client) == 0
        ok = client.post("/v1/simulations", json={"preset": "small", "dt": "auto", "t_end": 0.1})
        assert ok.status_code == 202
        job = wait_for(client, ok.json()["id"])
        assert job["status"] == "succeeded" and np.isclose(job["summary"]["sim_time_s"], 0.1)
