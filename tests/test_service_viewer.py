"""The service's jobs as the viewer sees them (``ropearm serve``): the job list with the
job core's labels, and a job's finished or partial result, read through the real store."""

from __future__ import annotations

import shutil

from ropearm.service.store import JobStore
from ropearm.service.viewer_source import viewer_source

import ropearm
from ropearm import jobs


def submit(store: JobStore, kind: str, fields: dict) -> str:
    job = jobs.parse(kind, fields)
    checked = jobs.check(job)
    row, _ = store.create(kind, checked.spec, checked.size, label=jobs.label(job))
    return row["id"]


def test_job_list_labels_name_the_preset_and_the_run(tmp_path):
    """The label names the preset, the variant and the simulated time of each job (it read
    'model, t_end 1 s' for every job when the viewer guessed from store rows)."""
    store = JobStore(tmp_path)
    a = submit(store, "simulation", {"preset": "small", "t_end": 0.25, "dt": 1e-4})
    b = submit(store, "simulation", {"preset": "paper", "variant": "rigid", "t_end": 2.0})
    submit(store, "modal", {"preset": "small"})  # not a simulation: not listed
    entries = viewer_source(store).list_jobs()
    assert [e["id"] for e in entries] == [b, a]  # newest first
    assert entries[1]["label"] == "small, elastic, t_end 0.25 s"
    assert entries[0]["label"] == "paper, rigid, t_end 2 s"
    assert entries[1]["status"] == "queued" and entries[1]["t_end"] == 0.25


def test_finished_and_partial_results_are_read_from_the_store(tmp_path, small_model):
    res = ropearm.simulate(small_model, t_end=0.01, dt=1e-4, decimation=10)
    run = res.save(tmp_path / "run.npz")
    store = JobStore(tmp_path / "data")
    done = submit(store, "simulation", {"preset": "small", "t_end": 0.01, "dt": 1e-4})
    running = submit(store, "simulation", {"preset": "small", "t_end": 0.01, "dt": 1e-4})
    src = viewer_source(store)
    assert src.load(done) is None and src.load(running) is None  # nothing written yet
    shutil.copy(run, store.result_path(done))
    shutil.copy(run, store.partial_path(running))
    assert src.load(done).times.size == src.load(running).times.size == res.times.size
    assert src.load(done) is src.load(done)  # cached while the file is unchanged
