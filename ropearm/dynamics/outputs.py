"""The declared outputs of the generated ``ropearm_outputs`` function: one table, :data:`OUTPUTS`.

Every output block is declared once here (name, shape, unit, frame, description and how the
FMU shows it), and everything else follows from the table:

* the output vector's layout (:func:`ropearm.dynamics.layout.output_layout`: the blocks in
  table order), and so the result files (``SimulationResult.output(name)``, the ``.npz``
  arrays), the CSV header (``y.<name>[i]``, :meth:`SimulationResult.column_names`), the
  result JSON of the API (``outputs`` by block name) and ``Model.outputs``;
* the FMU's output variables (:func:`ropearm.fmu.variables.variables`: names, units,
  descriptions, the output slots the core reads, and from those slots the
  ``ModelStructure`` dependencies, :mod:`ropearm.fmu.structure`).

Each expression graph computes every declared block (``SymbolicModel._outputs``,
``LoopedModel._outputs``) and refuses to build if a declared block has no expression or has
the wrong size. A new output is a new :class:`OutputDecl` at the end of :data:`OUTPUTS` and its
expression in the two graphs; with :class:`FmuOutput` views its FMU variables follow the
existing ones (whose value references stay as they are, :data:`FMU_ORDER`).

Units are spelled as in :mod:`ropearm.fmu.units` (``N.m``, ``kg.m2/s``; ``1``: dimensionless),
each with its SI base-unit definition there.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .topology import Topology

#: the sizes an output's shape can name, from the topology
DIMENSIONS: dict[str, Callable[[Topology], int]] = {
    "bodies": lambda top: top.n_links + 1,  # the platform and every link
    "divisions": lambda top: top.n_divisions,  # every division of every rope, rope by rope
    "ropes": lambda top: top.n_ropes,
    "groups": lambda top: top.n_groups,
    "capsules": lambda top: top.n_capsules,  # the arm's contact capsules: links, then the tip
    "pairs": lambda top: top.n_pairs,  # capsule-obstacle pairs, capsule-major
}


@dataclass(frozen=True)
class FmuOutput:
    """How the FMU shows (part of) an output block: scalar variables named ``name`` and
    described by ``description``, format templates of ``i`` (flat index in the block),
    ``row``, ``col`` (index in a 2-D block), ``axis`` (``"xyz"[col]``, or ``"xyz"[i]`` of a
    vector), ``rope`` and ``rope_name`` (``entries="rope_first"``).

    ``kind``: ``value`` (one variable per entry), ``quaternion`` (the block is a rotation
    matrix, row major: four variables w, x, y, z computed by the FMU core), ``sum`` (one
    variable, this block's single value plus ``plus``'s). ``entries``: ``all``, or
    ``rope_first`` (the first entry of every rope: the division at the motor). ``unit``:
    None for the block's."""

    name: str
    description: str
    kind: str = "value"
    entries: str = "all"
    plus: str | None = None
    unit: str | None = None


@dataclass(frozen=True)
class OutputDecl:
    """One output block: ``name``, ``shape`` (numbers and :data:`DIMENSIONS` names),
    ``unit`` (one for every entry, or one per entry of a 1-D block), ``frame`` (the frame
    its vectors are in, None for scalars without one), ``description`` and its FMU views
    (none: not an FMU variable); ``contact``: present only with obstacles (so that an arm
    alone has exactly the outputs it had before obstacles existed)."""

    name: str
    shape: tuple[int | str, ...]
    unit: str | tuple[str, ...]
    frame: str | None
    description: str
    fmu: tuple[FmuOutput, ...] = ()
    contact: bool = False

    def present(self, top: Topology) -> bool:
        """Whether ``top`` has this output."""
        return not self.contact or top.n_obstacles > 0

    def shape_of(self, top: Topology) -> tuple[int, ...]:
        """The block's shape for ``top``."""
        return tuple(d if isinstance(d, int) else DIMENSIONS[d](top) for d in self.shape)

    def size_of(self, top: Topology) -> int:
        return int(np.prod(self.shape_of(top)))

    def unit_of(self, entry: int = 0) -> str:
        """The unit of entry ``entry`` (flat index)."""
        return self.unit if isinstance(self.unit, str) else self.unit[entry]

    @property
    def units(self) -> tuple[str, ...]:
        """Every unit the block's entries have."""
        return (self.unit,) if isinstance(self.unit, str) else tuple(dict.fromkeys(self.unit))


#: every output block, in the order of the output vector
OUTPUTS: tuple[OutputDecl, ...] = (
    OutputDecl("body_position", ("bodies", 3), "m", "world",
               "origin of the platform frame and of every link frame"),
    OutputDecl("body_rotation", ("bodies", 9), "1", "body to world",
               "rotation of the platform and of every link (row major)"),
    OutputDecl("tip_position", (3,), "m", "world", "origin of the tip frame",
               (FmuOutput("tip.position[{i}]", "tip frame origin, world frame"),)),
    OutputDecl("tip_rotation", (9,), "1", "tip to world",
               "rotation of the tip frame (row major)",
               (FmuOutput("tip.quaternion[{i}]", "tip attitude (w, x, y, z), tip to world",
                          kind="quaternion"),)),
    OutputDecl("tension", ("divisions",), "N", None,
               "tension of every division of every rope, from the motor",
               (FmuOutput("rope[{rope}].tension",
                          "tension of {rope_name} at the motor (first division)",
                          entries="rope_first"),)),
    OutputDecl("rope_length", ("ropes",), "m", None, "path length l(q) of every rope"),
    OutputDecl("group_bending", ("groups", 2), "rad", None,
               "total bending (alpha, beta) of every group: the sum over its joints",
               (FmuOutput("group[{row}].bending_{axis}",
                          "total bending of group {row} about {axis} (sum of its joints)"),)),
    OutputDecl("constraint_violation", (2,), ("rad", "rad/s"), None,
               "largest |theta_(k+1) - theta_k| and |rate difference| inside a group (the "
               "residual of the rigid connecting constraint; zero when reduced)"),
    OutputDecl("kinetic_energy", (1,), "J", None, "kinetic energy",
               (FmuOutput("kinetic_energy", "kinetic energy"),)),
    OutputDecl("spring_energy", (1,), "J", None, "elastic energy of the connecting ropes",
               (FmuOutput("elastic_energy",
                          "elastic energy of connecting and driving ropes (T l for rigid ropes)",
                          kind="sum", plus="rope_energy"),)),
    OutputDecl("rope_energy", (1,), "J", None,
               "elastic energy of the driving ropes (the exact potential of the frictionless "
               "force law; T_1 l for prescribed tensions)"),
    OutputDecl("linear_momentum", (3,), "kg.m/s", "world", "linear momentum",
               (FmuOutput("linear_momentum[{i}]", "linear momentum (world frame)"),)),
    OutputDecl("angular_momentum", (3,), "kg.m2/s", "world",
               "angular momentum about the system's centre of mass",
               (FmuOutput("angular_momentum[{i}]",
                          "angular momentum (world frame, about the system's centre of mass)"),)),
    OutputDecl("com", (3,), "m", "world", "the system's centre of mass"),
    OutputDecl("clearance", ("pairs",), "m", None,
               "signed distance of every capsule-obstacle pair (capsule-major; negative: "
               "penetration)", contact=True),
    OutputDecl("body_clearance", ("capsules",), "m", None,
               "least signed distance of every arm capsule (links, then the tip) to any "
               "obstacle", contact=True),
    OutputDecl("min_clearance", (1,), "m", None,
               "least signed distance between the arm and any obstacle",
               (FmuOutput("min_clearance",
                          "least signed distance between the arm and any obstacle"),),
               contact=True),
    OutputDecl("closest_pair", (2,), "1", None,
               "the pair at the least distance: capsule index (links from 0, then the tip) "
               "and obstacle index",
               (FmuOutput("closest_pair[{i}]",
                          "the pair at the least distance (capsule, obstacle)"),),
               contact=True),
    OutputDecl("contact_normal_force", ("pairs",), "N", None,
               "normal contact force of every pair (>= 0)", contact=True),
    OutputDecl("contact_force", ("pairs", 3), "N", "world",
               "contact force on the arm of every pair (normal and friction)", contact=True),
    OutputDecl("contact_point", ("pairs", 3), "m", "world",
               "contact point of every pair (half way between the witness points)",
               contact=True),
    OutputDecl("max_contact_force", (1,), "N", None,
               "largest normal contact force of any pair",
               (FmuOutput("max_contact_force", "largest normal contact force of any pair"),),
               contact=True),
    OutputDecl("contact_energy", (1,), "J", None,
               "contact potential k delta^(n+1) / (n+1), summed over the pairs",
               (FmuOutput("contact_energy", "contact potential, summed over the pairs"),),
               contact=True),
    OutputDecl("world_contact_force", (3,), "N", "world",
               "total force of the world-fixed obstacles on the arm (the rate of the "
               "contact impulse)",
               (FmuOutput("world_contact_force[{i}]",
                          "total force of the world-fixed obstacles on the arm (world)"),),
               contact=True),
    OutputDecl("world_contact_moment", (3,), "N.m", "world",
               "total moment of the world-fixed obstacles on the arm about the world origin",
               contact=True),
)  # fmt: skip

#: the order of the FMU's output variables (after the state outputs): the value references
#: of these are part of the FMU's contract; the FMU views of any other output follow, in
#: table order
FMU_ORDER = (
    "tip_position",
    "tip_rotation",
    "group_bending",
    "tension",
    "kinetic_energy",
    "spring_energy",
    "linear_momentum",
    "angular_momentum",
)

OUTPUT_BY_NAME: dict[str, OutputDecl] = {d.name: d for d in OUTPUTS}


def output_blocks(top: Topology) -> tuple[tuple[str, tuple[int, ...]], ...]:
    """``(name, shape)`` of every output ``top`` has, in vector order."""
    return tuple((d.name, d.shape_of(top)) for d in OUTPUTS if d.present(top))


def fmu_outputs(top: Topology | None = None) -> list[tuple[OutputDecl, FmuOutput]]:
    """Every FMU view with its declaration, in the FMU's variable order (:data:`FMU_ORDER`,
    then the others in table order); with ``top``, only the outputs it has."""
    rest = [d.name for d in OUTPUTS if d.fmu and d.name not in FMU_ORDER]
    decls = [OUTPUT_BY_NAME[n] for n in (*FMU_ORDER, *rest)]
    decls = [d for d in decls if top is None or d.present(top)]
    return [(d, view) for d in decls for view in d.fmu]


def check_expressions(names, where: str, top: Topology) -> None:
    """ValueError unless ``names`` (the blocks an expression graph computes) are exactly the
    declared outputs ``top`` has."""
    declared = [d.name for d in OUTPUTS if d.present(top)]
    missing = [n for n in declared if n not in names]
    extra = [n for n in names if n not in declared]
    if missing or extra:
        raise ValueError(
            f"{where}: outputs declared in ropearm.dynamics.outputs without an expression "
            f"{missing}, expressions without a declaration {extra}"
        )


__all__ = [
    "DIMENSIONS",
    "FMU_ORDER",
    "OUTPUTS",
    "OUTPUT_BY_NAME",
    "FmuOutput",
    "OutputDecl",
    "check_expressions",
    "fmu_outputs",
    "output_blocks",
]
