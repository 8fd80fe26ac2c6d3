"""FMU benchmark (issue 5): Example 1 through fmpy against ropearm.simulate, build times.

Run: ``python benchmarks/bench_fmu.py [--json PATH]``. Medians of 5 runs; the machine is
printed. Both runs integrate the same model (paper preset, capstan terms compiled in, as the
FMU builds by default) on the same internal grid (2.5e-4 s); the FMU is driven by fmpy with a
communication step of 1e-3 s and records the tip position and energies at every step.

The benchmark compiles into a temporary cache of its own (``ROPEARM_CACHE_DIR``, set before
ropearm is imported, removed at the end): it never reads or deletes the user's cache
(``~/.cache/ropearm``). So it first builds the model's library there (timed and printed: the
cold build of the capstan variant), then the FMU from the cached objects ("cold"), then again
("cached": a copy of the cached FMU).
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import json_argument, print_machine, write_json

OUTPUTS = [
    "tip.position[0]",
    "tip.position[1]",
    "tip.position[2]",
    "kinetic_energy",
    "elastic_energy",
]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    json_argument(ap)
    args = ap.parse_args()
    cache = tempfile.mkdtemp(prefix="ropearm-bench-fmu-cache-")
    os.environ["ROPEARM_CACHE_DIR"] = cache  # before ropearm is imported: its own cache
    try:
        print_machine()
        print(f"cache: {cache} (temporary, this benchmark's own)")
        figures = run()
    finally:
        shutil.rmtree(cache, ignore_errors=True)
    write_json(args.json, "bench_fmu", figures)


def run() -> dict:
    from fmpy import extract, simulate_fmu

    import ropearm
    from ropearm.codegen.cache import cache_dir
    from ropearm.fmu import build_fmu
    from ropearm.fmu.build import default_internal_step

    assert str(cache_dir()) == os.environ["ROPEARM_CACHE_DIR"]
    t0 = time.perf_counter()
    model = ropearm.Model(ropearm.preset("paper"), capstan=True)
    library = time.perf_counter() - t0
    h = default_internal_step(model)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "paper.fmu"
        t0 = time.perf_counter()
        build_fmu(model, out, fmi=2)
        cold = time.perf_counter() - t0
        t0 = time.perf_counter()
        build_fmu(model, out, fmi=2)
        cached = time.perf_counter() - t0
        unzipped = extract(str(out), unzipdir=str(Path(tmp) / "unzipped"))
        simulate_fmu(unzipped, stop_time=1.0, step_size=1e-3, output=OUTPUTS)  # warm
        fmu_wall, zip_wall, lib_wall = [], [], []
        for _ in range(5):
            t0 = time.perf_counter()
            simulate_fmu(str(out), stop_time=1.0, step_size=1e-3, output=OUTPUTS)
            zip_wall.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            simulate_fmu(unzipped, stop_time=1.0, step_size=1e-3, output=OUTPUTS)
            fmu_wall.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            ropearm.simulate(model, t_end=1.0, dt=h, decimation=4)
            lib_wall.append(time.perf_counter() - t0)
        low = [_low_level_run(unzipped, OUTPUTS) for _ in range(5)]
    f, r = statistics.median(fmu_wall), statistics.median(lib_wall)
    low_wall = statistics.median(low)
    z = statistics.median(zip_wall)
    print(f"  internal step                       {h:.3e} s")
    print(f"  model library, cold build (capstan) {library:.2f} s (in the temporary cache)")
    print(f"  FMU build, cold (objects cached)    {cold:.2f} s")
    print(f"  FMU build, cached                   {cached:.3f} s")
    print(f"  Example 1 via fmpy.simulate_fmu     {f:.3f} s wall (extracted FMU)")
    print(f"  same, from the .fmu (unzip + load)  {z:.3f} s wall")
    print(f"  Example 1 via ropearm.simulate      {r:.3f} s wall")
    print(f"  overhead of the co-simulation       {100 * (f / r - 1):.1f} % (fmpy.simulate_fmu)")
    print(
        f"  same, plain doStep/getReal loop     {low_wall:.3f} s wall, "
        f"{100 * (low_wall / r - 1):.1f} % overhead"
    )
    return {
        "internal_step_s": h,
        "library_cold_build_s": library,
        "fmu_build_cold_s": cold,
        "fmu_build_cached_s": cached,
        "fmpy_simulate_fmu_s": f,
        "fmpy_simulate_fmu_zipped_s": z,
        "ropearm_simulate_s": r,
        "cosimulation_overhead_pct": 100 * (f / r - 1),
        "low_level_loop_s": low_wall,
        "low_level_overhead_pct": 100 * (low_wall / r - 1),
    }


def _low_level_run(unzipped: str, outputs: list[str]) -> float:
    """1000 communication steps through fmpy's low-level API: doStep + getReal only."""
    from fmpy import read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(unzipped)
    vr = [v.valueReference for v in md.modelVariables if v.name in outputs]
    fmu = FMU2Slave(
        guid=md.guid,
        unzipDirectory=unzipped,
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName="bench",
    )
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    t0 = time.perf_counter()
    for k in range(1000):
        fmu.doStep(k * 1e-3, 1e-3)
        fmu.getReal(vr)
    wall = time.perf_counter() - t0
    fmu.terminate()
    fmu.freeInstance()
    return wall


if __name__ == "__main__":
    main()
