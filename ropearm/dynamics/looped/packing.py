"""Named blocks of the loop kernels' arguments.

A loop carry is one packed column (:meth:`Pack.sym`, :meth:`Pack.join`); the per-step
arguments and results are one argument per block (:meth:`Pack.syms`, :meth:`Pack.args`),
so that a ``map`` or ``mapaccum`` reads and writes each as a contiguous array instead of
interleaving rows (a packed per-step matrix costs a transposing copy per call).
"""

from __future__ import annotations

import casadi as ca

SX = ca.SX


class Pack:
    """An ordered list of named row blocks ``(name, rows)``."""

    def __init__(self, *fields: tuple[str, int]) -> None:
        self.fields = tuple(fields)
        self.offsets: dict[str, tuple[int, int]] = {}
        k = 0
        for name, rows in self.fields:
            self.offsets[name] = (k, k + rows)
            k += rows
        self.size = k

    def sym(self, label: str) -> tuple[SX, dict[str, SX]]:
        """A symbolic column and its blocks by name."""
        column = SX.sym(label, self.size)
        return column, {name: column[a:b] for name, (a, b) in self.offsets.items()}

    def syms(self, label: str) -> tuple[list[SX], dict[str, SX]]:
        """One symbolic argument per block (each its own loop array: no packing copies),
        as a list in block order and by name."""
        args = [SX.sym(f"{label}_{name}", rows) for name, rows in self.fields]
        return args, dict(zip([name for name, _ in self.fields], args, strict=True))

    def args(self, blocks: dict) -> list:
        """The arrays of ``blocks`` in block order (the arguments of a kernel built with
        :meth:`syms`)."""
        return [blocks[name] for name, _ in self.fields]

    def join(self, blocks: dict):
        """The packed column (SX) or matrix (MX, one column per loop step) of ``blocks``."""
        missing = [name for name, _ in self.fields if name not in blocks]
        if missing:
            raise AssertionError(f"pack: blocks {missing} missing")
        return ca.vertcat(*[blocks[name] for name, _ in self.fields])


def flat3(m: SX) -> SX:
    """A 3x3 matrix as 9 entries (column major)."""
    return ca.reshape(m, 9, 1)


def mat3(v):
    """The 3x3 matrix of 9 entries (column major)."""
    return ca.reshape(v, 3, 3)
