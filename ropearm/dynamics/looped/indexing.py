"""Index arrays of the looped code: where every rope division, interior point and coupled
pair reads its inputs. Plain integers from the topology, built once per topology.

Divisions are numbered rope by rope from the motor (the order of the ``tension`` output);
a division whose two points lie on one body is *inner* (its geometry is a derived constant),
the others cross one joint, from body ``b`` to body ``b + 1``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np
import scipy.sparse as sps

from ...model.description import ElasticityLaw
from ..topology import Topology


@dataclass
class RopeIndex:
    """Where the divisions and interior points of all ropes read and write.

    The divisions across a joint (``cross``) are ordered joint by joint, rope by rope, so
    the loop over them reads the joint poses in runs.
    """

    n_divisions: int = 0
    rope_of: list[int] = field(default_factory=list)  # rope of every division
    first: list[int] = field(default_factory=list)  # first division of every rope
    last: list[int] = field(default_factory=list)  # last division of every rope
    cross: list[int] = field(default_factory=list)  # divisions across a joint
    inner: list[int] = field(default_factory=list)  # divisions inside one body
    start_body: list[int] = field(default_factory=list)  # by division
    end_body: list[int] = field(default_factory=list)
    start_point: list[int] = field(default_factory=list)  # row of ropes.points, by division
    end_point: list[int] = field(default_factory=list)
    interior: list[int] = field(default_factory=list)  # division before every interior point
    chunk: int = 1  # cross divisions per kernel call: all at one joint

    @classmethod
    def of(cls, top: Topology) -> RopeIndex:
        index, point = cls(), 0
        for r, bodies in enumerate(top.rope_bodies):
            index.first.append(index.n_divisions)
            for j in range(1, len(bodies)):
                g = index.n_divisions
                index.rope_of.append(r)
                index.start_body.append(bodies[j - 1])
                index.end_body.append(bodies[j])
                index.start_point.append(point + j - 1)
                index.end_point.append(point + j)
                (index.inner if bodies[j - 1] == bodies[j] else index.cross).append(g)
                if j < len(bodies) - 1:
                    index.interior.append(g)
                index.n_divisions += 1
            index.last.append(index.n_divisions - 1)
            point += len(bodies)
        index.cross.sort(key=lambda g: (index.start_body[g], index.rope_of[g]))
        crossing = np.bincount([index.start_body[g] for g in index.cross], minlength=1)
        index.chunk = max(int(np.gcd.reduce(crossing[crossing > 0])), 1) if index.cross else 1
        return index

    def chunk_joints(self) -> list[int]:
        """The joint (0-based: from body j to body j + 1) of every chunk of ``chunk``
        consecutive cross divisions (the number of ropes through every joint is a multiple
        of ``chunk``: their greatest common divisor)."""
        return [self.start_body[g] for g in self.cross[:: self.chunk]]

    def cross_then_inner(self) -> list[int]:
        """Position of every division in ``[cross divisions, inner divisions]``."""
        order = np.empty(self.n_divisions, dtype=int)
        order[self.cross + self.inner] = np.arange(self.n_divisions)
        return order.tolist()

    def divisions_per_rope(self) -> list[int]:
        """How many divisions every rope has (consecutive in division order)."""
        return [last - first + 1 for first, last in zip(self.first, self.last, strict=True)]

    def chunks_per_joint(self, n_joints: int) -> list[int]:
        """How many chunks of cross divisions every joint has (consecutive in chunk order,
        joint by joint; none for a joint no rope crosses)."""
        return np.bincount(self.chunk_joints(), minlength=n_joints).tolist()


def pair_difference(top: Topology) -> sps.csc_matrix:
    """C with ``(C theta)_p = theta_i1 - theta_i0`` for every coupled pair p."""
    pairs = top.coupled_pairs()
    rows, cols, vals = [], [], []
    for p, (_g, i0, i1) in enumerate(pairs):
        rows += [p, p]
        cols += [i1, i0]
        vals += [1.0, -1.0]
    return sps.csc_matrix((vals, (rows, cols)), shape=(len(pairs), top.n_joints))


def group_sum(top: Topology) -> sps.csc_matrix:
    """The (2 groups x joints) matrix of the total bending (alpha, beta) of every group."""
    rows, cols = [], []
    for g, links in enumerate(top.group_links()):
        for k in links:
            for axis in (0, 1):
                rows.append(2 * g + axis)
                cols.append(2 * k + axis)
    return sps.csc_matrix(
        (np.ones(len(rows)), (rows, cols)), shape=(2 * top.n_groups, top.n_joints)
    )


def sparse_dm(m: sps.spmatrix) -> ca.DM:
    """A CasADi constant with the sparsity of ``m`` (products with it loop over its
    non-zeros only, in column order)."""
    m = sps.csc_matrix(m)
    m.sort_indices()
    pattern = ca.Sparsity(m.shape[0], m.shape[1], m.indptr.tolist(), m.indices.tolist())
    return ca.DM(pattern, m.data.tolist())


def inverse_permutation(order: list[int]) -> list[int]:
    """The position of every index in ``order``."""
    out = np.empty(len(order), dtype=int)
    out[order] = np.arange(len(order))
    return out.tolist()


def by_law(top: Topology, kernel_of, columns: list) -> ca.MX:
    """A per-rope kernel over every rope (``columns``: one array per argument, a column
    per rope), each rope with its elasticity law's kernel (``kernel_of(law)``): one loop
    per law, the results back in rope order."""
    parts, order = [], []
    for law in ElasticityLaw:
        ropes = [r for r, rope_law in enumerate(top.laws) if rope_law is law]
        if ropes:
            parts.append(kernel_of(law).map(len(ropes))(*[c[:, ropes] for c in columns]))
            order += ropes
    return ca.horzcat(*parts)[:, inverse_permutation(order)]
