"""Scale benchmark (issue 15): how build time, generated code and step cost grow with the arm.

Run: ``python benchmarks/bench_scale.py [--sizes 2x3,5x6,10x6,10x12,20x6] [--variant elastic]
[--codegen auto|unrolled|looped] [--json PATH]``. For every ``G x n`` arm
(``ropearm.model.presets.rope_arm(n_groups=G, links_per_group=n)``): the code generation
mode, the cold build in a fresh cache (graph, C generation, compile; wall seconds), the size
of the generated C and of the library, the RHS in a C loop (``repeat_ode``, median of 5) and
the RK4 step from runs with little output (the difference of a run and one twice as long,
medians of 3, so the per-call setup cancels), and the step per (DOF + rope divisions), the
figure issue 15 wants constant. Prints the machine.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import json_argument, median_time, print_machine, write_json

DEFAULT_SIZES = "2x3,5x6,10x6,10x12,20x6"


def _sizes(text: str) -> list[tuple[int, int]]:
    out = []
    for item in text.split(","):
        g, _, n = item.strip().partition("x")
        out.append((int(g), int(n)))
    return out


def bench_size(groups: int, links: int, variant: str, codegen: str) -> dict:
    """The figures of one arm, built cold in a cache of its own (``codegen``: ``auto`` lets
    the model choose by size)."""
    import ropearm
    from ropearm.model.presets import rope_arm
    from ropearm.sim.state import example1_state

    os.environ["ROPEARM_CACHE_DIR"] = tempfile.mkdtemp(prefix="ropearm-scale-")
    desc = rope_arm(n_groups=groups, links_per_group=links, name=f"arm{groups}x{links}")
    t0 = time.perf_counter()
    model = ropearm.Model(desc, variant=variant, codegen=None if codegen == "auto" else codegen)
    build_s = time.perf_counter() - t0
    top = model.topology
    divisions = sum(len(bodies) - 1 for bodies in top.rope_bodies)
    directory = model.built.directory
    c_bytes = sum(p.stat().st_size for p in directory.glob("ropearm_*.c"))
    x = example1_state(model)
    u = np.zeros(model.nu)
    lib = model.library
    n = max(200, int(2e5 / (top.nv + divisions)))
    rhs_s = median_time(lambda: lib.repeat_ode(x, u, model.p, model.d, n), 5) / n
    steps = max(200, int(2e5 / (top.nv + divisions)))
    dt = 1e-5  # far below every bound: the cost of a step, not its stability

    def run(n_steps: int):
        return lambda: ropearm.simulate(model, x, t_end=n_steps * dt, dt=dt, decimation=n_steps)

    # the difference of a run and one twice as long: the per-call setup cancels
    step_s = (median_time(run(2 * steps), 3) - median_time(run(steps), 3)) / steps
    return {
        "arm": f"{groups}x{links}",
        "codegen": top.codegen,
        "links": top.n_links,
        "dof": top.nv,
        "rope_divisions": divisions,
        "cold_build_s": build_s,
        "generated_c_bytes": c_bytes,
        "library_bytes": model.built.path.stat().st_size,
        "ode_instructions": model.built.meta["instructions"]["ode"],
        "rhs_us": rhs_s * 1e6,
        "rk4_step_us": step_s * 1e6,
        "rk4_step_ns_per_dof_plus_division": step_s * 1e9 / (top.nv + divisions),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--sizes", default=DEFAULT_SIZES, help=f"G x n arms (default {DEFAULT_SIZES})")
    ap.add_argument("--variant", default="elastic", help="model variant (default elastic)")
    ap.add_argument(
        "--codegen",
        default="auto",
        choices=["auto", "unrolled", "looped"],
        help="generated code (default auto: chosen by size)",
    )
    json_argument(ap)
    args = ap.parse_args()
    print_machine()
    rows = []
    print(
        "| G x n | code | links | DOF | rope divisions | cold build | generated C | ODE graph ops "
        "| RHS | RK4 step | step per (DOF + divisions) |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for groups, links in _sizes(args.sizes):
        r = bench_size(groups, links, args.variant, args.codegen)
        rows.append(r)
        print(
            f"| {r['arm']} | {r['codegen']} | {r['links']} | {r['dof']} | {r['rope_divisions']} | "
            f"{r['cold_build_s']:.1f} s | {r['generated_c_bytes'] / 1e6:.2f} MB | "
            f"{r['ode_instructions']:,} | {r['rhs_us']:.1f} us | "
            f"{r['rk4_step_us']:.1f} us | {r['rk4_step_ns_per_dof_plus_division']:.1f} ns |",
            flush=True,
        )
    figures = {
        f"{r['arm']}_{k}": v for r in rows for k, v in r.items() if k not in ("arm", "codegen")
    }
    write_json(args.json, "bench_scale", figures)


if __name__ == "__main__":
    main()
