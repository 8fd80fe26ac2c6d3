"""Dynamics-core benchmark (issue 2): RHS, Pinocchio's aba, RK4 step, Example 1, builds.

Run: ``python benchmarks/bench_core.py [--json PATH]``. Every figure is the median of
several repeats; the machine is printed with them. The RHS and Pinocchio's ``aba`` are
timed in turn, round by round, and their ratios are the medians of the per-round ratios. The
cold builds (3) run each in a fresh cache directory in a new process; the cached start is a
new process that imports ropearm and loads the compiled paper model from a warm cache.

The RHS is compared with Pinocchio's ``aba`` like with like, twice: per call from Python
(``model.library.ode`` against ``pin.aba``, each called in a Python loop), and per call in a
compiled loop (``model.library.repeat_ode``, a C loop, against ``pin.abaInParallel`` with one
thread over a batch of the same configuration, a C++ loop). Pinocchio's chain has no ropes or
springs: it is the rigid-body part of the same 30-link arm.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import json_argument, median_time, paired_times, print_machine, write_json

import ropearm
from ropearm.sim.state import example1_state
from ropearm.sim.tableaux import tableau


def rhs_loops(model: ropearm.Model, n: int) -> tuple:
    """Two timed functions of ``n`` right-hand sides at Example 1's start: in a C loop
    (``repeat_ode``) and per Python call (``ode``)."""
    x = example1_state(model)
    u = np.zeros(model.nu)
    lib = model.library

    def in_c():
        lib.repeat_ode(x, u, model.p, model.d, n)

    def per_call():
        for _ in range(n):
            lib.ode(x, u, model.p, model.d)

    return in_c, per_call


def pinocchio_loops(model: ropearm.Model, n: int) -> tuple:
    """Two timed functions of ``n`` Pinocchio ``aba`` calls on the same chain without ropes
    at the same state: in a compiled loop (one thread of the batched ``abaInParallel`` over
    ``n`` copies of the state) and per Python call."""
    import pinocchio as pin

    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
    from test_rigid_body_vs_pinocchio import pinocchio_model, to_pinocchio

    pm = pinocchio_model(model.description)
    pd = pm.createData()
    q, v = to_pinocchio(example1_state(model), model.topology.nq)
    tau = np.zeros(pm.nv)
    pool = pin.ModelPool(pm, 1)
    qs, vs, taus = (np.asfortranarray(np.repeat(a[:, None], n, axis=1)) for a in (q, v, tau))
    acc = np.zeros((pm.nv, n), order="F")
    ref = pin.aba(pm, pd, q, v, tau)
    pin.abaInParallel(1, pool, qs, vs, taus, acc)
    assert np.allclose(acc[:, -1], ref, rtol=1e-12, atol=1e-12)  # the same computation

    def in_loop():
        pin.abaInParallel(1, pool, qs, vs, taus, acc)

    def per_call():
        for _ in range(n):
            pin.aba(pm, pd, q, v, tau)

    return in_loop, per_call


def bench_rhs_and_pinocchio(model: ropearm.Model, n: int = 20000, rounds: int = 9) -> dict:
    """The RHS and Pinocchio's ``aba`` timed in turn (:func:`paired_times`), in compiled
    loops and per Python call (us per call; the ratios are medians of per-round ratios)."""
    rhs_c, rhs_py = rhs_loops(model, n)
    aba_c, aba_py = pinocchio_loops(model, n)
    c_rhs, c_aba, c_ratio = paired_times(rhs_c, aba_c, rounds)
    py_rhs, py_aba, py_ratio = paired_times(rhs_py, aba_py, rounds)
    return {
        "rhs_us_in_c": c_rhs / n * 1e6,
        "rhs_us_per_python_call": py_rhs / n * 1e6,
        "pinocchio_aba_us_per_python_call": py_aba / n * 1e6,
        "pinocchio_aba_us_in_compiled_loop": c_aba / n * 1e6,
        "rhs_over_pinocchio_aba_python_call": py_ratio,
        "rhs_over_pinocchio_aba_compiled_loop": c_ratio,
    }


def bench_rk4_step(model: ropearm.Model) -> dict:
    x0 = example1_state(model)
    sched = ropearm.InputSchedule.parse(None, model.topology.n_ropes)
    table = sched.encode()
    n = 3000

    def run():
        x = x0.copy()
        model.library.integrate(
            model.p,
            model.d,
            x,
            0.0,
            3e-4,
            1,
            n,
            table,
            model.topology.n_ropes,
            tableau("rk4").arrays(),
            1e30,
        )

    return {"rk4_step_us": median_time(run, 7) / n * 1e6}


def bench_example1(model: ropearm.Model) -> dict:
    cpu = []
    for _ in range(5):
        r = ropearm.simulate(model, example1_state(model), t_end=1.0, dt=3e-4, decimation=10)
        cpu.append(r.cpu_s)
    c = statistics.median(cpu)
    return {"example1_cpu_s": c, "example1_real_time_factor": 1.0 / c, **r.conservation()}


START = (
    "import time; t0 = time.perf_counter(); import ropearm; "
    "m = ropearm.Model(ropearm.preset('paper')); print(time.perf_counter() - t0)"
)


def bench_builds(cold_runs: int = 3) -> dict:
    """Cold builds of the paper preset, each a new process in a fresh cache (s; median, least
    and largest of ``cold_runs``), and starts of a new process with the cache warm."""
    colds = []
    for _ in range(cold_runs):
        with tempfile.TemporaryDirectory() as tmp:
            env = dict(os.environ, ROPEARM_CACHE_DIR=tmp)
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-c", START], env=env, check=True, capture_output=True)
            colds.append(time.perf_counter() - t0)
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, ROPEARM_CACHE_DIR=tmp)
        subprocess.run([sys.executable, "-c", START], env=env, check=True, capture_output=True)
        starts, procs = [], []
        for _ in range(5):
            t0 = time.perf_counter()
            out = subprocess.run(
                [sys.executable, "-c", START], env=env, check=True, capture_output=True, text=True
            ).stdout
            procs.append(time.perf_counter() - t0)
            starts.append(float(out.strip()))
    return {
        "cold_build_s": statistics.median(colds),
        "cold_build_min_s": min(colds),
        "cold_build_max_s": max(colds),
        "cached_start_s": statistics.median(starts),
        "cached_start_process_s": statistics.median(procs),
    }


LABELS = {
    "rhs_us_in_c": "RHS, paper preset, in a C loop (repeat_ode), us",
    "rhs_us_per_python_call": "RHS, paper preset, per Python call (ode), us",
    "rhs_us_in_c_capstan_variant": "RHS, capstan-friction variant, in a C loop, us",
    "pinocchio_aba_us_per_python_call": "Pinocchio aba, no ropes, per Python call, us",
    "pinocchio_aba_us_in_compiled_loop": "Pinocchio aba, no ropes, in a C++ loop, us",
    "rhs_over_pinocchio_aba_python_call": "RHS / aba, both per Python call",
    "rhs_over_pinocchio_aba_compiled_loop": "RHS / aba, both in a compiled loop",
    "rk4_step_us": "one RK4 step of the paper preset, us",
    "example1_cpu_s": "Example 1 (1 s, dt 3e-4 s, RK4), CPU s",
    "example1_real_time_factor": "Example 1, simulated / CPU time",
    "max_rel_err_linear_momentum": "Example 1, relative drift of the linear momentum",
    "max_rel_err_angular_momentum": "Example 1, relative drift of the angular momentum",
    "max_rel_err_energy": "Example 1, relative drift of the energy",
    "cold_build_s": "cold build in a fresh cache (new process), median of 3, s",
    "cold_build_min_s": "the least of those cold builds, s",
    "cold_build_max_s": "the largest of those cold builds, s",
    "cached_start_s": "import + load the compiled paper model, warm cache, s",
    "cached_start_process_s": "the same as a whole new process, s",
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    json_argument(ap)
    args = ap.parse_args()
    print_machine()
    model = ropearm.Model.from_preset("paper")
    figures = {}
    figures.update(bench_rhs_and_pinocchio(model))
    capstan = ropearm.Model(model.description, capstan=True)
    n = 20000
    figures["rhs_us_in_c_capstan_variant"] = median_time(rhs_loops(capstan, n)[0], 7) / n * 1e6
    figures.update(bench_rk4_step(model))
    figures.update(bench_example1(model))
    figures.update(bench_builds())
    print("paper preset: 30 links (60 joints), 50 connecting springs, 15 driving ropes")
    for k, v in figures.items():
        print(f"  {k:40s} {v:10.4g}  {LABELS.get(k, '')}")
    write_json(args.json, "bench_core", figures)


if __name__ == "__main__":
    main()
