"""Per-user cache of compiled model libraries, keyed by a content hash.

The key hashes everything the library is made from: the topology, the source of the code
that builds the expression graph and compiles it (``compile.py``, with the flags), of the C
loop and its header, the CasADi version, and the compiler with its flags. The cache lives in
``$ROPEARM_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME/ropearm`` (default
``~/.cache/ropearm``).
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import shutil
import subprocess
from pathlib import Path

import casadi

PACKAGE_DIR = Path(__file__).resolve().parent.parent
# the files that determine the generated library (not its Python binding): the expression
# graph, the build, the compile path with its flags, the loop's C and its header
SOURCE_GLOBS = (
    "dynamics/*.py",
    "dynamics/looped/*.py",
    "codegen/build.py",
    "codegen/compile.py",
    "codegen/csrc/*",
)


def cache_dir() -> Path:
    env = os.environ.get("ROPEARM_CACHE_DIR")
    if env:
        return Path(env).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "ropearm"


def compiler() -> str:
    """The C compiler command: ``$CC`` if set, else ``cc``."""
    cc = os.environ.get("CC", "cc")
    if shutil.which(cc) is None:
        raise RuntimeError(f"no C compiler: {cc!r} is not on PATH (install gcc, or set CC)")
    return cc


@functools.lru_cache(maxsize=4)
def compiler_version(cc: str) -> str:
    out = subprocess.run([cc, "--version"], capture_output=True, text=True, check=False)
    return (out.stdout or out.stderr).splitlines()[0] if (out.stdout or out.stderr) else cc


@functools.lru_cache(maxsize=1)
def source_digest() -> str:
    """Hash of the Python and C sources that determine the generated library."""
    h = hashlib.sha256()
    for pattern in SOURCE_GLOBS:
        for path in sorted(PACKAGE_DIR.glob(pattern)):
            if path.is_file():
                h.update(str(path.relative_to(PACKAGE_DIR)).encode())
                h.update(path.read_bytes())
    return h.hexdigest()


def library_key(topology_dict: dict, cc: str, flags: list[str]) -> str:
    blob = json.dumps(
        {
            "topology": topology_dict,
            "sources": source_digest(),
            "casadi": casadi.__version__,
            "cc": compiler_version(cc),
            "flags": flags,
        },
        sort_keys=True,
        separators=(",", ":"),
    )
    return hashlib.sha256(blob.encode()).hexdigest()[:32]
