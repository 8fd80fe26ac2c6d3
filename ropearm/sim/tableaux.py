"""Butcher tableaux of the explicit Runge-Kutta methods the compiled loop runs."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..enums import EXPLICIT_METHODS


@dataclass(frozen=True)
class ButcherTableau:
    """An explicit Runge-Kutta method: ``a`` strictly lower triangular (s x s), ``b``, ``c``."""

    name: str
    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    order: int

    @property
    def stages(self) -> int:
        return int(self.b.size)

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return (
            np.ascontiguousarray(self.a, dtype=float).reshape(-1),
            np.ascontiguousarray(self.b, dtype=float),
            np.ascontiguousarray(self.c, dtype=float),
        )


def _t(name: str, a, b, order: int) -> ButcherTableau:
    a = np.array(a, dtype=float)
    return ButcherTableau(name, a, np.array(b, dtype=float), a.sum(axis=1), order)


TABLEAUX: dict[str, ButcherTableau] = {
    "euler": _t("euler", [[0.0]], [1.0], 1),
    "rk2": _t("rk2", [[0.0, 0.0], [1.0, 0.0]], [0.5, 0.5], 2),
    "rk3": _t(
        "rk3", [[0.0, 0.0, 0.0], [0.5, 0.0, 0.0], [-1.0, 2.0, 0.0]], [1 / 6, 2 / 3, 1 / 6], 3
    ),
    "rk4": _t(
        "rk4",
        [[0, 0, 0, 0], [0.5, 0, 0, 0], [0, 0.5, 0, 0], [0, 0, 1, 0]],
        [1 / 6, 1 / 3, 1 / 3, 1 / 6],
        4,
    ),
}
if tuple(TABLEAUX) != EXPLICIT_METHODS:  # the names: one definition, in ropearm/enums.py
    raise RuntimeError(f"tableaux {list(TABLEAUX)} differ from {list(EXPLICIT_METHODS)}")


def tableau(name: str) -> ButcherTableau:
    try:
        return TABLEAUX[name]
    except KeyError:
        raise ValueError(f"method: must be one of {sorted(TABLEAUX)}, got {name!r}") from None
