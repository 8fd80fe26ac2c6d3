"""Scalar, vector and inertia checks that raise :class:`ModelError` naming the field."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from .errors import ModelError

Vec3 = tuple[float, float, float]
Mat3 = tuple[Vec3, Vec3, Vec3]


def number(
    field: str,
    value: Any,
    *,
    lo: float | None = None,
    lo_open: bool = False,
    hi: float | None = None,
    hi_open: bool = False,
) -> float:
    """A finite float within ``[lo, hi]`` (or the open variant); names ``field`` if not."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise ModelError(field, f"must be a number, got {value!r}")
    x = float(value)
    rng = _range_text(lo, lo_open, hi, hi_open)
    if not math.isfinite(x):
        raise ModelError(field, f"must be finite and in {rng}, got {x!r}")
    if lo is not None and (x < lo or (lo_open and x == lo)):
        raise ModelError(field, f"must be in {rng}, got {x!r}")
    if hi is not None and (x > hi or (hi_open and x == hi)):
        raise ModelError(field, f"must be in {rng}, got {x!r}")
    return x


def integer(field: str, value: Any, *, lo: int, hi: int) -> int:
    """An integer within ``[lo, hi]``."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise ModelError(field, f"must be an integer in [{lo}, {hi}], got {value!r}")
    if not lo <= int(value) <= hi:
        raise ModelError(field, f"must be an integer in [{lo}, {hi}], got {value!r}")
    return int(value)


def _range_text(lo: float | None, lo_open: bool, hi: float | None, hi_open: bool) -> str:
    left = "(" if lo is None or lo_open else "["
    right = ")" if hi is None or hi_open else "]"
    return f"{left}{'-inf' if lo is None else lo}, {'inf' if hi is None else hi}{right}"


def vec3(field: str, value: Any) -> Vec3:
    """Three finite floats."""
    if isinstance(value, (str, bytes)) or not isinstance(value, Sequence) or len(value) != 3:
        raise ModelError(field, f"must be a list of 3 finite numbers, got {value!r}")
    return tuple(number(f"{field}[{i}]", v) for i, v in enumerate(value))  # type: ignore[return-value]


def quaternion(field: str, value: Any) -> tuple[float, float, float, float]:
    """A non-zero quaternion (w, x, y, z), returned normalised."""
    if isinstance(value, (str, bytes)) or not isinstance(value, Sequence) or len(value) != 4:
        raise ModelError(field, f"must be a list of 4 numbers (w, x, y, z), got {value!r}")
    q = np.array([number(f"{field}[{i}]", v) for i, v in enumerate(value)])
    n = float(np.linalg.norm(q))
    if n < 1e-12:
        raise ModelError(field, "must have a norm > 0 (it is normalised), got 0")
    return tuple(float(v) for v in q / n)  # type: ignore[return-value]


def inertia(field: str, value: Any) -> Mat3:
    """A physically valid inertia tensor about the centre of mass, in kg*m^2.

    Symmetric (to 1e-9 relative), positive definite, and its principal moments obey the
    triangle inequality I1 + I2 >= I3 (to 1e-9 relative).
    """
    rows_ok = (
        isinstance(value, Sequence)
        and not isinstance(value, (str, bytes))
        and len(value) == 3
        and all(
            isinstance(r, Sequence) and not isinstance(r, (str, bytes)) and len(r) == 3
            for r in value
        )
    )
    if not rows_ok:
        raise ModelError(field, f"must be a 3x3 list of lists (kg*m^2), got {value!r}")
    m = np.array([[number(f"{field}[{i}][{j}]", value[i][j]) for j in range(3)] for i in range(3)])
    scale = max(float(np.max(np.abs(m))), 1e-300)
    if float(np.max(np.abs(m - m.T))) > 1e-9 * scale:
        raise ModelError(field, "must be symmetric (to 1e-9 relative)")
    m = 0.5 * (m + m.T)
    eig = np.linalg.eigvalsh(m)
    if eig[0] <= 0.0:
        raise ModelError(field, f"must be positive definite, principal moments are {eig.tolist()}")
    if eig[0] + eig[1] < eig[2] * (1.0 - 1e-9):
        raise ModelError(
            field,
            "principal moments must satisfy the triangle inequality I1 + I2 >= I3, got "
            f"{eig.tolist()}",
        )
    return tuple(tuple(float(v) for v in row) for row in m)  # type: ignore[return-value]


def mapping(
    field: str, value: Any, required: Sequence[str], optional: Sequence[str] = ()
) -> Mapping[str, Any]:
    """A JSON object with exactly the given keys (optional ones may be missing)."""
    if not isinstance(value, Mapping):
        raise ModelError(field, f"must be an object, got {type(value).__name__}")
    allowed = set(required) | set(optional)
    for key in value:
        if key not in allowed:
            raise ModelError(
                f"{field}.{key}" if field else str(key),
                f"unknown key; allowed keys are {sorted(allowed)}",
            )
    for key in required:
        if key not in value:
            raise ModelError(f"{field}.{key}" if field else key, "is required")
    return value


def sequence(field: str, value: Any, *, min_len: int = 0) -> Sequence[Any]:
    """A JSON list with at least ``min_len`` items."""
    if isinstance(value, (str, bytes, Mapping)) or not isinstance(value, Sequence):
        raise ModelError(field, f"must be a list, got {type(value).__name__}")
    if len(value) < min_len:
        raise ModelError(field, f"must have at least {min_len} items, got {len(value)}")
    return value


def number_or_list(field: str, value: Any, n: int, what: str, **bounds: Any) -> tuple[float, ...]:
    """``n`` numbers within ``bounds`` (as :func:`number`): one number for all of them, or a
    list of exactly ``n`` (``what`` says which, for the message)."""
    if isinstance(value, (int, float, np.floating, np.integer)) and not isinstance(value, bool):
        return (number(field, value, **bounds),) * n
    items = sequence(field, value)
    if len(items) != n:
        raise ModelError(field, f"must be a number or a list of {what}, got {len(items)}")
    return tuple(number(f"{field}[{i}]", v, **bounds) for i, v in enumerate(items))


def choice(field: str, value: Any, allowed: Sequence[str]) -> str:
    if value not in allowed:
        raise ModelError(field, f"must be one of {list(allowed)}, got {value!r}")
    return str(value)
