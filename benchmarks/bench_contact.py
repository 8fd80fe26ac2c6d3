"""Contact benchmark (issue 30): what obstacles cost, and the pressed-tip example.

Run: ``python benchmarks/bench_contact.py [--rounds 7] [--json PATH]``.

* the RHS (``repeat_ode``, C loop) of the paper arm with 4 and 20 box obstacles near it
  against the arm alone, and its RK4 step (a run of ``--calls`` steps at 0.1 ms from
  Example 1's state, one output), paired round by round (the ratio's median; goal for 4
  boxes: the RK4 step at most 1.3 x);
* the cold build (graph, C generation, compile) with 4 boxes against without, each in a
  fresh cache (goal: at most 1.5 x);
* the pressed-tip example of docs/contact.md (the small preset's tip pushed into a wall by
  5 N for 1 s): its CPU time, and the contact frequency at the 10 N reference force against
  the arm's highest mode and the RK4 step bound.

Prints the machine.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import json_argument, paired_times, print_machine, write_json


def boxes(n: int, tip_z: float) -> list[dict]:
    """``n`` boxes around the paper arm, 5 to 30 mm clear of it (the gap of MODEL.md 7)."""
    out = []
    for i in range(n):
        angle = 2 * math.pi * i / n
        z = 0.6 + (tip_z - 0.6) * (i + 0.5) / n
        r = 0.02 + 0.005 + 0.025 * (i % 2) + 0.05
        out.append(
            {"name": f"box{i}", "shape": "box", "half_extents_m": [0.05, 0.08, 0.1],
             "position_m": [r * math.cos(angle), r * math.sin(angle), z],
             "quaternion_wxyz": [math.cos(angle / 2), 0, 0, math.sin(angle / 2)]}
        )  # fmt: skip
    return out


def with_obstacles(desc, obstacles: list[dict]):
    from ropearm.model import ModelDescription

    data = desc.to_dict()
    data["environment"] = {"obstacles": obstacles}
    return ModelDescription.from_dict(data)


def cold_build(desc) -> tuple[object, float]:
    import ropearm

    os.environ["ROPEARM_CACHE_DIR"] = tempfile.mkdtemp(prefix="ropearm-contact-")
    t0 = time.perf_counter()
    model = ropearm.Model(desc, codegen="unrolled")
    return model, time.perf_counter() - t0


def rhs_timer(model, n: int):
    from ropearm.sim.state import example1_state

    x = example1_state(model)
    u = model.zero_input()

    def run() -> None:
        model.library.repeat_ode(x, u, model.p, model.d, n)

    return run


def rk4_timer(model, steps: int):
    """RK4 steps at 1e-4 s with one output at the end, from the straight arm at rest beside
    the boxes (Example 1's velocities would carry it into the 5 mm gaps within the run, and
    the cost of pairs in contact range is not what this figure is about)."""
    import ropearm

    x0 = np.zeros(model.nx)
    x0[3] = 1.0

    def run() -> None:
        res = ropearm.simulate(model, x0, t_end=steps * 1e-4, dt=1e-4, decimation=steps)
        assert not (model.topology.obstacles and res.output("max_contact_force").max() > 0)

    return run


def pressed_tip() -> dict:
    """The small preset's tip pushed into a wall by 5 N for 1 s at the automatic step."""
    import ropearm
    from ropearm.model import preset
    from ropearm.stability import auto_step, contact_frequency_hz, stability_analysis

    wall = {"name": "wall", "shape": "halfspace", "position_m": [0, 0, 0.98],
            "quaternion_wxyz": [0, 1, 0, 0], "contact": {"damping_s_per_m": 2000.0}}  # fmt: skip
    desc = with_obstacles(preset("small"), [wall])
    model = ropearm.Model(desc)
    x0 = np.zeros(model.nx)
    x0[3] = 1.0
    dt = auto_step(model)
    res = ropearm.simulate(model, x0, t_end=1.0, dt=dt, inputs={"tip_force": [0, 0, 5.0]})
    modal = stability_analysis(model, "rk4")
    f_c = contact_frequency_hz(desc)
    return {
        "pressed_tip_cpu_s": res.cpu_s,
        "pressed_tip_steps": res.steps,
        "pressed_tip_dt_s": dt,
        "pressed_tip_penetration_m": -float(res.output("min_clearance")[-1]),
        "pressed_tip_force_n": float(res.output("max_contact_force")[-1]),
        "contact_frequency_hz": f_c,
        "arm_f_max_hz": modal.f_max_hz,
        "rk4_bound_arm_s": modal.predicted_dt_max_s,
        "rk4_bound_contact_s": modal.beta_imag / (2 * math.pi * f_c),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--calls", type=int, default=2000, help="right-hand sides per timing")
    json_argument(ap)
    args = ap.parse_args()
    print_machine()
    from ropearm.model import preset

    paper = preset("paper")
    tip_z = paper.mount.position_m[2] + sum(lk.length_m for lk in paper.links)
    alone, build_alone = cold_build(paper)
    four, build_four = cold_build(with_obstacles(paper, boxes(4, tip_z)))
    twenty, build_twenty = cold_build(with_obstacles(paper, boxes(20, tip_z)))
    n = args.calls
    _, _, ratio4 = paired_times(rhs_timer(four, n), rhs_timer(alone, n), args.rounds)
    t4, t0, _ = paired_times(rhs_timer(four, n), rhs_timer(alone, n), args.rounds)
    t20, _, ratio20 = paired_times(rhs_timer(twenty, n), rhs_timer(alone, n), args.rounds)
    s4, s0, step4 = paired_times(rk4_timer(four, n), rk4_timer(alone, n), args.rounds)
    figures = {
        "rhs_alone_us": 1e6 * t0 / n,
        "rhs_4_boxes_us": 1e6 * t4 / n,
        "rhs_20_boxes_us": 1e6 * t20 / n,
        "rhs_ratio_4_boxes": ratio4,
        "rhs_ratio_20_boxes": ratio20,
        "rk4_step_alone_us": 1e6 * s0 / n,
        "rk4_step_4_boxes_us": 1e6 * s4 / n,
        "rk4_step_ratio_4_boxes": step4,
        "cold_build_alone_s": build_alone,
        "cold_build_4_boxes_s": build_four,
        "cold_build_20_boxes_s": build_twenty,
        "cold_build_ratio_4_boxes": build_four / build_alone,
        **pressed_tip(),
    }
    for key, value in figures.items():
        print(f"{key:28s} {value:.6g}")
    print(
        f"goal: RK4 step with 4 boxes <= 1.3 x (measured {step4:.3f} x; the RHS {ratio4:.3f} x); "
        f"cold build <= 1.5 x (measured {build_four / build_alone:.3f} x)"
    )
    write_json(args.json, "contact", figures)


if __name__ == "__main__":
    main()
