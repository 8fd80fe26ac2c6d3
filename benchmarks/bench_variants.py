"""Rigid variants and implicit integration benchmark (issue 4).

Run: ``python benchmarks/bench_variants.py [--json PATH]``. Medians of 3 runs; the machine is
printed.

* RHS cost of every variant and formulation of the paper preset (in C, no call overhead);
* Numerical Example 2 as specified (rigid, motor tensions T0, dt = 0.1 s): CPU until the
  buckling instability stops it (see docs/rigid_variants.md);
* the stable analogue (rigid-connecting, elastic driving ropes): 100 s simulated;
* elastic Example 1: RK4 at its stability bound against the implicit midpoint rule at its
  largest step that keeps the tip within 1e-4 m of the RK4 reference (when no step of the
  list does, the benchmark says so and reports the smallest error it found).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np
from scipy.interpolate import CubicSpline

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import json_argument, print_machine, write_json

import ropearm
from ropearm.sim.state import EXAMPLE1_STATE, example2_inputs
from ropearm.stability import stability_analysis


def med(fn, n=3):
    return statistics.median(fn() for _ in range(n))


TIP_TOLERANCE_M = 1e-4
IMPLICIT_FACTORS = (10, 12, 15, 20, 30, 40)


def momentum_drift(res: ropearm.SimulationResult, name: str) -> tuple[float, float]:
    """Initial magnitude and largest deviation from it of output ``name`` (a 3-vector)."""
    s = res.output(name)
    return float(np.linalg.norm(s[0])), float(np.max(np.linalg.norm(s - s[0], axis=1)))


def drift_text(res: ropearm.SimulationResult) -> tuple[str, dict]:
    figures, parts = {}, []
    for key, name, unit in (
        ("linear", "linear_momentum", "kg m/s"),
        ("angular", "angular_momentum", "N m s"),
    ):
        p0, dev = momentum_drift(res, name)
        figures[f"{key}_momentum_drift_abs"] = dev
        figures[f"{key}_momentum_drift_rel"] = dev / p0 if p0 > 0 else None
        rel = f" ({dev / p0:.2e} of |p0| = {p0:.3g})" if p0 > 0 else " (initially zero)"
        parts.append(f"{key} {dev:.2e} {unit}{rel}")
    return ", ".join(parts), figures


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    json_argument(ap)
    args = ap.parse_args()
    desc = ropearm.preset("paper")
    print_machine()
    figures: dict = {}
    notes: list[str] = []
    rows = []
    for variant, form in (
        ("elastic", None),
        ("rigid-connecting", "reduced"),
        ("rigid-connecting", "expansion"),
        ("rigid", "reduced"),
        ("rigid", "expansion"),
    ):
        m = ropearm.Model(desc, variant=variant, formulation=form)
        x = ropearm.initial_state(m, EXAMPLE1_STATE)
        u = np.zeros(m.nu)
        n = 200 if form == "expansion" else 5000

        def rhs(m=m, x=x, u=u, n=n):
            t0 = time.perf_counter()
            m.library.repeat_ode(x, u, m.p, m.d, n)
            return (time.perf_counter() - t0) / n

        rows.append((f"{variant}/{m.formulation}", med(rhs) * 1e6))
    print("RHS of the paper preset (us, in C):")
    for name, us in rows:
        print(f"  {name:28s} {us:9.1f}")
        figures[f"rhs_us_{name}"] = us

    rigid = ropearm.Model(desc, variant="rigid")
    x0 = ropearm.initial_state(rigid, EXAMPLE1_STATE)

    def ex2():
        return ropearm.simulate(rigid, x0, t_end=100.0, dt=0.1, inputs=example2_inputs(rigid))

    r2 = ex2()
    ex2_cpu = med(lambda: ex2().cpu_s)
    print(
        f"Example 2 as specified (rigid, dt 0.1 s): stopped at t = {r2.times[-1]:.2f} s "
        f"({'diverged' if r2.diverged else 'ran'}), CPU {ex2_cpu * 1e3:.2f} ms"
    )
    figures.update(
        example2_stop_s=float(r2.times[-1]), example2_diverged=r2.diverged, example2_cpu_s=ex2_cpu
    )

    rc = ropearm.Model(desc, variant="rigid-connecting")
    xr = ropearm.initial_state(rc, EXAMPLE1_STATE)
    f_rc = stability_analysis(rc.with_variant("elastic"), variant="rigid-connecting")
    dt_rc = 0.9 * f_rc.extra["reduced_predicted_dt_max_s"]

    def rc_run():
        return ropearm.simulate(rc, xr, t_end=100.0, dt=dt_rc, decimation=100)

    r = rc_run()
    rc_cpu = med(lambda: rc_run().cpu_s)
    drift, drift_figures = drift_text(r)
    print(
        f"rigid-connecting (reduced), 100 s at dt = {dt_rc:.4g} s (0.9 x its RK4 bound): "
        f"CPU {rc_cpu:.3f} s"
    )
    print(f"  momentum drift over the 100 s: {drift}")
    figures.update(rigid_connecting_dt_s=dt_rc, rigid_connecting_cpu_s=rc_cpu, **drift_figures)

    el = ropearm.Model(desc)
    bound = stability_analysis(el).predicted_dt_max_s
    xe = ropearm.example1_state(el)
    ref = ropearm.simulate(el, xe, t_end=1.0, dt=3e-4, decimation=1)
    spline = CubicSpline(ref.times, ref.output("tip_position"))
    rk4_cpu = med(lambda: ropearm.simulate(el, xe, t_end=1.0, dt=0.99 * bound, decimation=10).cpu_s)
    print(f"Example 1, RK4 at 0.99 x its bound ({0.99 * bound:.3e} s): CPU {rk4_cpu:.3f} s")
    figures.update(rk4_dt_s=0.99 * bound, rk4_cpu_s=rk4_cpu)
    best, tried = None, []
    for factor in IMPLICIT_FACTORS:
        dt = factor * bound
        res = ropearm.simulate(el, xe, t_end=1.0, dt=dt, method="implicit-midpoint")
        err = float(np.max(np.abs(res.output("tip_position") - spline(res.times))))
        tried.append((factor, err, res.diverged))
        if err <= TIP_TOLERANCE_M and not res.diverged:
            best = (factor, dt, err)
    if best is None:
        listed = ", ".join(f"{f} x: {'diverged' if d else f'{e:.1e} m'}" for f, e, d in tried)
        note = (
            f"implicit midpoint: no step of {list(IMPLICIT_FACTORS)} x the RK4 bound keeps "
            f"the tip within {TIP_TOLERANCE_M:g} m ({listed}); no speed-up measured"
        )
        print(f"Example 1, {note}")
        notes.append(note)
        figures.update(implicit_factor=None, implicit_cpu_s=None, implicit_speedup=None)
    else:
        factor, dt, err = best
        imp_cpu = med(
            lambda: ropearm.simulate(el, xe, t_end=1.0, dt=dt, method="implicit-midpoint").cpu_s
        )
        print(
            f"Example 1, implicit midpoint at {factor} x the RK4 bound ({dt:.3e} s, tip error "
            f"{err:.1e} m): CPU {imp_cpu:.3f} s, speed-up {rk4_cpu / imp_cpu:.1f} x"
        )
        figures.update(
            implicit_factor=factor,
            implicit_dt_s=dt,
            implicit_tip_error_m=err,
            implicit_cpu_s=imp_cpu,
            implicit_speedup=rk4_cpu / imp_cpu,
        )
    write_json(args.json, "bench_variants", figures, notes)


if __name__ == "__main__":
    main()
