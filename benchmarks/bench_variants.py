"""Rigid variants and implicit integration benchmark (issue 4).

Run: ``python benchmarks/bench_variants.py``. Medians of 3 runs; the machine is printed.

* RHS cost of every variant and formulation of the paper preset (in C, no call overhead);
* Numerical Example 2 as specified (rigid, motor tensions T0, dt = 0.1 s): CPU until the
  buckling instability stops it (see docs/rigid_variants.md);
* the stable analogue (rigid-connecting, elastic driving ropes): 100 s simulated;
* elastic Example 1: RK4 at its stability bound against the implicit midpoint rule at its
  largest step that keeps the tip within 1e-4 m of the RK4 reference.
"""

from __future__ import annotations

import statistics
import sys
import time
from pathlib import Path

import numpy as np
from scipy.interpolate import CubicSpline

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import print_machine

import ropearm
from ropearm.sim.state import EXAMPLE1_STATE, example2_inputs
from ropearm.stability import stability_analysis


def med(fn, n=3):
    return statistics.median(fn() for _ in range(n))


def main() -> None:
    desc = ropearm.preset("paper")
    print_machine()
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

    rigid = ropearm.Model(desc, variant="rigid")
    x0 = ropearm.initial_state(rigid, EXAMPLE1_STATE)

    def ex2():
        return ropearm.simulate(rigid, x0, t_end=100.0, dt=0.1, inputs=example2_inputs(rigid))

    r2 = ex2()
    print(
        f"Example 2 as specified (rigid, dt 0.1 s): stopped at t = {r2.times[-1]:.2f} s "
        f"({'diverged' if r2.diverged else 'ran'}), CPU {med(lambda: ex2().cpu_s) * 1e3:.2f} ms"
    )

    rc = ropearm.Model(desc, variant="rigid-connecting")
    xr = ropearm.initial_state(rc, EXAMPLE1_STATE)
    f_rc = stability_analysis(rc.with_variant("elastic"), variant="rigid-connecting")
    dt_rc = 0.9 * f_rc.extra["reduced_predicted_dt_max_s"]

    def rc_run():
        return ropearm.simulate(rc, xr, t_end=100.0, dt=dt_rc, decimation=100)

    r = rc_run()
    print(
        f"rigid-connecting (reduced), 100 s at dt = {dt_rc:.4g} s (0.9 x its RK4 bound): "
        f"CPU {med(lambda: rc_run().cpu_s):.3f} s, momentum drift "
        f"{r.conservation()['max_rel_err_angular_momentum']:.2e}"
    )

    el = ropearm.Model(desc)
    bound = stability_analysis(el).predicted_dt_max_s
    xe = ropearm.example1_state(el)
    ref = ropearm.simulate(el, xe, t_end=1.0, dt=3e-4, decimation=1)
    spline = CubicSpline(ref.times, ref.output("tip_position"))
    rk4_cpu = med(lambda: ropearm.simulate(el, xe, t_end=1.0, dt=0.99 * bound, decimation=10).cpu_s)
    best = None
    for factor in (10, 12, 15, 20, 30, 40):
        dt = factor * bound
        res = ropearm.simulate(el, xe, t_end=1.0, dt=dt, method="implicit-midpoint")
        err = float(np.max(np.abs(res.output("tip_position") - spline(res.times))))
        if err <= 1e-4 and not res.diverged:
            best = (factor, dt, err)
    factor, dt, err = best
    imp_cpu = med(
        lambda: ropearm.simulate(el, xe, t_end=1.0, dt=dt, method="implicit-midpoint").cpu_s
    )
    print(f"Example 1, RK4 at 0.99 x its bound ({0.99 * bound:.3e} s): CPU {rk4_cpu:.3f} s")
    print(
        f"Example 1, implicit midpoint at {factor} x the RK4 bound ({dt:.3e} s, tip error "
        f"{err:.1e} m): CPU {imp_cpu:.3f} s, speed-up {rk4_cpu / imp_cpu:.1f} x"
    )


if __name__ == "__main__":
    main()
