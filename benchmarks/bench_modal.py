"""Vibration and stability analysis benchmark (issue 3).

Run: ``python benchmarks/bench_modal.py``. Prints the machine and, as medians of 5 fresh
processes with a warm cache, the time of ``modal_analysis`` of the paper preset (the paper's
K_v) and of the whole process (import, model load, analysis); then the time of one measured
step bound (bisection on Example 1) in this process.
"""

from __future__ import annotations

import statistics
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import print_machine

SCRIPT = """
import time
t0 = time.perf_counter()
import ropearm
from ropearm.modal import modal_analysis
m = ropearm.Model(ropearm.preset("paper"))
t1 = time.perf_counter()
res = modal_analysis(m)
t2 = time.perf_counter()
print(t2 - t1, t2 - t0, res.f_max_hz)
"""


def main() -> None:
    subprocess.run([sys.executable, "-c", SCRIPT], check=True, capture_output=True)  # warm
    modal, whole = [], []
    for _ in range(5):
        t0 = time.perf_counter()
        out = subprocess.run(
            [sys.executable, "-c", SCRIPT], check=True, capture_output=True, text=True
        ).stdout.split()
        modal.append(float(out[0]))
        whole.append(time.perf_counter() - t0)
    import ropearm
    from ropearm.stability import stability_analysis

    model = ropearm.Model.from_preset("paper")
    t0 = time.perf_counter()
    res = stability_analysis(model, "rk4", measure=True)
    t_measure = time.perf_counter() - t0
    print_machine()
    print(f"  modal_analysis(paper), warm cache     {statistics.median(modal):.3f} s")
    print(f"  whole process (import + load + modal) {statistics.median(whole):.3f} s")
    print(f"  measured RK4 bound ({len(res.bisection)} runs)   {t_measure:.2f} s")
    print(
        f"  f_max {float(out[2]):.2f} Hz, predicted {res.predicted_dt_max_s:.4e} s, "
        f"measured {res.measured_dt_max_s:.4e} s"
    )


if __name__ == "__main__":
    main()
