"""The C contract of the compiled loop, read from its header ``csrc/ropearm_loop.h``.

The header is the one definition of the loop's public functions, its status codes and the
signal kinds of the input table. This module parses it at import (regular expressions over
the ``RA_LOOP_API`` prototypes and the ``typedef enum`` blocks, the comment after every enum
entry being its human text), so the ctypes signatures (``library.py``), the status texts
(``sim/simulate.py``) and the signal codes cannot drift from the C. The FMU's variable kinds
are read the same way (:func:`parse_enum`) from ``fmu_src/common/ra_fmu_kinds.h`` by
``ropearm/fmu/variables.py``.

Header rules (checked here: a declaration this module cannot read raises at import):
prototypes ``RA_LOOP_API <type> ropearm_<name>(<params>);`` with the types of
:data:`C_TYPES` (optionally ``const`` and one ``*``); enum entries ``NAME = value, /* text */``;
conditional declarations in ``#ifdef MACRO`` ... ``#endif`` blocks, not nested.
"""

from __future__ import annotations

import ctypes
import enum
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

LOOP_HEADER = Path(__file__).resolve().parent / "csrc" / "ropearm_loop.h"
API_MACRO = "RA_LOOP_API"
STATUS_ENUM, STATUS_PREFIX = "RaLoopStatus", "RA_LOOP_"
SIGNAL_ENUM, SIGNAL_PREFIX = "RaSignalKind", "RA_SIGNAL_"
JACOBIAN_MACRO = "RA_WITH_JVP"  # the declarations only libraries with the Jacobian define

#: C scalar types of the header and their ctypes (``void`` only as a return type)
C_TYPES: dict[str, Any] = {
    "void": None,
    "int": ctypes.c_int,
    "long": ctypes.c_long,
    "double": ctypes.c_double,
}

_COMMENT = re.compile(r"/\*.*?\*/", re.S)
_IFDEF = re.compile(r"^[ \t]*#[ \t]*ifdef[ \t]+(\w+)[ \t]*$(.*?)^[ \t]*#[ \t]*endif\b", re.M | re.S)
_PROTO = re.compile(
    rf"\b{API_MACRO}\s+(?P<ret>[A-Za-z_][\w\s*]*?)\s*\b(?P<name>\w+)\s*"
    r"\((?P<params>[^()]*)\)\s*;"
)
_ENTRY = re.compile(
    r"(?P<name>[A-Za-z_]\w*)\s*=\s*(?P<value>-?\d+)\s*,?[ \t]*(?:/\*\s*(?P<text>.*?)\s*\*/)?"
)


@dataclass(frozen=True)
class Param:
    """One parameter of a prototype: normalised C type (``const double*``) and name."""

    ctype: str
    name: str


@dataclass(frozen=True)
class Function:
    """One prototype of the header; ``condition`` is the ``#ifdef`` macro around it."""

    name: str
    restype: str
    params: tuple[Param, ...]
    condition: str | None = None

    @property
    def argtypes(self) -> list[Any]:
        """The ctypes argument types, in order."""
        return [ctypes_of(p.ctype) for p in self.params]

    @property
    def ctypes_restype(self) -> Any:
        """The ctypes return type (None for void)."""
        return ctypes_of(self.restype)


@dataclass(frozen=True)
class Code:
    """One enum entry: name, value and the one-line text of its comment."""

    name: str
    value: int
    text: str


@dataclass(frozen=True)
class LoopContract:
    """Everything the header defines that the Python side uses."""

    functions: dict[str, Function]
    status: dict[int, Code]  # code -> entry of RaLoopStatus
    signal_kinds: dict[str, Code]  # "constant", "ramp", ... -> entry of RaSignalKind
    n_wrench: int  # wrench input channels after the ropes'
    fb_header: int  # values of a feedback block before its matrices (n_y, period_s)

    def optional(self, condition: str) -> set[str]:
        """The functions declared only under ``#ifdef condition``."""
        return {f.name for f in self.functions.values() if f.condition == condition}

    def bind(self, lib: ctypes.CDLL) -> set[str]:
        """Set ``argtypes`` and ``restype`` of every header function that ``lib`` exports;
        returns their names. An unconditional function missing from ``lib`` raises, and so
        does a conditional group that is only partly there."""
        bound = set()
        for f in self.functions.values():
            if not hasattr(lib, f.name):
                if f.condition is None:
                    raise RuntimeError(f"{lib._name}: {f.name} of {LOOP_HEADER.name} missing")
                continue
            fn = getattr(lib, f.name)
            fn.argtypes = f.argtypes
            fn.restype = f.ctypes_restype
            bound.add(f.name)
        for cond in {f.condition for f in self.functions.values()} - {None}:
            group = self.optional(cond)
            if bound & group and not group <= bound:
                raise RuntimeError(f"{lib._name}: only {sorted(bound & group)} of {cond} found")
        return bound


def normalise_type(text: str) -> str:
    """A C type in the form of :data:`C_TYPES` keys, e.g. ``const  double *`` ->
    ``const double*``; raises ValueError for a type the mapping does not cover."""
    t = re.sub(r"\s*\*\s*", "*", " ".join(text.split()))
    base = t.removeprefix("const ").rstrip("*")
    if base not in C_TYPES or t.count("*") > 1 or (base == "void" and "*" in t):
        raise ValueError(f"C type {text!r} is not one of {sorted(C_TYPES)} (with const, *)")
    return t


def ctypes_of(ctype: str) -> Any:
    """The ctypes type of a normalised C type (pointers -> ``POINTER(base)``)."""
    base = C_TYPES[ctype.removeprefix("const ").rstrip("*")]
    return ctypes.POINTER(base) if ctype.endswith("*") else base


def _params(text: str) -> tuple[Param, ...]:
    text = " ".join(text.split())
    if text in ("", "void"):
        return ()
    out = []
    for part in text.split(","):
        m = re.fullmatch(r"\s*(?P<type>.*?[\s*])(?P<name>\w+)\s*", part)
        if m is None:
            raise ValueError(f"cannot read the parameter {part.strip()!r}")
        out.append(Param(normalise_type(m["type"]), m["name"]))
    return tuple(out)


def parse_prototypes(text: str) -> dict[str, Function]:
    """Every ``RA_LOOP_API`` prototype of a header's text, by name."""
    code = _COMMENT.sub(" ", text)
    blocks = [(m.start(2), m.end(2), m[1]) for m in _IFDEF.finditer(code)]
    out: dict[str, Function] = {}
    for m in _PROTO.finditer(code):
        cond = next((c for a, b, c in blocks if a <= m.start() < b), None)
        if m["name"] in out:
            raise ValueError(f"{m['name']} is declared twice")
        out[m["name"]] = Function(m["name"], normalise_type(m["ret"]), _params(m["params"]), cond)
    uses = [
        line
        for line in code.splitlines()
        if re.search(rf"\b{API_MACRO}\b", line) and not line.lstrip().startswith("#")
    ]
    if len(uses) != len(out):
        raise ValueError(f"{len(uses)} {API_MACRO} declarations but {len(out)} readable ones")
    return out


def parse_enum(text: str, type_name: str) -> dict[str, Code]:
    """The entries of ``typedef enum { ... } type_name;`` in a header's text, by name; every
    entry needs an explicit value and a comment (its text), values unique."""
    m = re.search(rf"typedef\s+enum\s*\{{(?P<body>[^{{}}]*)\}}\s*{type_name}\s*;", text, re.S)
    if m is None:
        raise ValueError(f"no typedef enum {type_name}")
    body = m["body"]
    entries = {
        e["name"]: Code(e["name"], int(e["value"]), e["text"] or "") for e in _ENTRY.finditer(body)
    }
    names_in_body = re.findall(r"^\s*([A-Za-z_]\w*)\b", _COMMENT.sub("", body), re.M)
    if sorted(names_in_body) != sorted(entries):
        raise ValueError(f"{type_name}: entries {names_in_body} not all of the form NAME = value")
    missing = [n for n, c in entries.items() if not c.text]
    if missing:
        raise ValueError(f"{type_name}: no comment (text) after {missing}")
    values = [c.value for c in entries.values()]
    if len(set(values)) != len(values):
        raise ValueError(f"{type_name}: repeated values {values}")
    return entries


def parse_define(text: str, name: str) -> int:
    """The integer value of ``#define name <int>`` in a header's text."""
    m = re.search(rf"^[ \t]*#[ \t]*define[ \t]+{name}[ \t]+(-?\d+)\b", text, re.M)
    if m is None:
        raise ValueError(f"no integer #define {name}")
    return int(m[1])


def parse_loop_header(text: str) -> LoopContract:
    """The :class:`LoopContract` of the text of ``ropearm_loop.h`` (or of an edited copy)."""
    status = parse_enum(text, STATUS_ENUM)
    kinds = parse_enum(text, SIGNAL_ENUM)
    for codes, prefix in ((status, STATUS_PREFIX), (kinds, SIGNAL_PREFIX)):
        bad = [n for n in codes if not n.startswith(prefix)]
        if bad:
            raise ValueError(f"enum entries {bad} lack the prefix {prefix}")
    return LoopContract(
        functions=parse_prototypes(text),
        status={c.value: c for c in status.values()},
        signal_kinds={n.removeprefix(SIGNAL_PREFIX).lower(): c for n, c in kinds.items()},
        n_wrench=parse_define(text, "RA_LOOP_N_WRENCH"),
        fb_header=parse_define(text, "RA_LOOP_FB_HEADER"),
    )


LOOP = parse_loop_header(LOOP_HEADER.read_text())

#: the loop's status codes (``LoopStatus.NONFINITE`` == RA_LOOP_NONFINITE ...)
LoopStatus = enum.IntEnum(  # type: ignore[misc]
    "LoopStatus", {c.name.removeprefix(STATUS_PREFIX): c.value for c in LOOP.status.values()}
)
#: status code -> human text (the header's comment)
STATUS_TEXT: dict[int, str] = {code: c.text for code, c in LOOP.status.items()}
#: signal kind name ("constant", "ramp", "sine", "table", "linear") -> code of the table
SIGNAL_KINDS: dict[str, int] = {name: c.value for name, c in LOOP.signal_kinds.items()}
#: wrench input channels after the ropes' (platform force, torque; tip force, torque)
N_WRENCH: int = LOOP.n_wrench
#: values of a feedback block before S, K, y_op, lo, hi (n_y, period_s; see the header)
FB_HEADER: int = LOOP.fb_header
