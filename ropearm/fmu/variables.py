"""The scalar variables of a ropearm FMU (names, value references, units, kinds).

Names are structured (``rope[3].tension``) with 0-based indices, as everywhere in ropearm.
Every variable maps to a slot of the C core (``fmu_src/common/ra_fmu.c``): a parameter
entry, an initial-state entry, an input channel, a state entry or an output entry.

The variables are declaration tables and a little generic code: the tunable parameters
(:data:`ROPE_PARAMETERS`, :data:`ROPE_FRICTION`, :data:`GROUP_PARAMETERS`), the inputs
(:data:`ROPE_INPUTS`, :data:`WRENCH_INPUTS`), the state outputs (:data:`STATE_OUTPUTS`) and
the outputs of ``ropearm_outputs``, whose FMU views are part of their declarations in
:data:`ropearm.dynamics.outputs.OUTPUTS`. The value reference of a variable is its position
in :func:`variables`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..compiled import Model
from ..dynamics.outputs import FmuOutput, OutputDecl, fmu_outputs
from .sources import variable_kinds
from .units import DIMENSIONLESS

# kind codes shared with ra_fmu.c: defined in fmu_src/common/ra_fmu_kinds.h, read from it
KINDS: dict[str, int] = {name: code.value for name, code in variable_kinds().items()}
K_TIME = KINDS["K_TIME"]
K_P = KINDS["K_P"]
K_P_RANGE = KINDS["K_P_RANGE"]
K_X0 = KINDS["K_X0"]
K_INPUT = KINDS["K_INPUT"]
K_STATE = KINDS["K_STATE"]
K_Y = KINDS["K_Y"]
K_Y_SUM = KINDS["K_Y_SUM"]
K_Y_QUAT = KINDS["K_Y_QUAT"]
K_STEP = KINDS["K_STEP"]
K_METHOD = KINDS["K_METHOD"]
BIG = 1e300


@dataclass
class Variable:
    name: str
    causality: str  # independent, parameter, input, output
    variability: str  # continuous, fixed, tunable
    description: str
    unit: str | None
    kind: int
    index: int = 0
    index2: int = 0
    start: float | None = None
    min: float = -BIG
    max: float = BIG
    integer: bool = False
    vr: int = 0

    @property
    def tunable(self) -> bool:
        return self.variability == "tunable"


# ---------------------------------------------------------------------- declarations
@dataclass(frozen=True)
class Scalar:
    """A variable per rope or per group (``name``, ``description``: format templates of
    ``r`` or ``g``, the index, and ``rope_name``); ``block``: the parameter or input block it
    sets (entry: the index); ``start``: the attribute of the rope (of the group's connecting
    rope) that is its start value, or a number; ``max``: a number or a function of the rope."""

    name: str
    block: str
    unit: str | None
    description: str
    start: str | float
    min: float
    max: float | Callable


#: tunable parameters of every driving rope (in this order, rope by rope)
ROPE_PARAMETERS = (
    Scalar("rope[{r}].youngs_modulus", "ropes.youngs_modulus", "Pa",
           "Young's modulus of driving rope {rope_name}", "youngs_modulus_pa", 1e3, 1e13),
    Scalar("rope[{r}].pretension", "ropes.pretension", "N",
           "pretension of {rope_name} at the straight arm", "pretension_n", 0.0,
           lambda rope: 0.5 * rope.axial_stiffness_n),
)  # fmt: skip
#: with capstan friction: one coefficient for every hole of a rope (a parameter range)
ROPE_FRICTION = Scalar(
    "rope[{r}].friction", "ropes.friction", DIMENSIONLESS,
    "capstan friction coefficient of every hole of {rope_name}", 0.0, 0.0, 2.0,
)  # fmt: skip
#: tunable parameters of every group's connecting ropes (in this order, group by group)
GROUP_PARAMETERS = (
    Scalar("group[{g}].youngs_modulus", "groups.youngs_modulus", "Pa",
           "Young's modulus of the connecting ropes of group {g}", "youngs_modulus_pa", 0.0,
           1e13),
    Scalar("group[{g}].damping", "groups.damping", "s",
           "damping coefficient cc of the connecting ropes of group {g}", "damping_s", 0.0,
           10.0),
)  # fmt: skip
#: tunable contact parameters of every obstacle (in this order, obstacle by obstacle; the
#: start value is the attribute of its contact law); its position is tunable too
OBSTACLE_PARAMETERS = (
    Scalar("obstacle[{o}].stiffness", "obstacles.stiffness", None,
           "contact stiffness k of obstacle {name}, in N/m^n (n its exponent, fixed; no FMI "
           "unit, its dimension depends on n)",
           "stiffness_n_per_m_n", 1e-6, 1e15),
    Scalar("obstacle[{o}].damping", "obstacles.damping", "s/m",
           "Hunt-Crossley damping c of obstacle {name}", "damping_s_per_m", 0.0, 1e4),
    Scalar("obstacle[{o}].friction", "obstacles.friction", DIMENSIONLESS,
           "Coulomb friction coefficient of obstacle {name}", "friction", 0.0, 10.0),
)  # fmt: skip
#: inputs of every driving rope, by variant (``rigid``: the motor tension; else the reel-in)
ROPE_INPUTS = {
    True: (
        Scalar("rope[{r}].motor_tension", "drive", "N", "motor tension of {rope_name}",
               "pretension_n", 0.0, 1e6),
    ),
    False: (
        Scalar("rope[{r}].l_drive", "drive", "m", "motor reel-in length of {rope_name}", 0.0,
               -10.0, 10.0),
        Scalar("rope[{r}].l_drive_rate", "drive_rate", "m/s",
               "reel-in rate of {rope_name} over the step (l_drive ramps with it from the "
               "communication point)", 0.0, -100.0, 100.0),
    ),
}  # fmt: skip
#: the input wrenches: (input block, unit, what); variables ``<body>.<quantity>[i]``
WRENCH_INPUTS = (
    ("platform_force", "N", "force on the platform"),
    ("platform_torque", "N.m", "torque on the platform"),
    ("tip_force", "N", "force on the tip"),
    ("tip_torque", "N.m", "torque on the tip"),
)
#: state entries the FMU outputs: (name, state block, description); unit: the block's
STATE_OUTPUTS = (
    ("platform.position", "position", "platform.position (world frame)"),
    ("platform.quaternion", "quaternion", "platform.quaternion (w, x, y, z; platform frame)"),
    ("platform.linear_velocity", "linear_velocity", "platform.linear_velocity (platform frame)"),
    ("platform.angular_velocity", "angular_velocity",
     "platform.angular_velocity (platform frame)"),
)  # fmt: skip


# ---------------------------------------------------------------------- variables
def variables(
    model: Model, fmi: int, internal_step_s: float, method: int, has_implicit: bool
) -> list[Variable]:
    """All variables of the FMU of ``model`` (value reference = position in the list)."""
    out: list[Variable] = []
    if fmi == 3:
        out.append(Variable("time", "independent", "continuous", "simulation time", "s", K_TIME))
    out.append(
        Variable(
            "internal_step",
            "parameter",
            "fixed",
            "internal integration step (communication steps should be whole multiples of it)",
            "s",
            K_STEP,
            start=internal_step_s,
            min=1e-8,
            max=1.0,
        )
    )
    out.append(
        Variable(
            "method",
            "parameter",
            "fixed",
            "integration method: 0 RK4, 1 implicit midpoint"
            if has_implicit
            else "integration method: 0 RK4 (the only one in this build; an FMU built with "
            "method='implicit' also has 1, implicit midpoint)",
            None,
            K_METHOD,
            start=float(method),
            min=0.0,
            max=1.0 if has_implicit else 0.0,
            integer=True,
        )
    )
    out += _initial_state(model)
    out += _parameters(model)
    out += _inputs(model)
    out += _state_outputs(model)
    yo = model.y_layout.offsets()
    for decl, view in fmu_outputs(model.topology):
        out += _output_variables(model, yo, decl, view)
    for vr, v in enumerate(out):
        v.vr = vr
    return out


def _initial_state(model: Model) -> list[Variable]:
    """``x0.<block>[i]``: every entry of the initial state (Numerical Example 1's start)."""
    x0 = _example1_state(model)
    out = []
    for block, (k, shape) in model.x_layout.offsets().items():
        unit = _state_unit(block)
        for i in range(int(np.prod(shape))):
            out.append(
                Variable(
                    f"x0.{block}[{i}]", "parameter", "fixed",
                    f"initial {block.replace('_', ' ')} (see docs/conventions.md)", unit, K_X0,
                    k + i, start=float(x0[k + i]), min=-1e6, max=1e6,
                )
            )  # fmt: skip
    return out


def _start(decl: Scalar, item):
    return getattr(item, decl.start) if isinstance(decl.start, str) else decl.start


def _scalar(decl: Scalar, causality: str, variability: str, kind: int, index: int, item,
            **names) -> Variable:  # fmt: skip
    """The variable of ``decl`` for one rope or group (``item``; ``names``: the template
    fields)."""
    return Variable(
        decl.name.format(**names), causality, variability, decl.description.format(**names),
        decl.unit, kind, index, start=_start(decl, item), min=decl.min,
        max=decl.max(item) if callable(decl.max) else decl.max,
    )  # fmt: skip


def _parameters(model: Model) -> list[Variable]:
    """The tunable model parameters: per rope, its friction (with capstan), per group."""
    po, desc, out = model.p_layout.offsets(), model.description, []
    for r, rope in enumerate(desc.driving_ropes):
        for decl in ROPE_PARAMETERS:
            index = po[decl.block][0] + r
            out.append(_scalar(decl, "parameter", "tunable", K_P, index, rope, r=r,
                               rope_name=rope.name))  # fmt: skip
    if model.topology.capstan:
        start = po[ROPE_FRICTION.block][0]
        for r, rope in enumerate(desc.driving_ropes):
            n = len(rope.points) - 2
            v = _scalar(ROPE_FRICTION, "parameter", "tunable", K_P_RANGE, start, rope, r=r,
                        rope_name=rope.name)  # fmt: skip
            v.index2 = n  # the start value: the first hole's coefficient
            v.start = rope.friction[0] if n else v.start
            out.append(v)
            start += n
    for g, group in enumerate(desc.groups):
        for decl in GROUP_PARAMETERS:
            index = po[decl.block][0] + g
            out.append(_scalar(decl, "parameter", "tunable", K_P, index, group.connecting_rope,
                               g=g))  # fmt: skip
    return out + _obstacle_parameters(model)


def _obstacle_parameters(model: Model) -> list[Variable]:
    """Per obstacle its local origin (m, in its frame) and contact law, tunable (the
    orientation and the sizes are fixed: they are not single numbers of the law)."""
    po, out = model.p_layout.offsets(), []
    for o, obstacle in enumerate(model.description.obstacles):
        k = po["obstacles.position"][0] + 3 * o
        for i in range(3):
            out.append(
                Variable(
                    f"obstacle[{o}].position[{i}]", "parameter", "tunable",
                    f"origin of obstacle {obstacle.name} ({obstacle.shape}), {obstacle.frame} "
                    "frame", "m", K_P, k + i, start=float(obstacle.position_m[i]), min=-1e6,
                    max=1e6,
                )
            )  # fmt: skip
        for decl in OBSTACLE_PARAMETERS:
            out.append(_scalar(decl, "parameter", "tunable", K_P, po[decl.block][0] + o,
                               obstacle.contact, o=o, name=obstacle.name))  # fmt: skip
    return out


def _inputs(model: Model) -> list[Variable]:
    """Per rope its drive (reel-in and rate, or motor tension), then the input wrenches."""
    uo, out = model.u_layout.offsets(), []
    for r, rope in enumerate(model.description.driving_ropes):
        for decl in ROPE_INPUTS[model.variant == "rigid"]:
            out.append(_scalar(decl, "input", "continuous", K_INPUT, uo[decl.block][0] + r,
                               rope, r=r, rope_name=rope.name))  # fmt: skip
    for name, unit, what in WRENCH_INPUTS:
        k = uo[name][0]
        body, quantity = name.split("_")
        for i in range(3):
            out.append(
                Variable(
                    f"{body}.{quantity}[{i}]", "input", "continuous",
                    f"{what}, world frame, at the {body} frame origin", unit, K_INPUT, k + i,
                    start=0.0, min=-1e9, max=1e9,
                )
            )  # fmt: skip
    return out


def _state_outputs(model: Model) -> list[Variable]:
    xo, out = model.x_layout.offsets(), []
    for name, block, what in STATE_OUTPUTS:
        k, shape = xo[block]
        for i in range(shape[0]):
            out.append(Variable(f"{name}[{i}]", "output", "continuous", what,
                                _state_unit(block), K_STATE, k + i))  # fmt: skip
    return out


def _entries(model: Model, decl: OutputDecl, view: FmuOutput) -> list[tuple[int, dict]]:
    """(flat index in the block, template fields) of every entry a view shows."""
    if view.entries == "rope_first":
        out, first = [], 0
        for r, rope in enumerate(model.description.driving_ropes):
            out.append((first, {"rope": r, "rope_name": rope.name}))
            first += len(rope.points) - 1
        return out
    if view.entries != "all":
        raise ValueError(f"output {decl.name}: unknown FMU entries {view.entries!r}")
    shape = model.y_layout.shape(decl.name)
    out = []
    for i in range(int(np.prod(shape))):
        idx = np.unravel_index(i, shape)
        row, col = (int(idx[0]), int(idx[-1])) if len(shape) == 2 else (0, int(idx[-1]))
        out.append((i, {"i": i, "row": row, "col": col, "axis": "xyz"[col % 3]}))
    return out


def _output_variables(model: Model, yo: dict, decl: OutputDecl, view: FmuOutput):
    """The variables of one FMU view of an output block."""
    k = yo[decl.name][0]
    if view.kind == "quaternion":  # the core converts the rotation (row major) at y[k]
        return [
            Variable(view.name.format(i=i), "output", "continuous", view.description,
                     view.unit or decl.unit_of(), K_Y_QUAT, k, i)
            for i in range(4)
        ]  # fmt: skip
    if view.kind == "sum":
        return [Variable(view.name, "output", "continuous", view.description,
                         view.unit or decl.unit_of(), K_Y_SUM, k, yo[view.plus][0])]  # fmt: skip
    if view.kind != "value":
        raise ValueError(f"output {decl.name}: unknown FMU view kind {view.kind!r}")
    return [
        Variable(view.name.format(**f), "output", "continuous", view.description.format(**f),
                 view.unit or decl.unit_of(i), K_Y, k + i)
        for i, f in _entries(model, decl, view)
    ]  # fmt: skip


def _state_unit(block: str) -> str:
    from ..dynamics.layout import STATE_BLOCK_UNITS

    return STATE_BLOCK_UNITS[block] or DIMENSIONLESS


def _example1_state(model: Model) -> np.ndarray:
    from ..sim.state import example1_state

    return example1_state(model)
