"""Where the FMU's C sources are (``fmu_src/``), and the codes Python shares with them.

The variable kinds (``K_TIME`` .. ``K_METHOD``) and the codes of the integration methods
(``RA_METHOD_RK4`` ...) are defined once, in ``fmu_src/common/ra_fmu_kinds.h``, and read from
there (:func:`variable_kinds`, :func:`method_codes`, the latter checked against
:class:`ropearm.enums.FmuMethodCode`), as the loop's contract is read from its header
(:mod:`ropearm.codegen.contract`).
"""

from __future__ import annotations

import functools
from pathlib import Path

from ..codegen.contract import Code, parse_enum
from ..enums import FmuMethodCode, IntegrationMethod

FMU_SRC = Path(__file__).resolve().parent.parent.parent / "fmu_src"
KINDS_ENUM = "RaVarKind"
METHOD_ENUM, METHOD_PREFIX = "RaMethod", "RA_METHOD_"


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


def check_method_codes(text: str) -> dict[str, int]:
    """The FMU's integration-method codes of a header's text (``typedef enum { ... }
    RaMethod;``), by method name; ValueError unless they are :class:`FmuMethodCode` exactly:
    an entry ``RA_METHOD_<NAME> = <code>, /* <name> */`` for every member, ``<name>`` the
    member's method name (:class:`IntegrationMethod` of the same ``NAME``), nothing else."""
    entries = parse_enum(text, METHOD_ENUM)
    found = {n.removeprefix(METHOD_PREFIX): (c.value, c.text) for n, c in entries.items()}
    expected = {c.name: (c.value, IntegrationMethod[c.name].value) for c in FmuMethodCode}
    if found != expected:
        raise ValueError(
            f"{METHOD_ENUM}: the header has {sorted(found.items())}, ropearm.enums.FmuMethodCode "
            f"{sorted(expected.items())} (NAME: (code, method name)); change both together"
        )
    return {name: code for code, name in found.values()}


@functools.cache
def method_codes() -> dict[str, int]:
    """The FMU's integration-method codes of :func:`kinds_header`, by method name
    (``{"rk4": 0, "implicit-midpoint": 1}``), checked by :func:`check_method_codes`."""
    return check_method_codes(kinds_header().read_text())
