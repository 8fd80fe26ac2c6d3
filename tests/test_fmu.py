"""FMI 2.0 / 3.0 co-simulation units: validation, agreement with ropearm, state, errors."""

from __future__ import annotations

import math
import re
import shutil
import subprocess
import sys
import zipfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, fmi2Terminated
from fmpy.fmi3 import FMU3Slave
from fmpy.validation import validate_fmu
from helpers_system import require_program

import ropearm
from ropearm.fmu import build_fmu
from ropearm.fmu.build import default_internal_step
from ropearm.model import preset


@pytest.fixture(scope="module")
def small_capstan():
    return ropearm.Model(preset("small"), capstan=True)


@pytest.fixture(scope="module")
def small_fmus(small_capstan, tmp_path_factory):
    d = tmp_path_factory.mktemp("fmu")
    return {fmi: build_fmu(small_capstan, d / f"small{fmi}.fmu", fmi=fmi) for fmi in (2, 3)}


@pytest.fixture(scope="module")
def paper_fmus(tmp_path_factory):
    d = tmp_path_factory.mktemp("fmu_paper")
    model = ropearm.Model(preset("paper"), capstan=True)
    rigid = ropearm.Model(preset("paper"), variant="rigid")
    out = {"model": model}
    for fmi in (2, 3):
        out[fmi] = build_fmu(model, d / f"paper{fmi}.fmu", fmi=fmi)
        out[f"rigid{fmi}"] = build_fmu(rigid, d / f"rigid{fmi}.fmu", fmi=fmi)
    return out


class Slave:
    """fmpy's low-level FMI 2 API with the log messages collected."""

    def __init__(self, path, logging_on=False, guid=None):
        self.md = read_model_description(path)
        self.dir = extract(path)
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.messages = []

        def log(env, name, status, category, message):
            self.messages.append((status, category.decode(), message.decode()))

        self._log = fmi2CallbackLoggerTYPE(log)
        cb = fmi2CallbackFunctions()
        cb.logger = self._log
        self.fmu = FMU2Slave(
            guid=guid or self.md.guid,
            unzipDirectory=self.dir,
            modelIdentifier=self.md.coSimulation.modelIdentifier,
            instanceName="test",
        )
        self.fmu.instantiate(callbacks=cb, loggingOn=logging_on)

    def start(self):
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()
        return self

    def get(self, *names):
        return np.array(self.fmu.getReal([self.vr[n] for n in names]))

    def close(self):
        self.fmu.freeInstance()
        shutil.rmtree(self.dir, ignore_errors=True)


TIP = ("tip.position[0]", "tip.position[1]", "tip.position[2]")


def test_fmus_validate(paper_fmus):
    for key in (2, 3, "rigid2", "rigid3"):
        assert validate_fmu(str(paper_fmus[key])) == [], key


def test_fmu_contents_and_exports(small_fmus, tmp_path):
    nm = require_program("nm", "binutils", "the FMU export check")
    readelf = require_program("readelf", "binutils", "the FMU dependency check")
    for fmi, platform in ((2, "linux64"), (3, "x86_64-linux")):
        with zipfile.ZipFile(small_fmus[fmi]) as z:
            names = z.namelist()
            z.extractall(tmp_path / str(fmi))
        binary = tmp_path / str(fmi) / "binaries" / platform / "ropearm_small_elastic.so"
        assert f"binaries/{platform}/ropearm_small_elastic.so" in names
        headers = {"sources/ra_fmu.c", "sources/ropearm_loop.h", "sources/ra_fmu_kinds.h"}
        assert headers <= set(names)
        assert "sources/buildDescription.xml" in names  # FMI 3; FMI 2.0.4 permits it
        assert f"sources/fmi{fmi}Functions.h" in names  # sources/ alone rebuilds the binary
        syms = subprocess.run(
            [nm, "-D", "--defined-only", str(binary)], capture_output=True, text=True, check=True
        ).stdout.split("\n")
        exported = [line.split()[-1] for line in syms if line.strip()]
        assert exported and all(s.startswith(f"fmi{fmi}") for s in exported), exported
        dyn = subprocess.run(
            [readelf, "-d", str(binary)], capture_output=True, text=True, check=True
        ).stdout
        needed = {line.split("[")[1].rstrip("]") for line in dyn.splitlines() if "NEEDED" in line}
        assert needed <= {"libc.so.6", "libm.so.6", "libpthread.so.0"}


@pytest.mark.slow
@pytest.mark.parametrize("fmi", [2, 3])
def test_example1_through_fmpy_matches_ropearm(paper_fmus, fmi):
    model = paper_fmus["model"]
    h = default_internal_step(model)
    assert h == pytest.approx(2.5e-4)  # 1 ms / 4 <= 0.9 x 3.70e-4 s
    res = simulate_fmu(str(paper_fmus[fmi]), stop_time=1.0, step_size=1e-3, output=list(TIP))
    ref = ropearm.simulate(model, t_end=1.0, dt=h, decimation=4)
    assert np.allclose(res["time"], ref.times, atol=1e-12)
    tip = np.column_stack([res[n] for n in TIP])
    ref_tip = ref.output("tip_position")
    assert np.max(np.abs(tip - ref_tip)) <= 1e-10 * np.max(np.abs(ref_tip))


def _run(path, steps, names=TIP):
    s = Slave(path).start()
    t, rows = 0.0, {}
    for h in steps:
        s.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)
        t += h
        rows[round(t, 9)] = s.get(*names)
    s.close()
    return rows, s.messages


def test_results_do_not_depend_on_the_communication_grid(small_fmus, small_capstan):
    h = default_internal_step(small_capstan)
    regular, _ = _run(small_fmus[2], [3 * h] * 40)
    irregular, _ = _run(small_fmus[2], [h, 5 * h, 2 * h, 4 * h, 9 * h, 3 * h, 6 * h] * 4 + [6 * h])
    common = sorted(set(regular) & set(irregular))
    assert len(common) >= 5
    for t in common:
        assert np.max(np.abs(regular[t] - irregular[t])) <= 1e-12


def test_non_multiple_step_uses_equal_substeps(small_fmus, small_capstan):
    """A 1.5 h communication step is integrated as the FMU states (ra_fmu.c): ceil(1.5) = 2
    equal RK4 substeps of 0.75 h, with a warning logged once. The tip then equals
    ``ropearm.simulate`` on that substep grid (the same C loop and right-hand side) to
    round-off at every communication point, and differs from the internal-grid run by the
    discretisation error (so the comparison can tell the two grids apart)."""
    h = default_internal_step(small_capstan)
    big = 1.5 * h
    odd, messages = _run(small_fmus[2], [big] * 20)
    warnings = [msg for _, cat, msg in messages if cat == "logStatusWarning"]
    assert len(warnings) == 1, warnings
    stated = re.search(r"integrating (\d+) equal substeps of (\S+) s", warnings[0])
    assert stated, warnings[0]
    n = int(stated.group(1))
    assert n == math.ceil(big / h) == 2  # equal substeps no longer than h, as few as that
    assert float(stated.group(2)) == pytest.approx(big / n, rel=1e-5)  # printed with %g
    ref = ropearm.simulate(small_capstan, t_end=20 * big, dt=big / n, decimation=n)
    ref_tip = ref.output("tip_position")[1:]
    fmu_tip = np.array([odd[t] for t in sorted(odd)])
    assert fmu_tip.shape == ref_tip.shape == (20, 3)
    # 40 RK4 steps of the same compiled code: the two agree bit for bit on this machine;
    # 1e-12 relative leaves room for a compiler that contracts differently (a few ulp per
    # step, 40 steps) while staying ~1000 x below the grid effect measured below
    scale = float(np.max(np.abs(ref_tip)))
    diff = float(np.max(np.abs(fmu_tip - ref_tip)))
    internal, _ = _run(small_fmus[2], [h] * 30)
    grid_effect = float(np.max(np.abs(internal[round(30 * h, 9)] - fmu_tip[-1])))
    print(
        f"1.5 h steps: |FMU - simulate(dt = 0.75 h)| = {diff:.3e} m, "
        f"|FMU - internal grid h| = {grid_effect:.3e} m after {30 * h:.4f} s"
    )
    assert diff <= 1e-12 * scale
    assert grid_effect >= 100 * 1e-12 * scale


def test_get_set_state_is_bit_identical(small_fmus):
    s = Slave(small_fmus[2]).start()
    for k in range(5):
        s.fmu.doStep(k * 1e-3, 1e-3)
    state = s.fmu.getFMUstate()
    s.fmu.doStep(5e-3, 1e-3)
    first = s.get(*TIP, "kinetic_energy")
    s.fmu.setFMUstate(state)
    s.fmu.doStep(5e-3, 1e-3)
    again = s.get(*TIP, "kinetic_energy")
    assert np.array_equal(first, again)
    blob = s.fmu.serializeFMUstate(state)
    s.fmu.freeFMUstate(state)
    s.close()
    # a fresh process restores the serialized state and continues bit-identically
    script = f"""
import sys, numpy as np
sys.path.insert(0, {str(Path(__file__).parent)!r})
from test_fmu import Slave, TIP
s = Slave({str(small_fmus[2])!r}).start()
st = s.fmu.deSerializeFMUstate(bytes.fromhex({bytes(blob).hex()!r}))
s.fmu.setFMUstate(st)
s.fmu.doStep(5e-3, 1e-3)
print(repr(s.get(*TIP, "kinetic_energy").tolist()))
"""
    out = (
        subprocess.run(
            [sys.executable, "-c", script], capture_output=True, text=True, check=True, timeout=300
        )
        .stdout.strip()
        .splitlines()[-1]
    )
    assert np.array_equal(np.array(eval(out)), first)


@pytest.mark.parametrize("fmi", [2, 3])
def test_source_fmu_rebuilds_and_simulates_identically(small_fmus, tmp_path, fmi):
    from fmpy.build import build_platform_binary

    src = tmp_path / "src"
    with zipfile.ZipFile(small_fmus[fmi]) as z:
        z.extractall(src)
    shutil.rmtree(src / "binaries")
    build_platform_binary(src)
    rebuilt = tmp_path / "rebuilt.fmu"
    with zipfile.ZipFile(rebuilt, "w") as z:
        for f in src.rglob("*"):
            if f.is_file():
                z.write(f, f.relative_to(src).as_posix())
    a = simulate_fmu(str(small_fmus[fmi]), stop_time=0.02, step_size=1e-3, output=list(TIP))
    b = simulate_fmu(str(rebuilt), stop_time=0.02, step_size=1e-3, output=list(TIP))
    for n in TIP:
        assert np.allclose(a[n], b[n], rtol=1e-12, atol=1e-15)


def test_error_cases_return_the_documented_status(small_fmus):
    path = small_fmus[2]
    with pytest.raises(Exception, match="instantiate"):
        Slave(path, guid="{00000000-0000-0000-0000-000000000000}")
    s = Slave(path)
    with pytest.raises(FMICallException) as info:  # illegal sequence: step before init
        s.fmu.doStep(0.0, 1e-3)
    assert info.value.status == 3
    assert any("illegal call" in m for _, _, m in s.messages)
    s.close()

    s = Slave(path).start()
    for bad_step in (0.0, -1e-3):
        with pytest.raises(FMICallException) as info:
            s.fmu.doStep(0.0, bad_step)
        assert info.value.status == 3
    with pytest.raises(FMICallException):  # communication point does not match
        s.fmu.doStep(0.5, 1e-3)
    with pytest.raises(FMICallException):  # NaN input
        s.fmu.setReal([s.vr["tip.force[0]"]], [float("nan")])
    with pytest.raises(FMICallException):  # parameter out of range
        s.fmu.setReal([s.vr["rope[0].youngs_modulus"]], [-1.0])
    with pytest.raises(FMICallException):  # fixed parameter after initialization
        s.fmu.setReal([s.vr["internal_step"]], [1e-4])
    categories = {c for st, c, _ in s.messages if st == 3}
    assert categories == {"logStatusError"}
    declared = {c.name for c in s.md.logCategories}
    assert {c for _, c, _ in s.messages} <= declared
    s.close()


def test_divergence_is_discard_with_status(small_fmus):
    s = Slave(small_fmus[2])
    s.fmu.setReal([s.vr["internal_step"]], [5e-3])  # far above the RK4 bound
    s.start()
    status = 0
    t = 0.0
    for _ in range(100):
        try:
            s.fmu.doStep(t, 5e-3)
            t += 5e-3
        except FMICallException as exc:
            status = exc.status
            break
    assert status == 2  # fmi2Discard
    assert s.fmu.getBooleanStatus(fmi2Terminated)
    assert s.fmu.getRealStatus(2) == pytest.approx(t)  # fmi2LastSuccessfulTime
    assert any(c == "logStatusDiscard" for _, c, _ in s.messages)
    s.close()


def test_four_instances_in_four_threads(small_fmus):
    def run(_):
        return _run(small_fmus[2], [1e-3] * 20)[0]

    serial = [run(i) for i in range(2)]
    with ThreadPoolExecutor(4) as pool:
        parallel = list(pool.map(run, range(4)))
    for res in parallel:
        for t, v in serial[0].items():
            assert np.array_equal(res[t], v)


def test_fmi3_low_level(small_fmus):
    md = read_model_description(small_fmus[3])
    d = extract(small_fmus[3])
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU3Slave(
        guid=md.instantiationToken,
        unzipDirectory=d,
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName="t3",
    )
    fmu.instantiate()
    fmu.enterInitializationMode(startTime=0.0)
    fmu.exitInitializationMode()
    for k in range(3):
        _, terminate, _, last = fmu.doStep(k * 1e-3, 1e-3)
        assert not terminate and last == pytest.approx((k + 1) * 1e-3)
    state = fmu.getFMUState()
    fmu.doStep(3e-3, 1e-3)
    a = fmu.getFloat64([vr["tip.position[0]"]])
    fmu.setFMUState(state)
    fmu.doStep(3e-3, 1e-3)
    assert fmu.getFloat64([vr["tip.position[0]"]]) == a
    fmu.terminate()
    fmu.freeInstance()
    shutil.rmtree(d, ignore_errors=True)


DRIVER = Path(__file__).with_name("fmu_valgrind_driver.c")


def test_valgrind_short_run(small_fmus, tmp_path):
    valgrind = require_program("valgrind", "valgrind", "the FMU memory check")
    from ropearm.fmu.build import fmi_headers

    d = tmp_path / "u"
    with zipfile.ZipFile(small_fmus[2]) as z:
        z.extractall(d)
    md = read_model_description(small_fmus[2])
    exe = tmp_path / "driver"
    subprocess.run(
        [
            "cc",
            "-O0",
            "-g",
            "-I",
            str(fmi_headers()),
            str(DRIVER),
            "-o",
            str(exe),
            "-ldl",
        ],
        check=True,
    )
    so = d / "binaries" / "linux64" / f"{md.coSimulation.modelIdentifier}.so"
    proc = subprocess.run(
        [
            valgrind,
            "--error-exitcode=9",
            "--leak-check=full",
            "--errors-for-leak-kinds=definite",
            str(exe),
            str(so),
            md.guid,
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "ok" in proc.stdout
    assert "ERROR SUMMARY: 0 errors" in proc.stderr


def test_fmi3_error_cases(small_fmus):
    md = read_model_description(small_fmus[3])
    d = extract(small_fmus[3])
    vr = {v.name: v.valueReference for v in md.modelVariables}
    messages = []

    def make(token):
        fmu = FMU3Slave(
            guid=token,
            unzipDirectory=d,
            modelIdentifier=md.coSimulation.modelIdentifier,
            instanceName="e3",
        )
        fmu.instantiate(logMessage=lambda env, status, cat, msg: messages.append((status, cat)))
        return fmu

    with pytest.raises(Exception, match="instantiate"):
        make("{00000000-0000-0000-0000-000000000000}")
    fmu = make(md.instantiationToken)
    with pytest.raises(FMICallException) as info:  # step before initialization
        fmu.doStep(0.0, 1e-3)
    assert info.value.status == 3
    fmu.reset()
    fmu.enterInitializationMode(startTime=0.0)
    fmu.exitInitializationMode()
    for bad in (0.0, -1.0):
        with pytest.raises(FMICallException):
            fmu.doStep(0.0, bad)
    with pytest.raises(FMICallException):
        fmu.doStep(1.0, 1e-3)  # not the FMU's time
    with pytest.raises(FMICallException):
        fmu.setFloat64([vr["tip.force[1]"]], [float("nan")])
    with pytest.raises(FMICallException):
        fmu.setFloat64([vr["group[0].damping"]], [-1.0])
    fmu.doStep(0.0, 1e-3)  # the refused calls left the instance usable
    assert messages and all(cat in (b"logStatusError", "logStatusError") for _, cat in messages)
    fmu.terminate()
    fmu.freeInstance()
    shutil.rmtree(d, ignore_errors=True)


def test_an_fmu_with_obstacles_reports_clearance_and_tunes_their_poses(
    small_obstacles_model, tmp_path
):
    """The clearance and contact outputs are FMU variables with their units, and the
    obstacles' positions are tunable parameters: moving the wall 10 mm towards the tip
    makes the least clearance at the start (the straight arm, tip sphere at 0.98 m) exactly
    10 mm smaller; the run agrees with ropearm's own at the same step."""
    path = build_fmu(small_obstacles_model, tmp_path / "obstacles.fmu", fmi=2)
    assert not validate_fmu(str(path))
    desc = read_model_description(str(path))
    by_name = {v.name: v for v in desc.modelVariables}
    assert by_name["min_clearance"].unit == "m" and by_name["min_clearance"].causality == "output"
    assert by_name["obstacle[0].position[2]"].variability == "tunable"
    names = ["min_clearance", "max_contact_force", "contact_energy"]
    step = default_internal_step(small_obstacles_model)
    base = simulate_fmu(str(path), stop_time=10 * step, output_interval=step, output=names)
    moved = simulate_fmu(str(path), stop_time=10 * step, output_interval=step, output=names,
                         start_values={"obstacle[0].position[2]": 0.99})  # fmt: skip
    assert base["min_clearance"][0] == pytest.approx(0.02, abs=1e-12)
    assert moved["min_clearance"][0] == pytest.approx(0.01, abs=1e-12)
    own = ropearm.simulate(small_obstacles_model, t_end=10 * step, dt=step)
    np.testing.assert_allclose(base["min_clearance"], own.output("min_clearance"), atol=1e-12)
