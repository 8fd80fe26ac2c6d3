"""One definition of every enumeration of ropearm: model variants, formulations, codegen
modes, rope elasticity laws and integration methods (of simulations and of the FMU).

Each comes three ways, all from one statement of its names:

* a :data:`typing.Literal` alias (``Variant``, ``Formulation``, ...), for annotations and
  pydantic specs: the definition;
* the tuple of its names in order (``VARIANTS``, ``FORMULATIONS``, ...), read from the
  Literal with :func:`typing.get_args`, for checks, messages and ``argparse`` choices;
* an :class:`enum.StrEnum` (``ModelVariant``, ...) made from that tuple
  (:func:`names_enum`), whose members equal their names.

A subset that only some functions accept (``ModalVariant``, ``ExplicitMethod``,
``FmuMethod`` ...) is a Literal of its own, checked at import to be part of its enumeration.

The FMU's integer codes of its methods (the FMU parameter ``method``) are C's ``RaMethod``
of ``fmu_src/common/ra_fmu_kinds.h``, the one definition the C uses; :class:`FmuMethodCode`
is their Python side, checked against the header by :mod:`ropearm.fmu.sources`.

This module imports nothing of ropearm: every layer may use it.
"""

from __future__ import annotations

import enum
from typing import Any, Literal, get_args


def names_enum(name: str, names: tuple[str, ...], doc: str) -> type[enum.StrEnum]:
    """The :class:`enum.StrEnum` of ``names`` (a Literal's, in order): member ``RIGID_CONNECTING``
    is ``"rigid-connecting"``."""
    members = {n.upper().replace("-", "_"): n for n in names}
    cls = enum.StrEnum(name, members, module=__name__)
    cls.__doc__ = doc
    return cls


# --------------------------------------------------------------------------- model variants
#: the model variants: elastic ropes; rigid connecting ropes (elastic driving ones); every
#: rope rigid (the motor tensions are the inputs)
Variant = Literal["elastic", "rigid-connecting", "rigid"]
VARIANTS: tuple[str, ...] = get_args(Variant)


ModelVariant = names_enum("ModelVariant", VARIANTS, "A model variant (:data:`Variant`).")


#: the variants of the modal and stability analyses (the elastic spectrum, and the exactly
#: constrained one of the rigid connecting ropes)
ModalVariant = Literal["elastic", "rigid-connecting"]
MODAL_VARIANTS: tuple[str, ...] = get_args(ModalVariant)

# ----------------------------------------------------------------------------- formulations
#: the formulations of the rigid variants: exact reduction to group coordinates (the
#: default, first) or the joint coordinates with multipliers
Formulation = Literal["reduced", "expansion"]
FORMULATIONS: tuple[str, ...] = get_args(Formulation)


ModelFormulation = names_enum(
    "ModelFormulation", FORMULATIONS, "A formulation of the rigid variants (:data:`Formulation`)."
)


#: the one formulation of the elastic variant (the articulated-body algorithm)
ELASTIC_FORMULATION = "aba"
#: the formulations every variant allows; the first is its default
VARIANT_FORMULATIONS: dict[str, tuple[str, ...]] = {
    ModelVariant.ELASTIC.value: (ELASTIC_FORMULATION,),
    ModelVariant.RIGID_CONNECTING.value: FORMULATIONS,
    ModelVariant.RIGID.value: FORMULATIONS,
}

# ---------------------------------------------------------------------------- codegen modes
#: the kinds of generated code: straight-line, or kernels in loops
CodegenMode = Literal["unrolled", "looped"]
CODEGEN_MODES: tuple[str, ...] = get_args(CodegenMode)
#: the choice of a front end: a mode, or ``auto`` (by size)
Codegen = Literal["auto", CodegenMode]
CODEGEN_CHOICES: tuple[str, ...] = get_args(Codegen)


CodegenChoice = names_enum(
    "CodegenChoice", CODEGEN_CHOICES, "A choice of generated code (:data:`Codegen`)."
)


# ------------------------------------------------------------------------------- rope laws
#: the elasticity laws of a driving rope (MODEL.md section 3)
RopeLaw = Literal["paper", "hooke"]
ELASTICITY_LAWS: tuple[str, ...] = get_args(RopeLaw)


ElasticityLaw = names_enum(
    "ElasticityLaw",
    ELASTICITY_LAWS,
    "Elasticity law of a driving rope (MODEL.md section 3): ``paper`` (paper Eq. 15-18: "
    "sum_j T_j l_j / (E A) = l + l_drive - l0) or ``hooke`` (Hooke's law on the unstretched "
    "length: T = E A (l + l_drive - l0) / l0). It is part of the topology: the generated "
    "code contains the chosen law only.",
)


# ------------------------------------------------------------------------------- obstacles
#: the primitives of an obstacle (MODEL.md section 7; the pair functions of
#: :mod:`ropearm.dynamics.distance`)
ObstacleShape = Literal["halfspace", "sphere", "capsule", "box"]
OBSTACLE_SHAPES: tuple[str, ...] = get_args(ObstacleShape)
#: the frame an obstacle is fixed in: the world (the target satellite, momentum exchanged
#: with the world) or the platform (the servicer's own body, internal)
ObstacleFrame = Literal["world", "platform"]
OBSTACLE_FRAMES: tuple[str, ...] = get_args(ObstacleFrame)


# ---------------------------------------------------------------------- integration methods
#: the explicit Runge-Kutta methods (the tableaux of :mod:`ropearm.sim.tableaux`)
ExplicitMethod = Literal["euler", "rk2", "rk3", "rk4"]
EXPLICIT_METHODS: tuple[str, ...] = get_args(ExplicitMethod)
#: the implicit methods (Newton on the generated Jacobian)
ImplicitMethod = Literal["implicit-midpoint"]
IMPLICIT_METHODS: tuple[str, ...] = get_args(ImplicitMethod)
#: every method of :func:`ropearm.simulate`
SimulationMethod = Literal[ExplicitMethod, ImplicitMethod]
SIMULATION_METHODS: tuple[str, ...] = get_args(SimulationMethod)


IntegrationMethod = names_enum(
    "IntegrationMethod", SIMULATION_METHODS, "An integration method (:data:`SimulationMethod`)."
)


#: the FMU's integration methods by their names, in the order of their codes
FmuMethod = Literal["rk4", "implicit-midpoint"]
FMU_METHODS: tuple[str, ...] = get_args(FmuMethod)
#: other names the FMU front ends accept: alias -> canonical name
FMU_METHOD_ALIASES: dict[str, str] = {"implicit": IntegrationMethod.IMPLICIT_MIDPOINT.value}
#: what ``build_fmu(method=...)`` and the ``fmu`` command accept: a name or an alias
FmuMethodName = Literal[FmuMethod, "implicit"]
FMU_METHOD_NAMES: tuple[str, ...] = get_args(FmuMethodName)


class FmuMethodCode(enum.IntEnum):
    """The FMU's integer ``method`` parameter: C's ``RaMethod`` (``RA_METHOD_<NAME>``,
    ``fmu_src/common/ra_fmu_kinds.h``); member names are those of :class:`IntegrationMethod`."""

    RK4 = 0
    IMPLICIT_MIDPOINT = 1


def fmu_method(name: Any) -> str:
    """The canonical name of an FMU method name or alias (``"implicit"`` ->
    ``"implicit-midpoint"``); ValueError naming the accepted names otherwise."""
    if not isinstance(name, str) or name not in FMU_METHOD_NAMES:
        raise ValueError(f"must be one of {sorted(FMU_METHOD_NAMES)}, got {name!r}")
    return FMU_METHOD_ALIASES.get(name, name)


def fmu_method_code(name: Any) -> int:
    """The FMU's integer code of an FMU method name or alias (:class:`FmuMethodCode`)."""
    return int(FmuMethodCode[IntegrationMethod(fmu_method(name)).name])


# --------------------------------------------------------------------- job settings
#: the FMI versions of the FMUs
FmiVersion = Literal[2, 3]
FMI_VERSIONS: tuple[int, ...] = get_args(FmiVersion)
#: how the reel-in rate inputs enter a linearization (docs/linearization.md)
RateInputs = Literal["tied", "integrated", "separate"]
RATE_INPUTS: tuple[str, ...] = get_args(RateInputs)
#: how a sweep combines its parameters' values (docs/sweeps.md)
SweepMode = Literal["grid", "zip", "random"]
SWEEP_MODES: tuple[str, ...] = get_args(SweepMode)
#: the plots of a sweep's table
SweepPlot = Literal["generic", "fmax-vs-stiffness", "step-bound-vs-modulus"]
SWEEP_PLOTS: tuple[str, ...] = get_args(SweepPlot)


# -------------------------------------------------------------------------------- checks
def check_enumeration(enum_cls: type[enum.Enum], names: tuple[Any, ...]) -> None:
    """Raise unless the values of ``enum_cls`` are ``names``, in order."""
    values = tuple(member.value for member in enum_cls)
    if values != names:
        raise RuntimeError(f"{enum_cls.__name__}: values {values} differ from the Literal {names}")


def check_subset(what: str, names: tuple[Any, ...], of: tuple[Any, ...]) -> None:
    """Raise unless every one of ``names`` is one of ``of``."""
    extra = [n for n in names if n not in of]
    if extra:
        raise RuntimeError(f"{what}: {extra} are not of {of}")


#: every enumeration: its enum and the names of its Literal
ENUMERATIONS: dict[type[enum.Enum], tuple[Any, ...]] = {
    ModelVariant: VARIANTS,
    ModelFormulation: FORMULATIONS,
    CodegenChoice: CODEGEN_CHOICES,
    ElasticityLaw: ELASTICITY_LAWS,
    IntegrationMethod: SIMULATION_METHODS,
}
for _cls, _names in ENUMERATIONS.items():
    check_enumeration(_cls, _names)
check_subset("ModalVariant", MODAL_VARIANTS, VARIANTS)
check_subset("CodegenMode", CODEGEN_MODES, CODEGEN_CHOICES)
check_subset("FmuMethod", FMU_METHODS, SIMULATION_METHODS)
check_subset("FMU_METHOD_ALIASES", tuple(FMU_METHOD_ALIASES.values()), FMU_METHODS)
if tuple(IntegrationMethod[c.name].value for c in FmuMethodCode) != FMU_METHODS:
    raise RuntimeError(f"FmuMethodCode {list(FmuMethodCode)} differs from FmuMethod {FMU_METHODS}")
if (*FMU_METHODS, *FMU_METHOD_ALIASES) != FMU_METHOD_NAMES:
    raise RuntimeError(f"FmuMethodName {FMU_METHOD_NAMES} is not FmuMethod and the aliases")
del _cls, _names

__all__ = [
    "CODEGEN_CHOICES",
    "CODEGEN_MODES",
    "ELASTICITY_LAWS",
    "ELASTIC_FORMULATION",
    "ENUMERATIONS",
    "EXPLICIT_METHODS",
    "FMI_VERSIONS",
    "FMU_METHODS",
    "FMU_METHOD_ALIASES",
    "FMU_METHOD_NAMES",
    "FORMULATIONS",
    "IMPLICIT_METHODS",
    "MODAL_VARIANTS",
    "RATE_INPUTS",
    "SIMULATION_METHODS",
    "SWEEP_MODES",
    "SWEEP_PLOTS",
    "VARIANTS",
    "VARIANT_FORMULATIONS",
    "Codegen",
    "CodegenChoice",
    "CodegenMode",
    "ElasticityLaw",
    "ExplicitMethod",
    "FmiVersion",
    "FmuMethod",
    "FmuMethodCode",
    "FmuMethodName",
    "Formulation",
    "ImplicitMethod",
    "IntegrationMethod",
    "ModalVariant",
    "ModelFormulation",
    "ModelVariant",
    "RateInputs",
    "RopeLaw",
    "SimulationMethod",
    "SweepMode",
    "SweepPlot",
    "Variant",
    "check_enumeration",
    "check_subset",
    "fmu_method",
    "fmu_method_code",
]
