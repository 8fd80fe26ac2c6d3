"""The job-kind registry: a kind of one's own (``tests/toy_kind.py``, registered from the tests,
no project file touched) runs through the job core, the CLI and the service like a built-in
kind; the front ends look kinds up and never test for one."""

from __future__ import annotations

import ast
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from ropearm import jobs
from ropearm.jobs import registry
from ropearm.model import ModelError, preset

TESTS = Path(__file__).resolve().parent
ROOT = TESTS.parent


@pytest.fixture
def toy():
    """The toy kind, registered for one test."""
    import toy_kind

    kind = registry.register(toy_kind.KIND, replace=True)
    yield toy_kind
    registry.unregister(kind.name)


def plugin_env() -> dict[str, str]:
    """The environment of a process that knows the toy kind (ROPEARM_JOB_KINDS)."""
    path = os.pathsep.join(p for p in (str(TESTS), os.environ.get("PYTHONPATH")) if p)
    return {**os.environ, "ROPEARM_JOB_KINDS": "toy_kind", "PYTHONPATH": path}


def small_mass() -> float:
    """The small preset's total mass (kg), from its description's typed fields."""
    desc = preset("small")
    links = sum(link.mass_kg for group in desc.groups for link in group.links)
    return desc.platform.mass_kg + links + desc.tip.mass_kg


def test_the_toy_mass_is_the_models_mass(toy):
    """The toy kind's figure against the description's typed fields (a wrong walk of the
    description's JSON would miss or double a body)."""
    assert sum(toy.masses(preset("small").to_dict())) == pytest.approx(small_mass(), rel=1e-12)


def test_a_kind_of_ones_own_runs_through_the_job_core(toy):
    job = jobs.parse("toy", {"preset": "small", "scale": 2.0})
    assert jobs.kind_of(job) == "toy" and "toy" in registry.names()
    checked = jobs.check(job)
    assert checked.spec == {"preset": "small", "scale": 2.0} and checked.size == 0.0
    assert jobs.label(job) == "small, mass x 2"
    stages = []
    outcome = jobs.run(job, progress=lambda stage, f, done: stages.append(stage))
    assert outcome.ok and stages == ["toy"]
    assert outcome.summary["total_mass_kg"] == pytest.approx(2.0 * small_mass(), rel=1e-12)
    with pytest.raises(ModelError, match="scale") as err:
        jobs.parse("toy", {"scale": 11.0})
    assert err.value.field == "scale"
    with pytest.raises(ModelError) as err:
        jobs.check(jobs.parse("toy", {"preset": "nope"}))
    assert err.value.field == "preset"


def test_unknown_kinds_and_clashing_registrations_are_refused(toy):
    with pytest.raises(ModelError, match="must be one of") as err:
        jobs.parse("nope", {})
    assert err.value.field == "kind" and "toy" in err.value.reason
    with pytest.raises(ValueError, match="already registered"):
        registry.register(registry.JobKind("toy", dict, check=None, label=str, run=print))
    with pytest.raises(ValueError, match="spec is 'toy'"):
        registry.register(registry.JobKind("toy2", toy.ToyJob, check=None, label=str, run=print))
    with pytest.raises(ValueError, match="execute or run"):
        registry.JobKind("toy3", dict, check=None, label=str)
    assert "toy2" not in registry.names()


def test_a_kind_of_ones_own_runs_from_the_cli(tmp_path):
    out = tmp_path / "toy.json"
    args = ["job", "toy", '{"scale": 3.0}', "--out", str(out), "--json", "--no-progress"]
    proc = subprocess.run(
        [sys.executable, "-m", "ropearm", *args],
        capture_output=True,
        text=True,
        env=plugin_env(),
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout)
    assert summary["total_mass_kg"] == pytest.approx(3.0 * small_mass(), rel=1e-12)
    # the result file is the one the service keeps: the kind's writer, read back by its reader
    assert registry.read_summary(out) == {"ok": True, "summary": summary, "message": ""}
    bad = subprocess.run(
        [sys.executable, "-m", "ropearm", "job", "toy", '{"scale": -1}'],
        capture_output=True,
        text=True,
        env=plugin_env(),
        timeout=300,
    )
    assert bad.returncode == 2 and "scale" in bad.stderr


def test_a_kind_of_ones_own_runs_in_the_service(tmp_path):
    from helpers_service import server, wait_for

    token = "toy-token"
    with server(tmp_path, token=token, workers=1, extra_env=plugin_env()) as (client, _):
        posted = client.post("/v1/toys", json={"scale": 0.5})
        assert posted.status_code == 202, posted.text
        job_id = posted.json()["id"]
        assert posted.headers["Location"].endswith(f"/v1/toys/{job_id}")
        done = wait_for(client, job_id, collection="toys")
        assert done["status"] == "succeeded", done
        assert done["summary"]["total_mass_kg"] == pytest.approx(0.5 * small_mass(), rel=1e-12)
        result = client.get(f"/v1/toys/{job_id}/result")
        assert result.status_code == 200
        assert result.json()["summary"] == done["summary"]
        listed = client.get("/v1/toys").json()
        assert [item["id"] for item in listed["items"]] == [job_id]
        bad = client.post("/v1/toys", json={"scale": "big"})
        assert bad.status_code == 422 and "scale" in bad.text
        # behind the same token as every route
        anonymous = client.get(f"/v1/toys/{job_id}", headers={"Authorization": ""})
        assert anonymous.status_code == 401


# ------------------------------------------------------------------ no kind is tested for
#: the modules that run or serve jobs of every kind
FRONT_ENDS = [
    "ropearm/jobs/pipeline.py",
    "ropearm/jobs/registry.py",
    "ropearm/cli/main.py",
    "ropearm/sweep/spec.py",
    "ropearm/sweep/tasks.py",
    "ropearm/sweep/runner.py",
    "service/runner.py",
    "service/views.py",
    "service/store.py",
    "service/executor.py",
    "service/middleware.py",
    "service/api/context.py",
    "service/api/collection.py",
    "service/api/routes/kinds.py",
]
SPEC_NAMES = {cls.__name__ for cls in jobs.JOB_TYPES.values()}


def kind_tests(source: str) -> list[str]:
    """The places in ``source`` that test a job's kind: ``isinstance`` against a job spec
    class, or a comparison of anything with a built-in kind's name."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Call) and getattr(node.func, "id", None) == "isinstance":
            names = {n.id for n in ast.walk(node.args[1]) if isinstance(n, ast.Name)}
            names |= {n.attr for n in ast.walk(node.args[1]) if isinstance(n, ast.Attribute)}
            if names & SPEC_NAMES:
                found.append(f"line {node.lineno}: isinstance against {sorted(names)}")
        if isinstance(node, ast.Compare):
            for side in (node.left, *node.comparators):
                items = side.elts if isinstance(side, ast.Tuple | ast.List | ast.Set) else [side]
                for item in items:
                    if isinstance(item, ast.Constant) and item.value in jobs.KINDS:
                        found.append(f"line {node.lineno}: compares with {item.value!r}")
    return found


def test_the_front_ends_never_test_for_a_kind():
    seen = {path: kind_tests((ROOT / path).read_text()) for path in FRONT_ENDS}
    assert {path: found for path, found in seen.items() if found} == {}


def test_the_kind_check_catches_a_kind_test():
    """The check itself: each way of naming a kind is reported."""
    for source in (
        "if isinstance(job, SimulationJob):\n    pass\n",
        "if isinstance(job, jobs.SweepJob | PlanJob):\n    pass\n",
        "x = kind == 'modal'\n",
        "x = 'sweep' != spec.kind\n",
        "x = job['kind'] in ('plan', 'fmu')\n",
    ):
        assert kind_tests(source), source
    assert kind_tests("x = kind == 'fmax-vs-stiffness'\n") == []


@pytest.mark.parametrize("name", jobs.KINDS)
def test_a_run_that_is_not_ok_fails_the_job_only_where_its_kind_says(tmp_path, name):
    """A diverged simulation or an unconverged plan fails its job with the run's message;
    an analysis without a step bound (and the others) succeeds, its result saying why."""
    from ropearm.service.runner import record_outcome
    from ropearm.service.store import JobStore

    store = JobStore(tmp_path)
    row, _ = store.create(name, {}, 0.0)
    store.set_status(row["id"], "running")
    kind = registry.get(name)
    record_outcome(store, row["id"], kind, jobs.JobOutcome(name, None, {"x": 1.0}, False, "why"))
    done = store.get(row["id"])
    expected = "failed" if name in ("simulation", "plan") else "succeeded"
    assert done["status"] == expected
    assert done["error"] == ("why" if expected == "failed" else None)
    assert done["summary"] == ({"x": 1.0} if name in ("simulation", "plan", "sweep") else None)


def test_a_kind_registered_in_the_server_reaches_its_job_processes(toy, tmp_path, monkeypatch):
    """A kind registered in the server's own process (no ROPEARM_JOB_KINDS): the executor
    hands its module to the job process, which runs the job."""
    from fastapi.testclient import TestClient
    from helpers_service import wait_for
    from ropearm.service.app import create_app
    from ropearm.service.settings import Settings

    monkeypatch.delenv("ROPEARM_JOB_KINDS", raising=False)
    app = create_app(Settings(data_dir=tmp_path, workers=1))
    with TestClient(app, base_url="http://127.0.0.1") as client:
        posted = client.post("/v1/toys", json={"scale": 2.0})
        assert posted.status_code == 202, posted.text
        done = wait_for(client, posted.json()["id"], collection="toys")
        assert done["status"] == "succeeded", done
        assert done["summary"]["total_mass_kg"] == pytest.approx(2.0 * small_mass(), rel=1e-12)
