"""The one compile path of ropearm's C: the model library and the FMU binaries.

Three kinds of source, one flag set each, the same in both builds:

- ``generated``: the CasADi-generated code of an unrolled graph, large straight-line
  functions (``-O1``: their compile time is most of a cold build, and higher levels gave
  5-7 % at run time for more of it; with ``-finline-small-functions``, because at ``-O1``
  gcc leaves CasADi's helpers such as ``casadi_sq`` out of line, and every call makes the
  caller save its live floating-point registers: inlined, the paper preset's RHS is 17-19 %
  faster for the same compile time and the same bits; without the dominator optimisations
  (jump threading over CasADi's null tests of every input read), points-to analysis and
  dead-store elimination, which find little to do in code that CasADi has already
  simplified: the paper preset's ``ropearm_ode`` compiles in 0.74 x the time, and its RHS
  is as fast, 0.97-0.99 x in two paired runs of 30-40 rounds, the same bits);
- ``generated-setup``: the unrolled graph's ``ropearm_derived``, run once per parameter
  set (``-O0``: the same bits, since neither level contracts or reorders floating-point
  operations, and a compile short enough to run beside the others while the right-hand
  side's, the longest, decides when the build ends);
- ``generated-looped``: the generated code of a looped graph, small kernels run in loops,
  with the gathers, copies and element-wise loops between them (``-O2`` with the dynamic
  vectorizer cost model: those loops vectorize under run-time alias checks, 11 % off the
  10 x 12 arm's RHS; element-wise only, so the results are the same bits);
- ``handwritten``: the time loop, the FMU core and wrappers (``-O2``).

All are position independent with hidden symbols (``-fvisibility=hidden``): what a shared
object exports is declared in the sources (``RA_LOOP_API`` in ``csrc/ropearm_loop.h`` when
the library build defines ``RA_LOOP_EXPORT``; the FMI headers' ``FMI2_Export`` /
``FMI3_Export``). Sources compile in parallel, as many at once as there are processors and
the largest first; the shared object links against libm only.
"""

from __future__ import annotations

import contextlib
import os
import subprocess
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from ..enums import CODEGEN_MODES
from .cache import compiler

_COMMON = ("-fPIC", "-fvisibility=hidden", "-fno-math-errno", "-fno-trapping-math")
#: compiler flags by kind of source
FLAGS: dict[str, tuple[str, ...]] = {
    "generated": (
        "-O1",
        "-finline-small-functions",
        "-fno-tree-dominator-opts",
        "-fno-tree-pta",
        "-fno-dse",
        "-fno-tree-dse",
        *_COMMON,
    ),
    "generated-setup": ("-O0", *_COMMON),
    "generated-looped": ("-O2", "-fvect-cost-model=dynamic", *_COMMON),
    "handwritten": ("-O2", *_COMMON),
}
LINK_FLAGS = ("-shared",)
LIBS = ("-lm",)

Progress = Callable[[str, float], None]


@dataclass(frozen=True)
class Job:
    """One translation unit: ``source`` compiled to ``obj`` with the flags of ``kind``,
    the preprocessor ``defines`` (``NAME`` or ``NAME=value``) and ``include_dirs``."""

    source: Path
    obj: Path
    kind: str
    defines: tuple[str, ...] = ()
    include_dirs: tuple[Path, ...] = ()

    def command(self, cc: str) -> list[str]:
        """The compiler command line of this job."""
        if self.kind not in FLAGS:
            raise ValueError(f"kind of source must be one of {sorted(FLAGS)}, got {self.kind!r}")
        return [
            cc,
            *FLAGS[self.kind],
            *(f"-D{d}" for d in self.defines),
            *(f"-I{d}" for d in self.include_dirs),
            "-c",
            str(self.source),
            "-o",
            str(self.obj),
        ]


def generated_kind(codegen: str, function: str = "ode") -> str:
    """The kind of source of the generated ``function`` (``derived``, ``ode``, ``outputs``,
    ``ode_jvp``) of a ``codegen`` mode (``unrolled`` or ``looped``,
    :attr:`~ropearm.dynamics.topology.Topology.codegen`)."""
    if codegen not in CODEGEN_MODES:
        modes = " or ".join(repr(m) for m in CODEGEN_MODES)
        raise ValueError(f"codegen must be {modes}, got {codegen!r}")
    if codegen == "looped":
        return "generated-looped"
    return "generated-setup" if function == "derived" else "generated"


def key_flags() -> list[str]:
    """Every flag that shapes a build, tagged by kind (part of the library's cache key)."""
    tagged = [f"{kind}:{flag}" for kind, flags in FLAGS.items() for flag in flags]
    return [*tagged, *(f"link:{f}" for f in (*LINK_FLAGS, *LIBS))]


def parallel_compiles() -> int:
    """How many compilers run at once: the processors this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # not Linux
        return max(1, os.cpu_count() or 1)


def compile_objects(
    jobs: Sequence[Job],
    progress: Progress | None = None,
    stage: str = "compile",
    expected_s: float = 2.0,
) -> list[Path]:
    """Compile every job (one compiler process each); returns the objects in the order of
    ``jobs``.

    At most :func:`parallel_compiles` compilers run at once, the largest source first
    (longest processing time first: a compile's time grows with its source): the longest
    compile starts at once with a processor of its own, and the others fill the rest, so
    the build ends when the longest compile does whenever the rest fit beside it.
    ``progress(stage, fraction)`` is called every 0.1 s with the elapsed time over
    ``expected_s`` (s), capped at 0.95. A failing compile raises RuntimeError with the end
    of the compiler's messages once the running compiles have finished (no other one starts
    after it).
    """
    cc = compiler()
    t0 = last_report = time.perf_counter()
    pending = sorted(jobs, key=lambda job: -job.source.stat().st_size)
    limit = parallel_compiles()
    failed: tuple[Job, str] | None = None
    with contextlib.ExitStack() as stack:
        running: list[tuple[Job, subprocess.Popen, object]] = []
        while running or (pending and failed is None):
            while pending and failed is None and len(running) < limit:
                job = pending.pop(0)
                # messages to a file, not a pipe: a chatty compiler cannot block on a full pipe
                err = stack.enter_context(tempfile.TemporaryFile(mode="w+"))
                proc = stack.enter_context(subprocess.Popen(job.command(cc), stderr=err, text=True))
                running.append((job, proc, err))
            time.sleep(0.02)
            for entry in [r for r in running if r[1].poll() is not None]:
                running.remove(entry)
                job, proc, err = entry
                if proc.returncode != 0 and failed is None:
                    err.seek(0)
                    failed = (job, err.read()[-4000:])
            now = time.perf_counter()
            if progress is not None and now - last_report >= 0.1:
                last_report = now
                progress(stage, min(0.95, (now - t0) / expected_s))
    if failed is not None:
        raise RuntimeError(f"compiling {failed[0].source.name} failed:\n{failed[1]}")
    return [job.obj for job in jobs]


def link_shared(objects: Sequence[Path], target: Path) -> Path:
    """Link ``objects`` into the shared object ``target`` (with libm); returns it."""
    cmd = [compiler(), *LINK_FLAGS, "-o", str(target), *map(str, objects), *LIBS]
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise RuntimeError(f"linking {target.name} failed:\n{proc.stderr[-4000:]}")
    return target
