"""Scale benchmark (issue 15): how build time, generated code and step cost grow with the arm.

Run: ``python benchmarks/bench_scale.py [--sizes 2x3,5x6,10x6,10x12,20x6] [--variant elastic]
[--codegen auto|unrolled|looped] [--rounds 10] [--reference 5x6] [--json PATH]``.

For every ``G x n`` arm (``ropearm.model.presets.rope_arm(n_groups=G, links_per_group=n)``):
the code generation mode, the cold build in a fresh cache (graph, C generation, compile;
wall seconds), the size of the generated C and of the library, the RHS in a C loop
(``repeat_ode``), the RK4 step from runs with little output (a long run less a run of one
step, so the per-call setup cancels) and the step per (DOF + rope divisions), the figure
issue 15 wants constant, with its ratio to the reference arm's.

The arms are built first, then measured round-robin (``--rounds``), and every figure is
from the least times over all rounds: on a shared machine noise only adds time, and a
difference of two noisy medians can even order the arms wrongly. The setup (1-6 ms, about
a tenth of a long run) is taken from a run of one step, short enough to repeat often; a
difference of two long runs of different lengths doubles the noise instead, and gave steps
shorter than four right-hand sides on this machine. The step ratio is also
taken within each round and its range printed, the spread of the machine. The RHS per
element over the reference arm's is printed too: it has no per-call setup to cancel.
Prints the machine.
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
from machine import json_argument, min_time, print_machine, write_json

DEFAULT_SIZES = "2x3,5x6,10x6,10x12,20x6"


def _sizes(text: str) -> list[tuple[int, int]]:
    out = []
    for item in text.split(","):
        g, _, n = item.strip().partition("x")
        out.append((int(g), int(n)))
    return out


def build_size(groups: int, links: int, variant: str, codegen: str) -> dict:
    """One arm built cold in a cache of its own (``codegen``: ``auto`` lets the model
    choose by size): the model and the figures of its build."""
    import ropearm
    from ropearm.model.presets import rope_arm

    os.environ["ROPEARM_CACHE_DIR"] = tempfile.mkdtemp(prefix="ropearm-scale-")
    desc = rope_arm(n_groups=groups, links_per_group=links, name=f"arm{groups}x{links}")
    t0 = time.perf_counter()
    model = ropearm.Model(desc, variant=variant, codegen=None if codegen == "auto" else codegen)
    build_s = time.perf_counter() - t0
    top = model.topology
    divisions = sum(len(bodies) - 1 for bodies in top.rope_bodies)
    directory = model.built.directory
    return {
        "model": model,
        "arm": f"{groups}x{links}",
        "codegen": top.codegen,
        "links": top.n_links,
        "dof": top.nv,
        "rope_divisions": divisions,
        "elements": top.nv + divisions,
        "cold_build_s": build_s,
        "generated_c_bytes": sum(p.stat().st_size for p in directory.glob("ropearm_*.c")),
        "library_bytes": model.built.path.stat().st_size,
        "ode_instructions": model.built.meta["instructions"]["ode"],
    }


def measure_round(arm: dict) -> tuple[float, float, float]:
    """One round of one built arm: the RHS (s, the least of 5 C loops), the least of 9 runs
    of one RK4 step (s, the per-call setup) and the least of 3 runs of ``2 n`` steps with
    little output (s)."""
    import ropearm
    from ropearm.sim.state import example1_state

    model = arm["model"]
    x = example1_state(model)
    u = np.zeros(model.nu)
    lib = model.library
    n = arm["steps"]
    rhs_s = min_time(lambda: lib.repeat_ode(x, u, model.p, model.d, n), 5) / n
    dt = 1e-5  # far below every bound: the cost of a step, not its stability

    def run(n_steps: int):
        return lambda: ropearm.simulate(model, x, t_end=n_steps * dt, dt=dt, decimation=n_steps)

    return rhs_s, min_time(run(1), 9), min_time(run(2 * n), 3)


def _step(times: tuple[float, float, float], arm: dict) -> float:
    """The RK4 step (s) from one ``measure_round`` result of ``arm``."""
    return (times[2] - times[1]) / (2 * arm["steps"] - 1)


def measure(arms: list[dict], rounds: int, ref: int) -> None:
    """RHS and RK4 step of every arm, measured round-robin ``rounds`` times.

    The figures are from the least times over all rounds (noise only adds time): the RHS,
    the step, and the step and RHS per (DOF + divisions) over those of arm ``ref``. The
    range of the step ratio taken within each round shows the spread.
    """
    for arm in arms:
        arm["steps"] = max(200, int(2e5 / arm["elements"]))  # RHS calls per loop, steps per run
    per_round = [[measure_round(arm) for arm in arms] for _ in range(rounds)]
    least = [tuple(min(r[i][k] for r in per_round) for k in range(3)) for i in range(len(arms))]

    def per_element(times: tuple[float, float, float], i: int) -> tuple[float, float]:
        """RHS and RK4 step (s) per (DOF + divisions) of arm ``i`` from ``times``."""
        return times[0] / arms[i]["elements"], _step(times, arms[i]) / arms[i]["elements"]

    ref_rhs, ref_step = per_element(least[ref], ref)
    for i, arm in enumerate(arms):
        rhs, step = per_element(least[i], i)
        ratio = [per_element(r[i], i)[1] / per_element(r[ref], ref)[1] for r in per_round]
        arm.update(
            {
                "rhs_us": least[i][0] * 1e6,
                "rk4_step_us": _step(least[i], arm) * 1e6,
                "rk4_step_ns_per_dof_plus_division": step * 1e9,
                "per_element_over_reference": step / ref_step,
                "rhs_per_element_over_reference": rhs / ref_rhs,
                "per_element_over_reference_range": [min(ratio), max(ratio)],
            }
        )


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
    ap.add_argument(
        "--rounds", type=int, default=10, help="round-robin measurement rounds (default 10)"
    )
    ap.add_argument(
        "--reference", default="5x6", help="the arm the step per element is compared with"
    )
    json_argument(ap)
    args = ap.parse_args()
    print_machine()
    arms = [build_size(g, n, args.variant, args.codegen) for g, n in _sizes(args.sizes)]
    names = [a["arm"] for a in arms]
    ref = names.index(args.reference) if args.reference in names else 0
    measure(arms, args.rounds, ref)
    reference = names[ref]
    print(
        "| G x n | code | links | DOF | rope divisions | cold build | generated C | ODE graph ops "
        f"| RHS | RK4 step | step per (DOF + divisions) | over {reference}'s (range in a round) "
        f"| RHS per element over {reference}'s |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in arms:
        lo, hi = r["per_element_over_reference_range"]
        print(
            f"| {r['arm']} | {r['codegen']} | {r['links']} | {r['dof']} | {r['rope_divisions']} | "
            f"{r['cold_build_s']:.1f} s | {r['generated_c_bytes'] / 1e6:.2f} MB | "
            f"{r['ode_instructions']:,} | {r['rhs_us']:.1f} us | "
            f"{r['rk4_step_us']:.1f} us | {r['rk4_step_ns_per_dof_plus_division']:.1f} ns | "
            f"{r['per_element_over_reference']:.2f} ({lo:.2f}-{hi:.2f}) | "
            f"{r['rhs_per_element_over_reference']:.2f} |",
            flush=True,
        )
    skip = ("arm", "codegen", "model", "steps", "per_element_over_reference_range")
    figures = {f"{r['arm']}_{k}": v for r in arms for k, v in r.items() if k not in skip}
    write_json(args.json, "bench_scale", figures)


if __name__ == "__main__":
    main()
