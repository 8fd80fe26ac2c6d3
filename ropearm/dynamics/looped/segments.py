"""Sums over consecutive column segments: the per-rope sums over a rope's divisions and the
per-joint sums over a joint's chunks of divisions.

A segment of ``k`` columns is summed by one small kernel of ``k`` columns, mapped over every
run of segments of the same length, so the loop reads each value once and keeps the sum in
registers. The sum runs from the segment's first column to its last, the order in which a
product with a sparse 0/1 constant adds them, so the results are the same bits; but a
sparse product reads two index arrays per value and cannot keep its sums in registers
(about three times the time here).
"""

from __future__ import annotations

import itertools
from functools import cache

import casadi as ca

from .indexing import RopeIndex

SX, MX = ca.SX, ca.MX


@cache
def sum_kernel(rows: int, columns: int) -> ca.Function:
    """The sum of the ``columns`` columns of a ``rows`` x ``columns`` block, left to right."""
    block = SX.sym("block", rows, columns)
    total = block[:, 0]
    for k in range(1, columns):
        total = total + block[:, k]
    return ca.Function(f"ropearm_k_sum_{rows}x{columns}", [block], [total])


def segment_sums(values: MX, lengths: list[int]) -> MX:
    """The sums (rows x segments) of consecutive column segments of ``values`` (rows x
    ``sum(lengths)``), segment ``s`` being the next ``lengths[s]`` columns; zero for a
    segment of none."""
    rows = values.size1()
    if values.size2() != sum(lengths):
        raise AssertionError(f"segment sums: {values.size2()} columns for {sum(lengths)}")
    parts, start = [], 0
    for length, run in itertools.groupby(lengths):
        count = len(list(run))
        if length == 0:
            parts.append(MX.zeros(rows, count))
            continue
        block = values[:, start : start + length * count]
        parts.append(sum_kernel(rows, length).map(count)(block))
        start += length * count
    return ca.horzcat(*parts) if parts else MX(rows, 0)


def rope_sums(values: MX, index: RopeIndex) -> MX:
    """The sum over every rope's divisions (ropes x 1) of ``values`` (1 x divisions, in
    division order), each from the motor outwards, as the unrolled code and the
    unstretched length l0 take them: the stretch l - l0 (about 1e-3 l) cancels
    consistently."""
    return ca.transpose(segment_sums(values, index.divisions_per_rope()))
