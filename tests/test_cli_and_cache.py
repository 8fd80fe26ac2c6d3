"""The command line and the compiled-library cache (content hash, reuse across processes)."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

import ropearm
from ropearm.codegen.build import build_library
from ropearm.dynamics.topology import Topology
from ropearm.modal import modal_analysis
from ropearm.model import preset
from ropearm.sim.tableaux import tableau
from ropearm.stability import imaginary_axis_bound


def run_cli(*args: str, env: dict | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "ropearm", *args],
        capture_output=True,
        text=True,
        env=env,
        timeout=600,
    )


def test_simulate_json(tmp_path):
    """The JSON figures are those of the saved run: its conservation figures and tension
    extremes, exactly (the same arrays, the JSON round trip of a float is exact)."""
    out = tmp_path / "run.npz"
    proc = run_cli(
        "simulate",
        "--preset",
        "small",
        "--example",
        "1",
        "--t-end",
        "0.02",
        "--dt",
        "1e-4",
        "--json",
        "--out",
        str(out),
    )
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout)
    assert summary["steps"] == 200 and summary["diverged"] is False
    assert summary["sim_time_s"] == 0.02 and summary["dt"] == 1e-4
    result = ropearm.SimulationResult.load(out)
    assert result.times[-1] == summary["sim_time_s"] and result.steps == summary["steps"]
    conservation = result.conservation()
    assert conservation["max_rel_err_energy"] > 0.0  # a real figure, not a placeholder
    for key, value in conservation.items():
        assert summary[key] == value, key
    tension = result.output("tension")
    assert summary["min_tension_n"] == tension.min()
    assert summary["max_tension_n"] == tension.max()
    assert summary["min_tension_n"] < summary["max_tension_n"]  # the ropes do work


def test_cli_errors_name_the_field(tmp_path):
    proc = run_cli("simulate", "--preset", "small", "--dt", "-1", "--json")
    assert proc.returncode == 2
    assert "dt: must be in" in proc.stderr
    bad = preset("small").to_dict()
    bad["platform"]["mass_kg"] = -3
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(bad))
    proc = run_cli("simulate", "--model", str(path), "--json")
    assert proc.returncode == 2
    assert "platform.mass_kg: must be in (0.0, inf), got -3" in proc.stderr
    proc = run_cli("simulate", "--preset", "nope")
    assert proc.returncode == 2 and "known presets" in proc.stderr


def test_preset_show_json():
    proc = run_cli("preset", "show", "paper", "--json")
    assert proc.returncode == 0
    assert ropearm.ModelDescription.from_dict(json.loads(proc.stdout)) == preset("paper")


def test_cache_is_keyed_by_topology_and_reused_across_processes(tmp_path):
    env = dict(os.environ, ROPEARM_CACHE_DIR=str(tmp_path))
    script = (
        "import sys, ropearm; calls = []\n"
        "m = ropearm.Model(ropearm.preset('small'), progress=lambda s, f: calls.append(s))\n"
        "print(len(calls), m.built.key)\n"
    )

    def fresh_process() -> list[str]:
        return subprocess.run(
            [sys.executable, "-c", script],
            env=env,
            capture_output=True,
            text=True,
            check=True,
            timeout=600,
        ).stdout.split()

    first = fresh_process()
    second = fresh_process()
    assert int(first[0]) > 0  # a cold build reports progress
    assert int(second[0]) == 0  # the second process finds it in the cache
    assert first[1] == second[1]
    assert (tmp_path / first[1] / "libropearm_model.so").is_file()
    assert sorted(p.name for p in tmp_path.iterdir() if not p.name.endswith(".lock")) == [first[1]]
    small = preset("small")
    heavier = small.replace_values({"platform.mass_kg": 500.0})
    keys = {Topology.of(d).digest() for d in (small, heavier)}
    assert len(keys) == 1  # numbers are not topology
    assert Topology.of(small).digest() != Topology.of(small, capstan=True).digest()
    assert Topology.of(small).digest() != Topology.of(preset("paper")).digest()


def test_one_model_many_threads(small_model):
    """The compiled code keeps no global state: concurrent runs equal a serial run."""
    from concurrent.futures import ThreadPoolExecutor

    ref = ropearm.simulate(small_model, t_end=0.02, dt=1e-4).states
    with ThreadPoolExecutor(4) as pool:
        runs = list(
            pool.map(lambda _: ropearm.simulate(small_model, t_end=0.02, dt=1e-4).states, range(8))
        )
    for states in runs:
        assert np.array_equal(states, ref)
    assert build_library(small_model.topology).key == small_model.built.key


def test_modal_and_stability_json(small_model):
    """The CLI's figures are the library's: the frequencies of ``modal_analysis`` on the same
    model (to 1e-12 relative; the same code in another process), and the predicted step
    bound beta / (2 pi f_max) with beta from the RK4 tableau."""
    proc = run_cli("modal", "--preset", "small", "--json")
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    ref = modal_analysis(small_model)
    f = np.array(out["frequencies_hz"])
    assert np.allclose(f, ref.frequencies_hz, rtol=1e-12, atol=1e-12 * ref.f_max_hz)
    assert out["f_max_hz"] == pytest.approx(ref.f_max_hz, rel=1e-12)
    assert out["f_max_hz"] == f[-1] and out["n_rigid_body_modes"] == 6
    proc = run_cli(
        "modal", "--preset", "small", "--variant", "rigid-connecting", "--kd-scale", "2", "--json"
    )
    assert proc.returncode == 0, proc.stderr
    out2 = json.loads(proc.stdout)
    ref2 = modal_analysis(small_model, variant="rigid-connecting", kd_scale=2.0)
    for got, want in ((out2, ref2), (out2["reduced"], ref2.reduced)):
        assert np.allclose(
            got["frequencies_hz"], want.frequencies_hz, rtol=1e-12, atol=1e-12 * want.f_max_hz
        )
    assert out2["reduced"]["n_dof"] == 6 + 2 * 2
    proc = run_cli("stability", "--preset", "small", "--json")
    assert proc.returncode == 0, proc.stderr
    out3 = json.loads(proc.stdout)
    beta = imaginary_axis_bound(tableau("rk4"))
    assert out3["beta_imag"] == pytest.approx(beta, rel=1e-12)
    assert out3["f_max_hz"] == pytest.approx(ref.f_max_hz, rel=1e-12)
    assert out3["predicted_dt_max_s"] == pytest.approx(
        beta / (2 * math.pi * ref.f_max_hz), rel=1e-12
    )
    assert out3["measured_dt_max_s"] is None  # not asked for (no --measure)
    proc = run_cli("stability", "--preset", "small", "--method", "euler", "--measure")
    assert proc.returncode == 2 and "no stability interval" in proc.stderr
