"""Dynamics-core benchmark (issue 2): RHS, Pinocchio's aba, RK4 step, Example 1, builds.

Run: ``python benchmarks/bench_core.py [--json]``. Every figure is the median of several
repeats; the machine is printed with them. The cold build runs in a fresh cache directory in
a subprocess; the cached start is a new process that imports ropearm and loads the compiled
paper model from a warm cache.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import machine_info, print_machine

import ropearm
from ropearm.sim.state import example1_state
from ropearm.sim.tableaux import tableau


def median_time(fn, repeats: int) -> float:
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return statistics.median(out)


def bench_rhs(model: ropearm.Model) -> dict:
    x = example1_state(model)
    u = np.zeros(model.nu)
    lib = model.library
    n = 20000
    in_c = median_time(lambda: lib.repeat_ode(x, u, model.p, model.d, n), 7) / n
    n_py = 20000
    per_call = median_time(lambda: [lib.ode(x, u, model.p, model.d) for _ in range(n_py)], 5) / n_py
    return {"rhs_us_in_c": in_c * 1e6, "rhs_us_per_python_call": per_call * 1e6}


def bench_pinocchio(model: ropearm.Model) -> dict:
    import pinocchio as pin

    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
    from test_rigid_body_vs_pinocchio import pinocchio_model, to_pinocchio

    pm = pinocchio_model(model.description)
    pd = pm.createData()
    q, v = to_pinocchio(example1_state(model), model.topology.nq)
    tau = np.zeros(pm.nv)
    n = 20000
    aba = median_time(lambda: [pin.aba(pm, pd, q, v, tau) for _ in range(n)], 5) / n
    # the Python binding's own cost, from the cheapest call of the same shape
    overhead = median_time(lambda: [pin.neutral(pm) for _ in range(n)], 5) / n
    return {
        "pinocchio_aba_us_per_python_call": aba * 1e6,
        "pinocchio_neutral_us_per_python_call": overhead * 1e6,
        "pinocchio_aba_us_estimated_in_cpp": max(aba - overhead, 0.0) * 1e6,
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


def bench_builds() -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, ROPEARM_CACHE_DIR=tmp)
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", START], env=env, check=True, capture_output=True)
        cold = time.perf_counter() - t0
        starts, procs = [], []
        for _ in range(5):
            t0 = time.perf_counter()
            out = subprocess.run(
                [sys.executable, "-c", START], env=env, check=True, capture_output=True, text=True
            ).stdout
            procs.append(time.perf_counter() - t0)
            starts.append(float(out.strip()))
    return {
        "cold_build_s": cold,
        "cached_start_s": statistics.median(starts),
        "cached_start_process_s": statistics.median(procs),
    }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    model = ropearm.Model.from_preset("paper")
    figures = {}
    figures.update(bench_rhs(model))
    capstan = ropearm.Model(model.description, capstan=True)
    figures["rhs_us_in_c_capstan_variant"] = bench_rhs(capstan)["rhs_us_in_c"]
    figures.update(bench_pinocchio(model))
    figures["rhs_over_pinocchio_aba"] = (
        figures["rhs_us_in_c"] / figures["pinocchio_aba_us_per_python_call"]
    )
    figures.update(bench_rk4_step(model))
    figures.update(bench_example1(model))
    figures.update(bench_builds())
    if args.json:
        print(json.dumps({"machine": machine_info(), "figures": figures}, indent=2))
        return
    print_machine()
    print("paper preset: 30 links (60 joints), 50 connecting springs, 15 driving ropes")
    for k, v in figures.items():
        print(f"  {k:40s} {v:.4g}")


if __name__ == "__main__":
    main()
