"""Parameter sweeps: validation up front, local cluster against serial, a real scheduler with
a worker killed mid-run, resume after an interruption, retries, the shipped studies.

Everything runs on the ``small`` preset; nothing listens beyond 127.0.0.1. Waits poll a
condition (the journal's length, the scheduler's workers) against a deadline.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from ropearm.jobs import registry
from ropearm.model import ModelError
from ropearm.sweep import load_spec, load_study, read_table, run_sweep, sweep_status
from ropearm.sweep.table import JOURNAL, Journal

pytest.importorskip("distributed")

REL = 1e-12  # same code, same inputs: only BLAS threading may reorder a sum


def modal_spec(n_kc: int = 5, n_e: int = 8, **extra) -> dict:
    """n_kc x n_e modal tasks on the small preset (about 2 ms each)."""
    return {
        "name": "test-modal",
        "job": {"kind": "modal", "preset": "small"},
        "parameters": [
            {"path": "kc_scale", "geomspace": [0.1, 10.0, n_kc]},
            {"path": "driving_ropes[*].youngs_modulus_pa", "geomspace": [5e10, 5e11, n_e]},
        ],
        "figures": ["f_max_hz", "f_min_nonzero_hz", "n_zero_modes", "is_equilibrium"],
        **extra,
    }


def simulation_spec(n: int) -> dict:
    """n simulations of 3 s of Example 1 on the small preset (about 0.1 s each)."""
    return {
        "name": "test-sim",
        "job": {"kind": "simulation", "preset": "small", "t_end": 3.0, "decimation": 100},
        "parameters": [{"path": "dt", "linspace": [2.0e-4, 3.5e-4, n]}],
        "figures": ["max_rel_err_energy", "max_tension_n", "tip_x_m", "diverged"],
        "batch_size": 1,
    }


def wait_until(cond, timeout: float, what: str, poll: float = 0.02) -> None:
    deadline = time.monotonic() + timeout
    while not cond():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout} s waiting for {what}")
        time.sleep(poll)


def journal_lines(out: Path) -> int:
    return Journal(out / JOURNAL).lines()


def assert_same_figures(a: list[dict], b: list[dict], figures: list[str]) -> None:
    assert [r["task_id"] for r in a] == [r["task_id"] for r in b]
    for ra, rb in zip(a, b, strict=True):
        assert ra["status"] == rb["status"] == "succeeded", (ra, rb)
        for f in figures:
            x, y = ra[f], rb[f]
            if isinstance(x, float):
                assert math.isclose(x, y, rel_tol=REL, abs_tol=0.0), (f, x, y)
            else:
                assert x == y, (f, x, y)


# ------------------------------------------------------------------ validation up front
@pytest.mark.parametrize(
    ("change", "field", "text"),
    [
        ({"path": "x"}, "parameters[1].path", "unknown field 'x'"),
        ({"path": "groups[0].connecting_rope.stifness"}, "parameters[1].path", "stifness"),
        ({"path": "driving_ropes[9].area_m2"}, "parameters[1].path", "out of range"),
        ({"path": "variant"}, "parameters[1].path", "not a numeric field"),
        ({"path": "driving_ropes[0].points[1].body"}, "parameters[1].path", "topology"),
        (
            {"path": "driving_ropes[*].youngs_modulus_pa", "values": [1e11, -2e11]},
            "parameters[1].values[1]",
            "driving_ropes[0].youngs_modulus_pa must be in (0.0, inf)",
        ),
        (
            {"path": "platform.mass_kg", "values": [100.0, float("nan")]},
            "parameters[1].values[1]",
            "finite",
        ),
        ({"path": "kd_scale", "values": [1.0, 2e6]}, "parameters[1].values[1]", "job.kd_scale"),
        (
            {"path": "driving_ropes[*].pretension_n", "linspace": [100.0, 2e5, 3]},
            "parameters[1].linspace (value 200000.0)",
            "pretension_n must be in [0.0, ",
        ),
    ],
)
def test_bad_parameter_is_rejected_before_anything_runs(tmp_path, change, field, text):
    spec = modal_spec()
    has_values = any(k in change for k in ("values", "linspace", "geomspace"))
    spec["parameters"][1] = change if has_values else {"values": [1.0], **change}
    with pytest.raises(ModelError) as err:
        load_spec(spec)
    assert err.value.field == field
    assert text in str(err.value)
    out = tmp_path / "out"
    with pytest.raises(ModelError):
        run_sweep(spec, out, scheduler="serial")
    assert not out.exists()  # nothing ran, nothing was written


def test_other_spec_errors_name_the_field():
    cases = [
        ({"job": {"kind": "modl"}}, "job.kind"),
        ({"job": {"kind": "modal", "preset": "nope"}}, "job.preset"),
        ({"job": {"kind": "modal", "preset": "small", "dt": 1e-3}}, "job.dt"),
        ({"figures": ["f_max_hz", "tip_error_m"]}, "figures[1]"),
        ({"figures": ["reduced_f_max_hz"]}, "figures[0]"),  # needs variant rigid-connecting
        ({"mode": "random"}, "samples"),
        ({"mode": "zip"}, "parameters[1]"),  # 5 and 8 values
        ({"retries": -1}, "retries"),
    ]
    for change, field in cases:
        with pytest.raises(ModelError) as err:
            load_spec({**modal_spec(), **change})
        assert err.value.field == field, (change, str(err.value))
    # a combination the parts allow but not together: pretension above 0.5 E A
    spec = modal_spec()
    spec["parameters"] = [
        {"path": "driving_ropes[*].youngs_modulus_pa", "values": [2e11, 1e9]},
        {"path": "driving_ropes[*].pretension_n", "values": [100.0, 500.0]},
    ]
    with pytest.raises(ModelError, match=r"pretension_n must be in .*got 500") as err:
        load_spec(spec)
    assert err.value.field == "parameters"
    # job numbers: dt above t_end in one combination only
    sim = simulation_spec(2)
    sim["parameters"].append({"path": "t_end", "values": [3.0, 2.5e-4]})
    with pytest.raises(ModelError, match=r"job.dt must be in \(0.0, 0.00025\]"):
        load_spec(sim)


def test_expansion_modes_ids_and_digest():
    grid = load_spec(modal_spec())
    assert grid.n_tasks == 40
    assert len({t.task_id for t in grid.tasks}) == 40
    assert load_spec(modal_spec()).digest == grid.digest
    assert load_spec(grid.to_dict()).digest == grid.digest  # the normalised spec round-trips
    assert [t.task_id for t in load_spec(modal_spec()).tasks] == [t.task_id for t in grid.tasks]
    zipped = load_spec(modal_spec(n_kc=8, mode="zip"))
    assert zipped.n_tasks == 8
    assert zipped.tasks[3].params == {
        "kc_scale": zipped.parameters[0].values[3],
        "driving_ropes[*].youngs_modulus_pa": zipped.parameters[1].values[3],
    }
    rnd = {
        **modal_spec(),
        "mode": "random",
        "samples": 30,
        "seed": 7,
        "parameters": [
            {"path": "kc_scale", "loguniform": [0.1, 10.0]},
            {"path": "kd_scale", "values": [0.5, 1.0, 2.0]},
        ],
    }
    a, b = load_spec(rnd), load_spec(rnd)
    c = load_spec({**rnd, "seed": 8})
    assert [t.params for t in a.tasks] == [t.params for t in b.tasks]
    assert [t.params for t in a.tasks] != [t.params for t in c.tasks]
    assert all(0.1 <= t.params["kc_scale"] <= 10.0 for t in a.tasks)
    assert a.digest != c.digest
    # duplicates collapse onto one task id
    dup = load_spec(
        {**modal_spec(), "parameters": [{"path": "kc_scale", "values": [1.0, 2.0, 1.0]}]}
    )
    assert dup.n_tasks == 2 and dup.duplicates == 1


# ------------------------------------------------------------------ local cluster vs serial
def test_local_cluster_table_equals_serial(tmp_path):
    spec = load_spec(modal_spec())
    assert spec.n_tasks == 40
    serial = run_sweep(spec, tmp_path / "serial", scheduler="serial")
    listening: list[tuple[str, int]] = []

    def look(done: int, total: int) -> None:  # while the cluster runs: what do we listen on?
        import psutil

        me = psutil.Process()
        pids = {me.pid, *(c.pid for c in me.children(recursive=True))}
        listening.extend(
            (c.laddr.ip, c.laddr.port)
            for c in psutil.net_connections("inet")
            if c.status == psutil.CONN_LISTEN and c.pid in pids
        )

    local = run_sweep(spec, tmp_path / "local", workers=2, progress=look)
    # scheduler, 2 nannies, 2 workers: loopback only, no dashboard on 8787
    assert len(listening) >= 5 and {ip for ip, _ in listening} == {"127.0.0.1"}, listening
    assert 8787 not in {port for _, port in listening}
    assert serial.complete and local.complete
    assert serial.counts["succeeded"] == local.counts["succeeded"] == 40
    assert local.executor.startswith("local cluster, 2 worker")
    figures = list(spec.figures)
    assert_same_figures(serial.rows(), local.rows(), figures)
    # the CSV and the Parquet table hold the same rows
    assert_same_figures(read_table(local.csv), read_table(local.parquet), figures)
    # both workers ran tasks, each loaded the model once and compiled nothing
    workers = {r["worker"] for r in local.rows()}
    assert len(workers) == 2 and all(w.startswith("tcp://127.0.0.1:") for w in workers)
    assert len(local.workers) == 2
    for info in local.workers.values():
        assert info["models_loaded"] == 1 and info["libraries_compiled"] == 0
    columns = read_table(local.csv)[0].keys()
    assert list(columns) == spec.columns


# ------------------------------------------------------------------ a real scheduler
def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def dask_cli(*args: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "dask", *args],  # `dask scheduler` / `dask worker`
        start_new_session=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )


def kill_group(proc: subprocess.Popen) -> None:
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, signal.SIGKILL)
    proc.wait(timeout=10)


def test_real_scheduler_survives_a_killed_worker(tmp_path):
    from distributed import Client

    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    procs = [dask_cli("scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard")]
    worker_ports = [free_port(), free_port()]
    try:
        for wp in worker_ports:
            args = ["--host", "127.0.0.1", "--worker-port", str(wp), "--no-dashboard"]
            args += ["--nthreads", "1", "--nworkers", "1"]
            procs.append(dask_cli("worker", address, *args))

        def two_workers() -> bool:
            try:
                with Client(address, timeout="2s", set_as_default=False) as c:
                    return len(c.nthreads()) == 2
            except OSError:
                return False

        wait_until(two_workers, 60, "the scheduler and two workers", poll=0.2)
        spec = load_spec(simulation_spec(24))
        out = tmp_path / "remote"
        box: dict = {}

        def run() -> None:
            try:
                box["result"] = run_sweep(spec, out, scheduler=address)
            except BaseException as exc:
                box["error"] = exc

        thread = threading.Thread(target=run)
        thread.start()
        victim = f"tcp://127.0.0.1:{worker_ports[0]}"

        def victim_busy() -> bool:  # some rows done, two of them by the victim
            rows = Journal(out / JOURNAL).read().values()
            return len(rows) >= 4 and sum(r["worker"] == victim for r in rows) >= 2

        wait_until(victim_busy, 60, "4 finished rows, 2 by the worker to kill")
        done_before_kill = journal_lines(out)
        kill_group(procs[1])
        thread.join(timeout=120)
        assert not thread.is_alive(), "the sweep did not finish after a worker was killed"
        assert "error" not in box, box.get("error")
        result = box["result"]
        assert done_before_kill < spec.n_tasks  # the kill happened mid-run
        assert result.complete and result.counts["succeeded"] == spec.n_tasks
        rows = result.rows()
        assert sorted(r["task_id"] for r in rows) == sorted(t.task_id for t in spec.tasks)
        assert all(r["status"] == "succeeded" and r["max_tension_n"] > 0 for r in rows)
        by_worker = {r["worker"] for r in rows}
        assert victim in by_worker  # the killed worker had done rows
        assert len(by_worker) == 2  # and the other one finished the rest
        assert journal_lines(out) == spec.n_tasks  # one line per task, none lost or doubled
    finally:
        for p in reversed(procs):
            kill_group(p)


# ------------------------------------------------------------------ resume
def test_resume_runs_only_the_missing_tasks(tmp_path):
    spec = load_spec(modal_spec())
    out = tmp_path / "out"
    first = run_sweep(spec, out, scheduler="serial", max_tasks=15)
    assert not first.complete and first.executed == 15 and first.counts["pending"] == 25
    assert sweep_status(out) == {
        "name": "test-modal",
        "digest": spec.digest,
        "total": 40,
        "done": 15,
        "counts": {
            "succeeded": 15,
            "diverged": 0,
            "invalid": 0,
            "failed": 0,
            "pending": 25,
        },
        "complete": False,
    }
    with pytest.raises(ValueError, match="already holds a sweep with 15 finished tasks"):
        run_sweep(spec, out, scheduler="serial")
    other = load_spec(modal_spec(n_e=7))
    with pytest.raises(ValueError, match="holds another sweep"):
        run_sweep(other, out, scheduler="serial", resume=True)
    progress: list[tuple[int, int]] = []
    second = run_sweep(
        spec, out, scheduler="serial", resume=True, progress=lambda *a: progress.append(a)
    )
    assert second.complete and second.resumed == 15 and second.executed == 25
    assert progress[0] == (15, 40) and progress[-1] == (40, 40)
    assert journal_lines(out) == 40
    ids = [json.loads(line)["task_id"] for line in (out / JOURNAL).read_text().splitlines()]
    assert sorted(ids) == sorted(t.task_id for t in spec.tasks)
    third = run_sweep(spec, out, scheduler="serial", resume=True)
    assert third.executed == 0 and third.complete
    # cancelled part-way: the finished rows stay, the rest are pending
    calls = []
    cancelled = run_sweep(
        spec, tmp_path / "c", scheduler="serial", batch_size=1,
        progress=lambda d, n: calls.append(d), cancel=lambda: len(calls) > 5,
    )  # fmt: skip
    assert cancelled.cancelled and cancelled.executed == 5
    assert cancelled.counts["pending"] == 35


def run_cli(*args: str, **kw) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "ropearm.sweep", *args],
        capture_output=True,
        text=True,
        timeout=120,
        **kw,
    )


def test_cli_killed_then_resumed(tmp_path):
    spec_file = tmp_path / "spec.json"
    spec_file.write_text(json.dumps(simulation_spec(30)))
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "ropearm.sweep", str(spec_file), "--out", str(out)]
    proc = subprocess.Popen(
        [*cmd, "--workers", "2", "--no-progress"],
        start_new_session=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    try:
        wait_until(lambda: journal_lines(out) >= 5, 60, "5 finished rows")
    finally:
        kill_group(proc)  # the client and its local cluster, without a chance to clean up
    done = journal_lines(out)
    assert 5 <= done < 30, done
    again = run_cli(str(spec_file), "--out", str(out), "--serial")
    assert again.returncode == 2 and "--resume" in again.stderr
    res = run_cli(str(spec_file), "--out", str(out), "--resume", "--serial", "--json")
    assert res.returncode == 0, res.stderr
    summary = json.loads(res.stdout)
    assert summary["resumed"] == done and summary["executed"] == 30 - done
    assert summary["counts"]["succeeded"] == 30
    assert journal_lines(out) == 30


def test_cli_rejects_a_bad_spec_naming_the_field(tmp_path):
    spec = modal_spec()
    spec["parameters"][0]["path"] = "kc_scal"
    spec_file = tmp_path / "bad.json"
    spec_file.write_text(json.dumps(spec))
    res = run_cli(str(spec_file), "--out", str(tmp_path / "out"), "--serial")
    assert res.returncode == 2
    assert "parameters[0].path: unknown field 'kc_scal'" in res.stderr
    assert not (tmp_path / "out").exists()
    ok = run_cli(str(spec_file.with_name("ok.json")), "--check")
    assert ok.returncode == 2 and "cannot read" in ok.stderr


# ------------------------------------------------------------------ retries and statuses
def with_sweep_figures(kind: str, figures_of) -> registry.JobKind:
    """``kind`` as registered, with its sweep figures computed by ``figures_of``."""
    base = registry.get(kind)
    return dataclasses.replace(base, sweep=dataclasses.replace(base.sweep, figures_of=figures_of))


def test_failed_tasks_are_retried_then_recorded(tmp_path, monkeypatch):
    real = registry.get("modal")
    calls: dict[float, int] = {}

    def flaky(model, spec, job, max_steps):
        k = job["kc_scale"]
        calls[k] = calls.get(k, 0) + 1
        if k == 2.0:
            raise RuntimeError("always broken")
        if k == 3.0 and calls[k] == 1:
            raise OSError("transient")
        return real.sweep.figures_of(model, spec, job, max_steps)

    monkeypatch.setitem(registry._KINDS, "modal", with_sweep_figures("modal", flaky))
    spec = {**modal_spec(), "parameters": [{"path": "kc_scale", "values": [1.0, 2.0, 3.0]}]}
    res = run_sweep(spec, tmp_path / "o", scheduler="serial", retries=2)
    rows = {r["kc_scale"]: r for r in res.rows()}
    assert res.complete and res.counts == {
        "succeeded": 2,
        "diverged": 0,
        "invalid": 0,
        "failed": 1,
        "pending": 0,
    }
    assert rows[1.0]["attempts"] == 1 and rows[1.0]["status"] == "succeeded"
    assert rows[3.0]["attempts"] == 2 and rows[3.0]["status"] == "succeeded"
    assert rows[2.0]["attempts"] == 3 and rows[2.0]["f_max_hz"] is None
    assert rows[2.0]["error"].startswith("RuntimeError: always broken")
    assert calls[2.0] == 3
    # --retry-failed on resume runs the failed one again, and only it
    monkeypatch.setitem(registry._KINDS, "modal", real)
    again = run_sweep(spec, tmp_path / "o", scheduler="serial", resume=True, retry_failed=True)
    assert again.executed == 1 and again.counts["succeeded"] == 3


def test_diverged_simulation_is_a_row(tmp_path):
    spec = {
        "job": {"kind": "simulation", "preset": "small", "t_end": 0.2},
        "parameters": [{"path": "dt", "values": [3e-4, 2e-3]}],
        "figures": ["diverged", "max_rel_err_energy", "sim_time_s", "tip_error_m"],
    }
    with pytest.raises(ModelError, match=r"tip_error_m needs job\.reference_dt"):
        load_spec(spec)
    spec["job"]["reference_dt"] = 1e-4
    res = run_sweep(spec, tmp_path / "d", scheduler="serial")
    ok, bad = res.rows()
    assert ok["status"] == "succeeded" and ok["diverged"] is False
    assert 0 < ok["tip_error_m"] < 1e-6  # RK4 at 3e-4 s against 1e-4 s over 0.2 s
    assert bad["status"] == "diverged" and bad["diverged"] is True
    assert "diverged at t =" in bad["error"] and bad["sim_time_s"] < 0.2


# ------------------------------------------------------------------ the shipped studies
def test_shipped_studies_validate_on_the_paper_preset():
    fmax = load_spec(load_study("fmax-vs-stiffness"))
    assert fmax.kind == "modal" and fmax.n_tasks == 49 and fmax.model["name"] == "paper"
    step = load_spec(load_study("step-bound-vs-modulus"))
    assert step.kind == "stability" and step.job["measure"] is True
    assert step.parameters[0].apply == "scale" and len(step.parameters[0].targets) == 3


def test_studies_reproduce_the_paper_trends_with_plots(tmp_path):
    fmax = run_sweep(
        load_study("fmax-vs-stiffness", preset="small"), tmp_path / "f", scheduler="serial"
    )
    f = {(r["kc_scale"], r["kd_scale"]): r["f_max_hz"] for r in fmax.rows()}
    # paper Sec. 3.2: K_cv x 10 raises f_max far more than K_dv x 10
    assert f[10.0, 1.0] / f[1.0, 1.0] > 2.5 and f[1.0, 10.0] / f[1.0, 1.0] < 1.5
    res = run_cli("--study", "step-bound-vs-modulus", "--preset", "small", "--out",
                  str(tmp_path / "s"), "--serial", "--plot", "--json")  # fmt: skip
    assert res.returncode == 0, res.stderr
    summary = json.loads(res.stdout)
    rows = {r["e_factor"]: r for r in read_table(tmp_path / "s")}
    assert all(r["status"] == "succeeded" for r in rows.values())
    # paper Sec. 4: E / 100 (pretension alike) -> a 10 x larger measured bound
    ratio = rows[0.01]["measured_dt_max_s"] / rows[1.0]["measured_dt_max_s"]
    assert 9.5 < ratio < 10.5
    for path in (summary["plot"], str(run_plot(tmp_path / "f"))):
        assert Path(path).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert Path(path).stat().st_size > 20_000


def run_plot(out: Path) -> Path:
    from ropearm.sweep import plot_sweep

    return plot_sweep(out)


CRASH_PRELOAD = """
import dataclasses
import os

from ropearm.jobs import registry

_kind = registry.get("modal")
_real = getattr(_kind.sweep.figures_of, "real", _kind.sweep.figures_of)  # may run twice


def _crash_on_two(model, spec, job, max_steps):
    if job["kc_scale"] == 2.0:
        os._exit(17)  # a hard crash of the worker process, as a segfault would be
    return _real(model, spec, job, max_steps)


_crash_on_two.real = _real
_sweep = dataclasses.replace(_kind.sweep, figures_of=_crash_on_two)
registry.register(dataclasses.replace(_kind, sweep=_sweep), replace=True)
"""


def test_a_task_that_kills_its_worker_is_recorded_and_spares_its_batch(tmp_path):
    import logging

    import dask
    from distributed import Client, LocalCluster

    preload = tmp_path / "crash_preload.py"
    preload.write_text(CRASH_PRELOAD)
    spec = {**modal_spec(), "parameters": [{"path": "kc_scale", "values": [1.0, 2.0, 3.0]}]}
    config = {
        "distributed.scheduler.allowed-failures": 1,
        # one task per worker at a time: no innocent task queued on the dying worker
        "distributed.scheduler.worker-saturation": 1.0,
        "logging.distributed": "error",
    }
    with (
        dask.config.set(config),
        LocalCluster(
            n_workers=1, threads_per_worker=1, processes=True, host="127.0.0.1",
            dashboard_address=None, silence_logs=logging.CRITICAL, preload=[str(preload)],
        ) as cluster,
        Client(cluster, set_as_default=False) as client,
    ):  # fmt: skip
        res = run_sweep(spec, tmp_path / "o", client=client, batch_size=3, retries=1)
    rows = {r["kc_scale"]: r for r in res.rows()}
    assert res.complete
    # its batch neighbours: run again on their own after the batch's KilledWorker
    assert rows[1.0]["status"] == rows[3.0]["status"] == "succeeded"
    assert rows[1.0]["attempts"] == rows[3.0]["attempts"] == 1
    # the crashing task: KilledWorker on its own, retried once, then recorded
    assert rows[2.0]["status"] == "failed" and rows[2.0]["attempts"] == 2
    assert "KilledWorker" in rows[2.0]["error"] and rows[2.0]["f_max_hz"] is None
