"""Topology: the structural part of a model that fixes the generated code.

Two model descriptions with the same topology share one expression graph and one compiled
library; every number (masses, lengths, rope moduli, hole positions, friction, pretension,
elasticity law) is a run-time parameter. The topology is: the group sizes and, for every
driving rope, the body of each contact point.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass

from ..model.description import ModelDescription


@dataclass(frozen=True, slots=True)
class Topology:
    """Group sizes and rope routing (bodies only); hashable, JSON-able."""

    group_sizes: tuple[int, ...]
    rope_bodies: tuple[tuple[int, ...], ...]
    capstan: bool = False

    @classmethod
    def of(cls, model: ModelDescription, capstan: bool | None = None) -> Topology:
        """The topology of ``model``; ``capstan`` defaults to whether any rope has friction.

        A frictionless topology compiles without the capstan terms (angles, sliding speeds,
        exponentials), which makes its right-hand side about twice as fast; its friction
        parameters are ignored. Pass ``capstan=True`` to keep friction tunable from zero.
        """
        has_friction = any(f > 0.0 for r in model.driving_ropes for f in r.friction)
        if capstan is None:
            capstan = has_friction
        elif has_friction and not capstan:
            raise ValueError(
                "capstan: the model has friction > 0, so capstan=False would "
                "silently drop it; pass capstan=True or None"
            )
        return cls(
            group_sizes=tuple(len(g.links) for g in model.groups),
            rope_bodies=tuple(tuple(p.body for p in r.points) for r in model.driving_ropes),
            capstan=bool(capstan),
        )

    @property
    def n_links(self) -> int:
        return sum(self.group_sizes)

    @property
    def n_groups(self) -> int:
        return len(self.group_sizes)

    @property
    def n_joints(self) -> int:
        return 2 * self.n_links

    @property
    def n_ropes(self) -> int:
        return len(self.rope_bodies)

    @property
    def nq(self) -> int:
        """Configuration size: position (3) + quaternion (4) + joint angles."""
        return 7 + self.n_joints

    @property
    def nv(self) -> int:
        """Velocity size: platform twist (6) + joint rates."""
        return 6 + self.n_joints

    @property
    def nx(self) -> int:
        return self.nq + self.nv

    @property
    def n_divisions(self) -> int:
        return sum(len(b) - 1 for b in self.rope_bodies)

    def group_links(self) -> list[list[int]]:
        """0-based link indices of every group."""
        out, k = [], 0
        for n in self.group_sizes:
            out.append(list(range(k, k + n)))
            k += n
        return out

    def to_dict(self) -> dict:
        return {
            "group_sizes": list(self.group_sizes),
            "rope_bodies": [list(b) for b in self.rope_bodies],
            "capstan": self.capstan,
        }

    def digest(self) -> str:
        text = json.dumps(self.to_dict(), separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()
