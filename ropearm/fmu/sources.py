"""Where the FMU's C sources are (``fmu_src/``), and the codes Python shares with them.

The variable kinds (``K_TIME`` .. ``K_METHOD``) are defined once, in
``fmu_src/common/ra_fmu_kinds.h``, and read from there (:func:`variable_kinds`), as the
loop's contract is read from its header (:mod:`ropearm.codegen.contract`).
"""

from __future__ import annotations

import functools
from pathlib import Path

from ..codegen.contract import Code, parse_enum

FMU_SRC = Path(__file__).resolve().parent.parent.parent / "fmu_src"
KINDS_ENUM = "RaVarKind"


def fmu_source_dir() -> Path:
    """``fmu_src`` of the source tree, or the copy installed as ``ropearm.fmu_src``."""
    if (FMU_SRC / "common" / "ra_fmu.c").is_file():
        return FMU_SRC
    import ropearm.fmu_src as pkg  # the installed copy

    return Path(pkg.__file__).resolve().parent


def kinds_header() -> Path:
    """The header that defines the variable kinds."""
    return fmu_source_dir() / "common" / "ra_fmu_kinds.h"


@functools.cache
def variable_kinds() -> dict[str, Code]:
    """The ``RaVarKind`` entries of :func:`kinds_header`, by name (``K_TIME`` ...)."""
    return parse_enum(kinds_header().read_text(), KINDS_ENUM)
