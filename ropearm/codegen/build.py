"""Generate C with CasADi, compile it with the system C compiler, cache the result.

One library per topology: ``ropearm_derived``, ``ropearm_ode``, ``ropearm_outputs`` (CasADi
generated, one translation unit each) and the time loop ``csrc/ropearm_loop.c`` (its API in
``csrc/ropearm_loop.h``), compiled in parallel by :mod:`.compile` with the same flags as the
FMU binaries. The build directory is made under a temporary name and renamed into
place, and concurrent builders of the same key wait on a lock file, so a half-written
library is never loaded.
"""

from __future__ import annotations

import fcntl
import json
import os
import shutil
import time
from dataclasses import dataclass
from pathlib import Path

import casadi as ca

from ..dynamics.topology import Topology
from .cache import cache_dir, compiler, library_key
from .compile import (
    FLAGS,
    Job,
    Progress,
    compile_objects,
    generated_kind,
    key_flags,
    link_shared,
)
from .scratch import clean_abandoned, scratch_dir

CSRC = Path(__file__).resolve().parent / "csrc"
LOOP_FILES = ("ropearm_loop.c", "ropearm_loop.h")
# every compiler flag of the library by kind of source (compile.py; part of the cache key).
# The generated objects have hidden symbols, so they also serve the FMU binaries as they are.
CFLAGS = key_flags()
LIB_NAME = "libropearm_model.so"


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


def expression_graph(top: Topology):
    """The expression graph that generates the code of ``top``
    (:func:`ropearm.dynamics.graphs.expression_graph`)."""
    from ..dynamics.graphs import expression_graph as graph_of

    return graph_of(top)


def generate_sources(top: Topology, out_dir: Path) -> dict:
    """Write the generated C (and headers) of ``top`` to ``out_dir``; returns metadata."""
    t0 = time.perf_counter()
    sm = expression_graph(top)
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
        "codegen": top.codegen,
        "generated_kind": generated_kind(top.codegen),
        "generated_kinds": {n: generated_kind(top.codegen, n) for n in funcs},
        "sizes": {
            "nx": top.nx,
            "nu": sm.u_layout.size,
            "np": sm.p_layout.size,
            "nd": int(sm.d.numel()),
            "ny": sm.y_layout.size,
        },
    }


def _compile(out_dir: Path, meta: dict, progress: Progress) -> float:
    """Compile the generated sources and the loop in ``out_dir`` and link the library (s)."""
    t0 = time.perf_counter()
    generated = meta["generated"]
    for name in LOOP_FILES:
        shutil.copy(CSRC / name, out_dir / name)
    kinds = meta["generated_kinds"]
    jobs = [
        Job(out_dir / f"ropearm_{n}.c", out_dir / f"ropearm_{n}.o", kinds[n]) for n in generated
    ]
    loop = Job(
        out_dir / "ropearm_loop.c",
        out_dir / "ropearm_loop.o",
        "handwritten",
        defines=("RA_LOOP_EXPORT", *(["RA_WITH_JVP"] if "ode_jvp" in generated else [])),
        include_dirs=(out_dir,),
    )
    # the compile time grows with the instruction count: ~0.25 ms per instruction at -O1
    expected = max(2.0, 2.5e-4 * max(meta["instructions"].values()))
    objects = compile_objects([*jobs, loop], progress, "compile", expected)
    link_shared(objects, out_dir / LIB_NAME)
    loop.obj.unlink()  # the generated objects stay: FMU builds link them again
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
        clean_abandoned(root)
        tmp = scratch_dir(root, key)
        try:
            progress("generate", 0.0)
            meta = generate_sources(top, tmp)
            progress("compile", 0.0)
            meta["compile_s"] = _compile(tmp, meta, progress)
            meta.update(
                {
                    "key": key,
                    "topology": top.to_dict(),
                    "cflags": {k: list(v) for k, v in FLAGS.items()},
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
