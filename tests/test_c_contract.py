"""The C contract: one definition of every code and signature (issue 12).

The compiled loop's header (``ropearm/codegen/csrc/ropearm_loop.h``) and the FMU's variable
kinds (``fmu_src/common/ra_fmu_kinds.h``) are parsed by Python; these tests check that a
built library exports what the header declares with the signatures Python binds, that the
codes Python uses are the header's, and that an edit of a header shows up as a difference.
"""

from __future__ import annotations

import ctypes
import re
import subprocess

import numpy as np
import pytest
from helpers_system import require_program

from ropearm.codegen import cache, contract
from ropearm.codegen.compile import FLAGS, Job
from ropearm.codegen.library import STATUS, CompiledLibrary
from ropearm.fmu import variables
from ropearm.fmu.sources import kinds_header
from ropearm.sim import signals, simulate

HEADER_TEXT = contract.LOOP_HEADER.read_text()


def problems(loop: contract.LoopContract, lib: CompiledLibrary, jacobian: bool) -> list[str]:
    """What a library does not agree on with a (possibly edited) contract: functions the
    library does not export, and ctypes signatures that differ from the contract's."""
    out = []
    raw = ctypes.CDLL(str(lib.path))
    for f in loop.functions.values():
        if f.condition is not None and not jacobian:
            continue
        if not hasattr(raw, f.name):
            out.append(f"{f.name} is not exported")
            continue
        bound = getattr(lib._lib, f.name)
        if list(bound.argtypes or []) != f.argtypes or bound.restype is not f.ctypes_restype:
            out.append(f"{f.name} has another signature")
    return out


@pytest.fixture(scope="module")
def jacobian_library(small_model) -> CompiledLibrary:
    return small_model.with_jacobian().library


def test_every_prototype_is_exported_with_the_parsed_signature(small_model, jacobian_library):
    plain = contract.LOOP.functions.keys() - contract.LOOP.optional(contract.JACOBIAN_MACRO)
    assert {"ropearm_n_x", "ropearm_integrate", "ropearm_eval_inputs"} <= plain
    assert small_model.library.functions == plain
    assert not small_model.library.has_jacobian
    assert jacobian_library.functions == set(contract.LOOP.functions)
    assert jacobian_library.has_jacobian
    assert problems(contract.LOOP, small_model.library, jacobian=False) == []
    assert problems(contract.LOOP, jacobian_library, jacobian=True) == []


def test_the_library_exports_the_header_functions_only(jacobian_library):
    nm = require_program("nm", "binutils", "the library's export check")
    out = subprocess.run(
        [nm, "-D", "--defined-only", str(jacobian_library.path)],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    exported = {line.split()[-1] for line in out.splitlines() if line.strip()}
    # the generated code (ropearm_ode, ropearm_ode_work, casadi_*) stays hidden
    assert {s for s in exported if not s.startswith("_")} == set(contract.LOOP.functions)


def test_ctype_mapping():
    d, lg = ctypes.POINTER(ctypes.c_double), ctypes.POINTER(ctypes.c_long)
    assert contract.ctypes_of(contract.normalise_type("const  double *")) is d
    assert contract.ctypes_of(contract.normalise_type("double*")) is d
    assert contract.ctypes_of(contract.normalise_type("long *")) is lg
    for c, py in (("long", ctypes.c_long), ("int", ctypes.c_int), ("double", ctypes.c_double)):
        assert contract.ctypes_of(contract.normalise_type(c)) is py
    assert contract.ctypes_of("void") is None
    for bad in ("float", "double**", "void*", "unsigned int"):
        with pytest.raises(ValueError):
            contract.normalise_type(bad)
    f = contract.LOOP.functions["ropearm_eval_inputs"]
    assert f.argtypes == [d, ctypes.c_long, ctypes.c_long, ctypes.c_double, d]
    assert f.ctypes_restype is ctypes.c_int


def test_every_status_code_has_a_text_and_python_uses_them(small_model):
    codes = sorted(contract.LOOP.status)
    assert codes == list(range(len(codes)))  # 0 .. n - 1 (the FMU indexes its texts)
    assert contract.LOOP.status[0].name == "RA_LOOP_OK"
    assert all(c.text and c.name.startswith("RA_LOOP_") for c in contract.LOOP.status.values())
    assert {s.name: s.value for s in contract.LoopStatus} == {
        c.name.removeprefix("RA_LOOP_"): v for v, c in contract.LOOP.status.items()
    }
    assert simulate._STATUS_TEXT == STATUS == {v: c.text for v, c in contract.LOOP.status.items()}
    # the compiled C returns the header's code (and Python says the header's text)
    lib = small_model.library
    raw = lib._lib.ropearm_eval_inputs
    u = np.empty(lib.nu)
    bad = np.zeros(1)
    status = raw(bad.ctypes.data_as(ctypes.POINTER(ctypes.c_double)), 1, 1, 0.0,
                 u.ctypes.data_as(ctypes.POINTER(ctypes.c_double)))  # fmt: skip
    assert status == contract.LoopStatus.BADSIGNAL
    with pytest.raises(RuntimeError, match=contract.STATUS_TEXT[contract.LoopStatus.BADSIGNAL]):
        lib.inputs(bad, small_model.topology.n_ropes, 0.0)


def _channel_table(first: list[float], n_ropes: int) -> np.ndarray:
    """Rope 0 with the signal ``first``, every other channel constant 0."""
    zero = [contract.SIGNAL_KINDS["constant"], 1.0, 0.0]
    n_rest = n_ropes - 1 + contract.N_WRENCH
    return np.array(first + zero * n_rest, dtype=float)


def test_signal_kinds_are_the_c_ones(small_model):
    """Every kind code of the header evaluates in C as the header documents it."""
    k, n_ropes = contract.SIGNAL_KINDS, small_model.topology.n_ropes
    assert sorted(k) == ["constant", "linear", "ramp", "sine", "table"]
    t = 0.3
    cases = {
        "constant": ([k["constant"], 1, 2.5], 2.5),
        "ramp": ([k["ramp"], 4, 0.0, 1.0, 1.0, 3.0], 1.0 + 2.0 * t),
        "sine": ([k["sine"], 4, 0.5, 2.0, 1.5, 0.1], 0.5 + 2.0 * np.sin(3.0 * np.pi * t + 0.1)),
        "table": ([k["table"], 5, 2, 0.0, 1.0, 4.0, 6.0], 4.0 + 2.0 * t),
        "linear": ([k["linear"], 3, 0.1, 1.0, -2.0], 1.0 - 2.0 * (t - 0.1)),
    }
    for name, (sig, value) in cases.items():
        u = small_model.library.inputs(_channel_table(sig, n_ropes), n_ropes, t)
        assert u[0] == pytest.approx(value, rel=1e-14), name
    # and ropearm/sim/signals.py encodes the same codes
    encoded = {
        "constant": signals.Constant(1.0),
        "ramp": signals.Ramp(0.0, 1.0, 0.0, 1.0),
        "sine": signals.Sine(1.0, 1.0),
        "table": signals.Table((0.0, 1.0), (0.0, 1.0)),
    }
    for name, sig in encoded.items():
        assert sig.encode()[0] == k[name], name


def test_fmu_variable_kinds_are_the_header_ones():
    text = kinds_header().read_text()
    header = {n: c.value for n, c in contract.parse_enum(text, "RaVarKind").items()}
    assert header == variables.KINDS
    module = {n: getattr(variables, n) for n in dir(variables) if re.fullmatch(r"K_[A-Z0-9_]+", n)}
    assert module == header
    core = (kinds_header().parent / "ra_fmu.c").read_text()
    assert '#include "ra_fmu_kinds.h"' in core and not re.search(r"\bK_TIME\s*=", core)


def test_a_header_edit_is_caught(small_model):
    lib = small_model.library
    # a parameter type changed: the library's bound signature no longer matches
    edited = HEADER_TEXT.replace(
        "long sig_len, long n_ropes, double t,", "int sig_len, long n_ropes, double t,"
    )
    assert edited != HEADER_TEXT
    assert problems(contract.parse_loop_header(edited), lib, False) == [
        "ropearm_eval_inputs has another signature"
    ]
    # a new function that the library does not define
    edited = HEADER_TEXT.replace(
        "RA_LOOP_API int ropearm_n_y(void);",
        "RA_LOOP_API int ropearm_n_y(void);\nRA_LOOP_API int ropearm_n_z(void);",
    )
    assert problems(contract.parse_loop_header(edited), lib, False) == [
        "ropearm_n_z is not exported"
    ]
    # a new status code: its text comes along; without a comment the header does not parse
    edited = HEADER_TEXT.replace(
        "RA_LOOP_NEWTON = 5     /*", "RA_LOOP_LATE = 6, /* too late */\n  RA_LOOP_NEWTON = 5 /*"
    )
    assert contract.parse_loop_header(edited).status[6].text == "too late"
    with pytest.raises(ValueError, match="no comment"):
        contract.parse_loop_header(edited.replace("/* too late */", ""))
    # an unreadable declaration or a type without a ctypes mapping fails, never goes unseen
    for decl in ("RA_LOOP_API int ropearm_f(float x);", "RA_LOOP_API int ropearm_g(double);"):
        with pytest.raises(ValueError):
            contract.parse_loop_header(
                HEADER_TEXT.replace("#endif\n\n#endif", f"#endif\n{decl}\n#endif")
            )
    # a kind renumbered in the FMU header differs from the Python kinds
    kinds = kinds_header().read_text().replace("K_Y = 6,", "K_Y = 60,")
    assert contract.parse_enum(kinds, "RaVarKind")["K_Y"].value != variables.K_Y


def test_the_cache_key_covers_the_contract_and_the_compile_path():
    files = {
        str(p.relative_to(cache.PACKAGE_DIR))
        for pattern in cache.SOURCE_GLOBS
        for p in cache.PACKAGE_DIR.glob(pattern)
    }
    assert {
        "codegen/build.py",
        "codegen/compile.py",
        "codegen/csrc/ropearm_loop.c",
        "codegen/csrc/ropearm_loop.h",
    } <= files


def test_one_flag_set_per_kind_of_source(small_model, tmp_path):
    """The library's metadata records the compile path's flags; hidden symbols every kind."""
    assert small_model.built.meta["cflags"] == {k: list(v) for k, v in FLAGS.items()}
    for kind in FLAGS:
        cmd = Job(tmp_path / "a.c", tmp_path / "a.o", kind, ("X=1",), (tmp_path,)).command("cc")
        assert "-fvisibility=hidden" in cmd and "-DX=1" in cmd and f"-I{tmp_path}" in cmd
    with pytest.raises(ValueError):
        Job(tmp_path / "a.c", tmp_path / "a.o", "other").command("cc")


def _recording_popen(monkeypatch) -> list:
    """Record every compiler process compile_objects starts: (source name, how many of the
    ones started before are still running)."""
    from ropearm.codegen import compile as compile_mod

    started, log = [], []
    real = subprocess.Popen

    def popen(cmd, *args, **kwargs):
        log.append(
            (cmd[cmd.index("-c") + 1].rsplit("/", 1)[-1], sum(p.poll() is None for p in started))
        )
        proc = real(cmd, *args, **kwargs)
        started.append(proc)
        return proc

    monkeypatch.setattr(compile_mod.subprocess, "Popen", popen)
    return log


def test_compiles_run_one_per_processor_the_largest_first(tmp_path, monkeypatch):
    """The build never runs more compilers than it may use processors, and starts the one
    expected to take longest, the largest source, first (longest processing time first)."""
    from ropearm.codegen import compile as compile_mod

    log = _recording_popen(monkeypatch)
    monkeypatch.setattr(compile_mod, "parallel_compiles", lambda: 2)
    functions = {"a": 1, "b": 5, "c": 3, "d": 0, "e": 4}
    jobs = []
    for name, count in functions.items():
        source = "".join(
            f"double {name}{k}(double x) {{ return x * {k}; }}\n" for k in range(count)
        )
        (tmp_path / f"{name}.c").write_text(source or f"int {name};\n")
        jobs.append(Job(tmp_path / f"{name}.c", tmp_path / f"{name}.o", "handwritten"))
    objects = compile_mod.compile_objects(jobs)
    assert objects == [job.obj for job in jobs] and all(o.is_file() for o in objects)
    assert [name for name, _ in log] == ["b.c", "e.c", "c.c", "a.c", "d.c"]
    assert max(running for _, running in log) <= 1  # one other compiler at most beside it


def test_a_failing_compile_names_its_file_and_starts_no_other(tmp_path, monkeypatch):
    from ropearm.codegen import compile as compile_mod

    log = _recording_popen(monkeypatch)
    monkeypatch.setattr(compile_mod, "parallel_compiles", lambda: 1)
    (tmp_path / "bad.c").write_text("/* the larger source: compiled first */\nint broken( {\n")
    (tmp_path / "good.c").write_text("int fine(void) { return 1; }\n")
    jobs = [
        Job(tmp_path / "good.c", tmp_path / "good.o", "handwritten"),
        Job(tmp_path / "bad.c", tmp_path / "bad.o", "handwritten"),
    ]
    with pytest.raises(RuntimeError, match=r"compiling bad\.c failed:\n.*error"):
        compile_mod.compile_objects(jobs)
    assert [name for name, _ in log] == ["bad.c"] and not (tmp_path / "good.o").exists()
