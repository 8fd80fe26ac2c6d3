"""Generate C with CasADi, compile it with the system C compiler, cache the result.

One library per topology: ``ropearm_derived``, ``ropearm_ode``, ``ropearm_outputs`` (CasADi
generated, one translation unit each, compiled in parallel) and the time loop
``csrc/ropearm_loop.c``. The build directory is made under a temporary name and renamed into
place, and concurrent builders of the same key wait on a lock file, so a half-written
library is never loaded.
"""

from __future__ import annotations

import fcntl
import json
import os
import shutil
import subprocess
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import casadi as ca

from ..dynamics.topology import Topology
from .cache import cache_dir, compiler, library_key

CSRC = Path(__file__).resolve().parent / "csrc"
# generated code: hidden symbols, so the same objects also serve the FMU binaries
CFLAGS = ["-O1", "-fPIC", "-fvisibility=hidden", "-fno-math-errno", "-fno-trapping-math"]
LIB_NAME = "libropearm_model.so"

Progress = Callable[[str, float], None]


@dataclass(frozen=True)
class BuiltLibrary:
    """A compiled library in the cache: its directory, shared object and metadata."""

    directory: Path
    key: str
    meta: dict

    @property
    def path(self) -> Path:
        return self.directory / LIB_NAME

    @property
    def sources(self) -> list[Path]:
        """The C sources of the model (for FMU source distributions)."""
        return [self.directory / f"ropearm_{n}.c" for n in self.meta["generated"]]

    @property
    def objects(self) -> list[Path]:
        """The compiled generated code (position independent, symbols hidden)."""
        return [self.directory / f"ropearm_{n}.o" for n in self.meta["generated"]]


def _no_progress(stage: str, fraction: float) -> None:
    return None


def generate_sources(top: Topology, out_dir: Path) -> dict:
    """Write the generated C (and headers) of ``top`` to ``out_dir``; returns metadata."""
    from ..dynamics.symbolic import SymbolicModel

    t0 = time.perf_counter()
    sm = SymbolicModel(top)
    funcs = sm.functions()
    graph_s = time.perf_counter() - t0
    for name in funcs:
        cg = ca.CodeGenerator(
            f"ropearm_{name}.c",
            {"with_header": True, "casadi_real": "double", "casadi_int": "long long int"},
        )
        cg.add(funcs[name])
        cg.generate(str(out_dir) + os.sep)
    return {
        "graph_s": graph_s,
        "instructions": {n: int(f.n_instructions()) for n, f in funcs.items()},
        "generated": list(funcs),
        "sizes": {
            "nx": top.nx,
            "nu": sm.u_layout.size,
            "np": sm.p_layout.size,
            "nd": int(sm.d.numel()),
            "ny": sm.y_layout.size,
        },
    }


def _compile(out_dir: Path, meta: dict, progress: Progress) -> float:
    cc = compiler()
    t0 = time.perf_counter()
    objs, procs = [], []
    generated = meta["generated"]
    for name in generated:
        obj = out_dir / f"ropearm_{name}.o"
        cmd = [cc, *CFLAGS, "-c", str(out_dir / f"ropearm_{name}.c"), "-o", str(obj)]
        procs.append((name, subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True)))
        objs.append(obj)
    # the compile time grows with the instruction count: ~0.25 ms per instruction at -O1
    expected = max(2.0, 2.5e-4 * max(meta["instructions"].values()))
    while any(p.poll() is None for _, p in procs):
        progress("compile", min(0.95, (time.perf_counter() - t0) / expected))
        time.sleep(0.1)
    for name, proc in procs:
        err = proc.stderr.read() if proc.stderr else ""
        if proc.returncode != 0:
            raise RuntimeError(f"compiling ropearm_{name}.c failed:\n{err[-4000:]}")
    loop_obj = out_dir / "ropearm_loop.o"
    shutil.copy(CSRC / "ropearm_loop.c", out_dir / "ropearm_loop.c")
    subprocess.run(
        [
            cc,
            "-O2",
            "-fPIC",
            *(["-DRA_WITH_JVP"] if "ode_jvp" in generated else []),
            "-I",
            str(out_dir),
            "-c",
            str(out_dir / "ropearm_loop.c"),
            "-o",
            str(loop_obj),
        ],
        check=True,
        capture_output=True,
        text=True,
    )
    subprocess.run(
        [cc, "-shared", "-o", str(out_dir / LIB_NAME), *map(str, objs), str(loop_obj), "-lm"],
        check=True,
        capture_output=True,
        text=True,
    )
    loop_obj.unlink()  # the generated objects stay: FMU builds link them again
    return time.perf_counter() - t0


def build_library(top: Topology, progress: Progress | None = None) -> BuiltLibrary:
    """The compiled library of ``top`` from the cache, built first if it is not there."""
    progress = progress or _no_progress
    cc = compiler()
    key = library_key(top.to_dict(), cc, CFLAGS)
    root = cache_dir()
    final = root / key
    if (final / "meta.json").is_file() and (final / LIB_NAME).is_file():
        return BuiltLibrary(final, key, json.loads((final / "meta.json").read_text()))
    root.mkdir(parents=True, exist_ok=True)
    with open(root / f"{key}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if (final / "meta.json").is_file():
            return BuiltLibrary(final, key, json.loads((final / "meta.json").read_text()))
        t0 = time.perf_counter()
        tmp = Path(tempfile.mkdtemp(prefix=f".{key}.", dir=root))
        try:
            progress("generate", 0.0)
            meta = generate_sources(top, tmp)
            progress("compile", 0.0)
            meta["compile_s"] = _compile(tmp, meta, progress)
            meta.update(
                {
                    "key": key,
                    "topology": top.to_dict(),
                    "cflags": CFLAGS,
                    "cc": cc,
                    "build_s": time.perf_counter() - t0,
                }
            )
            (tmp / "meta.json").write_text(json.dumps(meta, indent=2))
            os.replace(tmp, final)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
        progress("compile", 1.0)
        return BuiltLibrary(final, key, meta)
