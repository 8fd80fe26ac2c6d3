"""FMU benchmark (issue 5): Example 1 through fmpy against ropearm.simulate, build times.

Run: ``python benchmarks/bench_fmu.py``. Medians of 5 runs; the machine is printed. Both
runs integrate the same model (paper preset, capstan terms compiled in, as the FMU builds by
default) on the same internal grid (2.5e-4 s); the FMU is driven by fmpy with a
communication step of 1e-3 s and records the tip position and energies at every step.
"""

from __future__ import annotations

import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import print_machine

import ropearm
from ropearm.fmu import build_fmu
from ropearm.fmu.build import default_internal_step


def main() -> None:
    from fmpy import extract, simulate_fmu

    print_machine()
    model = ropearm.Model(ropearm.preset("paper"), capstan=True)
    h = default_internal_step(model)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "paper.fmu"
        fmu_cache = ropearm.codegen.cache.cache_dir() / "fmu"
        for f in fmu_cache.glob("ropearm_paper_elastic-fmi2-*.fmu"):
            f.unlink()
        t0 = time.perf_counter()
        build_fmu(model, out, fmi=2)
        cold = time.perf_counter() - t0
        t0 = time.perf_counter()
        build_fmu(model, out, fmi=2)
        cached = time.perf_counter() - t0
        outputs = [
            "tip.position[0]",
            "tip.position[1]",
            "tip.position[2]",
            "kinetic_energy",
            "elastic_energy",
        ]
        unzipped = extract(str(out))
        simulate_fmu(unzipped, stop_time=1.0, step_size=1e-3, output=outputs)  # warm
        fmu_wall, zip_wall, lib_wall = [], [], []
        for _ in range(5):
            t0 = time.perf_counter()
            simulate_fmu(str(out), stop_time=1.0, step_size=1e-3, output=outputs)
            zip_wall.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            simulate_fmu(unzipped, stop_time=1.0, step_size=1e-3, output=outputs)
            fmu_wall.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            ropearm.simulate(model, t_end=1.0, dt=h, decimation=4)
            lib_wall.append(time.perf_counter() - t0)
        low = []
        for _ in range(5):
            low.append(_low_level_run(unzipped, outputs))
    f, r = statistics.median(fmu_wall), statistics.median(lib_wall)
    low_wall = statistics.median(low)
    z = statistics.median(zip_wall)
    print(f"  internal step                       {h:.3e} s")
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
