"""Exact linearization benchmark (issue 14): ``linearize`` of the paper preset.

Run: ``python benchmarks/bench_linearize.py``. Prints the machine and, for the elastic and the
rigid (reduced) paper model with the default outputs:

* warm cache: the median time of ``linearize`` in a process where it already ran (the AD
  functions in memory; goal <= 0.5 s);
* fresh process: the median over 5 new processes of the first ``linearize`` call, with the
  compiled library and the serialised AD functions on disk, and of the whole process
  (import, model load, linearization);
* the cold build of the AD functions (cache files removed), once.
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
import sys, time
t0 = time.perf_counter()
import ropearm
from ropearm.linearize import linearize
m = ropearm.Model(ropearm.preset("paper"), variant=sys.argv[1])
t1 = time.perf_counter()
ss = linearize(m)
t2 = time.perf_counter()
print(t2 - t1, t2 - t0, ss.n_states, float(ss.eigenvalues().real.max()))
"""


def _fresh(variant: str) -> tuple[float, float, list[str]]:
    first, whole = [], []
    for _ in range(5):
        t0 = time.perf_counter()
        out = subprocess.run(
            [sys.executable, "-c", SCRIPT, variant], check=True, capture_output=True, text=True
        ).stdout.split()
        first.append(float(out[0]))
        whole.append(time.perf_counter() - t0)
    return statistics.median(first), statistics.median(whole), out


def main() -> None:
    import ropearm
    from ropearm import linearize as lin

    rows = []
    for variant in ("elastic", "rigid"):
        model = ropearm.Model(ropearm.preset("paper"), variant=variant)
        folder = model.built.directory / "analysis"
        for f in folder.glob(f"linearize-{lin._DIGEST}-*.casadi"):
            f.unlink()  # our own cache files: measure the cold build once
        lin._FUNCTIONS.clear()
        t0 = time.perf_counter()
        lin.linearize(model)
        cold = time.perf_counter() - t0
        warm = []
        for _ in range(10):
            t0 = time.perf_counter()
            ss = lin.linearize(model)
            warm.append(time.perf_counter() - t0)
        fresh, whole, out = _fresh(variant)
        rows.append((variant, statistics.median(warm), fresh, whole, cold, ss, out))
    print_machine()
    for variant, warm, fresh, whole, cold, ss, out in rows:
        print(f"paper, {variant} ({ss.n_states} states, {ss.n_inputs} inputs, "
              f"{ss.n_outputs} outputs):")  # fmt: skip
        print(f"  linearize, warm cache (in memory)          {warm:.3f} s   (goal <= 0.5 s)")
        print(f"  linearize, fresh process, functions on disk {fresh:.3f} s")
        print(f"  whole fresh process (import + load + lin.)  {whole:.3f} s")
        print(f"  cold build of the AD functions (once)       {cold:.3f} s")
        print(f"  largest real eigenvalue {float(out[3]):.6g} 1/s")


if __name__ == "__main__":
    main()
