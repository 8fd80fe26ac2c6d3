"""Topology: the structural part of a model that fixes the generated code.

Two model descriptions with the same topology share one expression graph and one compiled
library; every number (masses, lengths, rope moduli, hole positions, friction, pretension)
is a run-time parameter. The topology is: the group sizes, for every driving rope the body of
each contact point and its elasticity law (:class:`ElasticityLaw`: the generated code holds
the chosen law only), whether capstan friction is compiled in, and the model variant with its
formulation (``elastic``/``aba``, ``rigid-connecting`` or ``rigid`` with ``reduced`` or
``expansion``), and the obstacles' shapes and frames (their poses, sizes and contact
parameters are parameters too).

Beside it, the plain matrices and checks that need only the topology:
:func:`constraint_matrix` and :func:`group_matrix` (the connecting ropes' constraint and the
reduction to group coordinates) and :func:`looped_routing_problem` (whether the looped code
can express the rope routing). This module imports nothing of the code generation.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
from dataclasses import dataclass

import numpy as np

from ..enums import CODEGEN_MODES, ELASTIC_FORMULATION, OBSTACLE_FRAMES, OBSTACLE_SHAPES, VARIANTS
from ..enums import VARIANT_FORMULATIONS as FORMULATIONS
from ..model.description import ELASTICITY_LAWS, ElasticityLaw, ModelDescription

#: the automatic choice loops above this many velocity coordinates plus rope divisions: the
#: unrolled code is faster below it (benchmarks/bench_scale.py), the looped one builds in
#: seconds at any size
LOOPED_ABOVE = 1000


@dataclass(frozen=True, slots=True)
class Topology:
    """Group sizes, rope routing (bodies only) and laws, variant; hashable, JSON-able.

    ``laws``: the elasticity law of every driving rope (names or :class:`ElasticityLaw`,
    stored as the enum); None means the paper's law for every rope. ``obstacles``: the
    ``(shape, frame)`` of every obstacle, in the description's order (none: the code of an
    arm alone, exactly as without an environment).
    """

    group_sizes: tuple[int, ...]
    rope_bodies: tuple[tuple[int, ...], ...]
    capstan: bool = False
    variant: str = "elastic"
    formulation: str = ELASTIC_FORMULATION
    jacobian: bool = False
    laws: tuple[ElasticityLaw, ...] | None = None
    codegen: str = "unrolled"
    obstacles: tuple[tuple[str, str], ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "laws", self._checked_laws())
        object.__setattr__(self, "obstacles", tuple(tuple(o) for o in self.obstacles))
        for i, (shape, frame) in enumerate(self.obstacles):
            if shape not in OBSTACLE_SHAPES or frame not in OBSTACLE_FRAMES:
                raise ValueError(
                    f"obstacles[{i}]: shape must be one of {list(OBSTACLE_SHAPES)} and frame "
                    f"one of {list(OBSTACLE_FRAMES)}, got {(shape, frame)!r}"
                )
        if self.codegen not in CODEGEN_MODES:
            raise ValueError(f"codegen: must be one of {list(CODEGEN_MODES)}, got {self.codegen!r}")
        if self.variant not in VARIANTS:
            raise ValueError(f"variant: must be one of {list(VARIANTS)}, got {self.variant!r}")
        allowed = FORMULATIONS[self.variant]
        if self.jacobian and self.formulation == "expansion":
            raise ValueError(
                "jacobian: not available for the expansion formulation; use "
                "the reduced one for implicit integration"
            )
        if self.formulation not in allowed:
            raise ValueError(
                f"formulation: the {self.variant} variant allows {list(allowed)}, "
                f"got {self.formulation!r}"
            )

    def _checked_laws(self) -> tuple[ElasticityLaw, ...]:
        if self.laws is None:
            return (ElasticityLaw.PAPER,) * len(self.rope_bodies)
        laws = tuple(self.laws)
        if len(laws) != len(self.rope_bodies):
            raise ValueError(
                f"laws: need one per driving rope ({len(self.rope_bodies)}), got {len(laws)}"
            )
        for law in laws:
            if law not in ELASTICITY_LAWS:
                raise ValueError(f"laws: must be in {list(ELASTICITY_LAWS)}, got {law!r}")
        return tuple(ElasticityLaw(law) for law in laws)

    @classmethod
    def of(
        cls,
        model: ModelDescription,
        capstan: bool | None = None,
        variant: str = "elastic",
        formulation: str | None = None,
        jacobian: bool = False,
        codegen: str | None = None,
    ) -> Topology:
        """The topology of ``model``; ``capstan`` defaults to whether any rope has friction;
        ``codegen`` (``unrolled`` or ``looped``) to the faster one for the size
        (:func:`automatic_codegen`).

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
        if variant not in VARIANTS:
            raise ValueError(f"variant: must be one of {list(VARIANTS)}, got {variant!r}")
        top = cls(
            group_sizes=tuple(len(g.links) for g in model.groups),
            rope_bodies=tuple(tuple(p.body for p in r.points) for r in model.driving_ropes),
            capstan=bool(capstan),
            variant=variant,
            formulation=formulation or FORMULATIONS[variant][0],
            jacobian=bool(jacobian),
            laws=tuple(ElasticityLaw(r.law) for r in model.driving_ropes),
            obstacles=tuple((o.shape, o.frame) for o in model.obstacles),
        )
        return top.with_codegen(codegen or automatic_codegen(top))

    def with_codegen(self, codegen: str) -> Topology:
        """This topology with code generation mode ``codegen`` (checked: the looped mode
        needs rope routes that go outwards one body at a time)."""
        if codegen == "looped":
            problem = looped_routing_problem(self)
            if problem:
                raise ValueError(f"codegen: {problem}")
        return dataclasses.replace(self, codegen=codegen)

    def without_obstacles(self) -> Topology:
        """This topology without its obstacles (the arm's own part of the code)."""
        return dataclasses.replace(self, obstacles=()) if self.obstacles else self

    def elastic(self) -> Topology:
        """The elastic counterpart (same structure and laws)."""
        return Topology(
            self.group_sizes,
            self.rope_bodies,
            self.capstan,
            laws=self.laws,
            codegen=self.codegen,
            obstacles=self.obstacles,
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
    def n_coordinates(self) -> int:
        """Joint-like coordinates of the state: joint angles, or group angles if reduced."""
        return 2 * self.n_groups if self.formulation == "reduced" else self.n_joints

    @property
    def nq(self) -> int:
        """Configuration size: position (3) + quaternion (4) + joint (or group) angles."""
        return 7 + self.n_coordinates

    @property
    def nv(self) -> int:
        """Velocity size: platform twist (6) + joint (or group) rates."""
        return 6 + self.n_coordinates

    @property
    def nx(self) -> int:
        return self.nq + self.nv

    @property
    def n_obstacles(self) -> int:
        return len(self.obstacles)

    @property
    def n_capsules(self) -> int:
        """The arm's contact capsules: one per link and the tip's (none without obstacles)."""
        return self.n_links + 1 if self.obstacles else 0

    @property
    def n_pairs(self) -> int:
        """Capsule-obstacle pairs: capsule-major (pair ``c * n_obstacles + o``)."""
        return self.n_capsules * self.n_obstacles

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

    def coupled_pairs(self) -> list[tuple[int, int, int]]:
        """(group, i0, i1) for every connecting-rope spring (or rigid constraint): joint-angle
        indices of neighbouring joints of one group about one axis, ordered by group, pair,
        axis."""
        out = []
        for g, links in enumerate(self.group_links()):
            for k0, k1 in itertools.pairwise(links):
                out += [(g, 2 * k0 + axis, 2 * k1 + axis) for axis in (0, 1)]
        return out

    def to_dict(self) -> dict:
        return {
            "group_sizes": list(self.group_sizes),
            "rope_bodies": [list(b) for b in self.rope_bodies],
            "capstan": self.capstan,
            "variant": self.variant,
            "formulation": self.formulation,
            "jacobian": self.jacobian,
            "laws": [law.value for law in self.laws],
            "codegen": self.codegen,
            # only with obstacles, so that an arm alone keeps its digest (and its cached code)
            **({"obstacles": [list(o) for o in self.obstacles]} if self.obstacles else {}),
        }

    def digest(self) -> str:
        """SHA-256 of :meth:`to_dict` (everything that determines the generated code)."""
        text = json.dumps(self.to_dict(), separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()


def automatic_codegen(top: Topology) -> str:
    """``looped`` for arms above :data:`LOOPED_ABOVE` velocity coordinates plus rope
    divisions whose routing it can express, ``unrolled`` otherwise."""
    if top.nv + top.n_divisions > LOOPED_ABOVE and looped_routing_problem(top) is None:
        return "looped"
    return "unrolled"


def constraint_matrix(top: Topology) -> np.ndarray:
    """G of the connecting ropes: a row theta_i1 - theta_i0 per coupled pair
    (:meth:`Topology.coupled_pairs`) over the velocity coordinates of the full formulation.
    It is the rigid-connecting constraint Jacobian and the paper's J_theta."""
    pairs = top.coupled_pairs()
    g = np.zeros((len(pairs), 6 + top.n_joints))
    for row, (_grp, i0, i1) in enumerate(pairs):
        g[row, 6 + i1] = 1.0
        g[row, 6 + i0] = -1.0
    return g


def group_matrix(top: Topology) -> np.ndarray:
    """T with v_full = T v_reduced (every joint of group g moves with the group's angles)."""
    t = np.zeros((6 + top.n_joints, 6 + 2 * top.n_groups))
    t[:6, :6] = np.eye(6)
    for g, links in enumerate(top.group_links()):
        for k in links:
            for axis in (0, 1):
                t[6 + 2 * k + axis, 6 + 2 * g + axis] = 1.0
    return t


def looped_routing_problem(top: Topology) -> str | None:
    """Why the looped code cannot express the rope routing of ``top`` (None if it can): it
    needs every division inside one body or from a body to the next one outwards."""
    for r, bodies in enumerate(top.rope_bodies):
        for b0, b1 in itertools.pairwise(bodies):
            if b1 not in (b0, b0 + 1):
                return (
                    f"rope {r}: a division from body {b0} to body {b1}; the looped code "
                    "needs routes that go outwards one body at a time"
                )
    return None
