"""The FMU's unit definitions: every unit a variable uses, with its SI base-unit exponents
(FMI ``<BaseUnit>``) and display units (``deg`` for angles).

Dimensionless variables (quaternion components, friction coefficients) have ``unit="1"``.
"""

from __future__ import annotations

import math

#: unit name -> exponents of the SI base units (kg, m, s, rad); the FMI attribute names
BASE_UNITS: dict[str, dict[str, int]] = {
    "1": {},
    "s": {"s": 1},
    "m": {"m": 1},
    "rad": {"rad": 1},
    "m/s": {"m": 1, "s": -1},
    "s/m": {"s": 1, "m": -1},
    "rad/s": {"rad": 1, "s": -1},
    "N": {"kg": 1, "m": 1, "s": -2},
    "N.m": {"kg": 1, "m": 2, "s": -2},
    "J": {"kg": 1, "m": 2, "s": -2},
    "Pa": {"kg": 1, "m": -1, "s": -2},
    "kg.m/s": {"kg": 1, "m": 1, "s": -1},
    "kg.m2/s": {"kg": 1, "m": 2, "s": -1},
}

#: unit name -> display units (name, factor): display value = factor x value
DISPLAY_UNITS: dict[str, tuple[tuple[str, float], ...]] = {
    "rad": (("deg", 180.0 / math.pi),),
    "rad/s": (("deg/s", 180.0 / math.pi),),
}

DIMENSIONLESS = "1"


def check_unit(name: str) -> str:
    """``name`` if it has a definition here, else ValueError (a new unit needs one)."""
    if name not in BASE_UNITS:
        raise ValueError(f"unit {name!r} has no base-unit definition in ropearm.fmu.units")
    return name


__all__ = ["BASE_UNITS", "DIMENSIONLESS", "DISPLAY_UNITS", "check_unit"]
