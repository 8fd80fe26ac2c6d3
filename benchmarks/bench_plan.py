"""Planning benchmark (issue 16): the paper-arm case and how the problem grows.

Run: ``python benchmarks/bench_plan.py [--json PATH] [--quick]``.

1. The paper arm, tip goal (0.3, 0, 2.35) m in the platform frame (0.3 m off the straight
   axis), 10 s, 20 intervals, default weights: IPOPT's status, iterations and solve time
   (goal: under 60 s on the 2-core machine), the NLP's size, and the replay figures of the
   plan and the naive schedule on the elastic model.
2. Growth: solve time and size by number of groups (``rope_arm(n_groups=G,
   links_per_group=6)``, a bending goal) and by number of intervals (paper arm).

Prints the machine.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import json_argument, print_machine, write_json

from ropearm import jobs
from ropearm.compiled import Model
from ropearm.model.presets import rope_arm
from ropearm.plan import manoeuvre, parse_goal
from ropearm.plan.planning_model import planning_functions
from ropearm.plan.transcription import DEGREE

PAPER_CASE = {"preset": "paper", "goal": {"tip_position_m": [0.3, 0.0, 2.35]}, "duration_s": 10.0}


def nlp_size(fns, intervals: int) -> dict:
    """Variables and constraints of the motion stage."""
    nz = fns.nx + 2 * fns.n_groups
    pts = intervals * DEGREE
    variables = nz * (intervals + 1 + pts) + 6 * pts + 2 * fns.n_groups * intervals
    constraints = intervals * (DEGREE + 1) * nz + pts * 6 + 3 + 4 * fns.n_groups
    return {"variables": variables, "constraints": constraints}


def paper_case(figures: dict) -> None:
    t0 = time.perf_counter()
    out = jobs.run(jobs.parse("plan", PAPER_CASE))
    wall = time.perf_counter() - t0
    s = out.summary
    fns = planning_functions(Model.from_preset("paper"))
    size = nlp_size(fns, 20)
    print(
        f"  paper arm, tip goal 0.3 m off axis, 10 s: {s['ipopt_status']} in "
        f"{s['iterations']} iterations, {s['solve_s']:.2f} s solve (goal < 60 s), job "
        f"{wall:.1f} s with the replays; NLP {size['variables']} variables, "
        f"{size['constraints']} constraints"
    )
    for name in ("plan", "naive"):
        f = s[name]
        print(
            f"    {name:5s}: tip error {f['tip_error_m'] * 1e3:7.3f} mm, platform turn "
            f"{f['platform_attitude_change_rad'] * 1e3:7.3f} mrad, residual vibration "
            f"{f['residual_vibration_j']:.3e} J, tension {f['min_tension_n']:.1f} .. "
            f"{f['max_tension_n']:.1f} N"
        )
    ratio = s["naive"]["residual_vibration_j"] / max(s["plan"]["residual_vibration_j"], 1e-300)
    turn = s["plan"]["platform_attitude_change_rad"] / s["naive"]["platform_attitude_change_rad"]
    print(f"    vibration naive / plan {ratio:.3g}; platform turn plan / naive {turn:.3f}")
    figures["paper"] = {**s, "job_wall_s": wall, **size}


def _growth_row(figures: dict, kind: str, g: int, n: int, plan, size: dict) -> None:
    print(
        f"    {g:6d} {n:9d} {size['variables']:9d} {size['constraints']:11d} "
        f"{plan.ipopt['iterations']:10d} {plan.ipopt['solve_s']:7.2f} {plan.status}",
        flush=True,
    )
    figures.setdefault("growth", []).append(
        {"varied": kind, "groups": g, "intervals": n, **size,
         "iterations": plan.ipopt["iterations"], "solve_s": plan.ipopt["solve_s"],
         "status": plan.status}
    )  # fmt: skip


def growth(figures: dict, quick: bool) -> None:
    print("  growth (motion stage; 6 links per group, bending goal 0.2 / 0.05 rad per group):")
    print("    groups intervals variables constraints iterations solve_s status")
    for g in (2, 3, 4, 5) if not quick else (2, 3):
        model = Model(rope_arm(name=f"arm{g}x6", n_groups=g, links_per_group=6))
        fns = planning_functions(model)
        goal = parse_goal({"group_bending_rad": [[0.2, 0.05]] * g}, g)
        plan = manoeuvre(model, goal, 10.0, functions=fns)
        _growth_row(figures, "groups", g, 20, plan, nlp_size(fns, 20))
    print("  paper arm, tip goal, by intervals:")
    paper = Model.from_preset("paper")
    fns = planning_functions(paper)
    goal = parse_goal(PAPER_CASE["goal"], 5)
    for n in (10, 20, 40) if not quick else (10,):
        plan = manoeuvre(paper, goal, 10.0, intervals=n, functions=fns)
        _growth_row(figures, "intervals", 5, n, plan, nlp_size(fns, n))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    json_argument(ap)
    ap.add_argument("--quick", action="store_true", help="fewer growth points")
    args = ap.parse_args()
    print_machine()
    figures: dict = {}
    paper_case(figures)
    growth(figures, args.quick)
    write_json(args.json, "plan", figures)


if __name__ == "__main__":
    main()
