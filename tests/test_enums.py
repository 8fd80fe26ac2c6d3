"""One definition of every enumeration (ropearm/enums.py): the Literals, tuples and enums
agree, the modules that used to restate them use them, and the FMU's integration-method
codes of the C header (fmu_src/common/ra_fmu_kinds.h) are the Python enum's."""

from __future__ import annotations

import enum
import re
from types import SimpleNamespace
from typing import get_args

import pytest

from ropearm import enums
from ropearm.enums import (
    CODEGEN_CHOICES,
    CODEGEN_MODES,
    ELASTICITY_LAWS,
    ENUMERATIONS,
    EXPLICIT_METHODS,
    FMU_METHOD_NAMES,
    FMU_METHODS,
    FORMULATIONS,
    IMPLICIT_METHODS,
    MODAL_VARIANTS,
    SIMULATION_METHODS,
    VARIANT_FORMULATIONS,
    VARIANTS,
    FmuMethodCode,
    IntegrationMethod,
)
from ropearm.fmu import build as fmu_build
from ropearm.fmu import sources
from ropearm.model.errors import ModelError

# ------------------------------------------------------------------ Literals, tuples, enums
LITERALS = {
    "Variant": (enums.Variant, VARIANTS, enums.ModelVariant),
    "Formulation": (enums.Formulation, FORMULATIONS, enums.ModelFormulation),
    "Codegen": (enums.Codegen, CODEGEN_CHOICES, enums.CodegenChoice),
    "RopeLaw": (enums.RopeLaw, ELASTICITY_LAWS, enums.ElasticityLaw),
    "SimulationMethod": (enums.SimulationMethod, SIMULATION_METHODS, IntegrationMethod),
}


@pytest.mark.parametrize("name", sorted(LITERALS))
def test_every_literal_equals_its_enum_and_tuple(name):
    literal, names, enum_cls = LITERALS[name]
    assert get_args(literal) == names == tuple(m.value for m in enum_cls)
    assert all(isinstance(n, str) for n in names) and len(set(names)) == len(names)
    assert ENUMERATIONS[enum_cls] == names
    assert all(enum_cls(n) == n for n in names)  # StrEnum members equal their names


def test_the_subsets_are_parts_of_their_enumerations():
    assert get_args(enums.ModalVariant) == MODAL_VARIANTS == ("elastic", "rigid-connecting")
    assert get_args(enums.CodegenMode) == CODEGEN_MODES == ("unrolled", "looped")
    assert ("auto", *CODEGEN_MODES) == CODEGEN_CHOICES
    assert get_args(enums.ExplicitMethod) == EXPLICIT_METHODS == ("euler", "rk2", "rk3", "rk4")
    assert get_args(enums.ImplicitMethod) == IMPLICIT_METHODS == ("implicit-midpoint",)
    assert (*EXPLICIT_METHODS, *IMPLICIT_METHODS) == SIMULATION_METHODS
    assert get_args(enums.FmuMethod) == FMU_METHODS == ("rk4", "implicit-midpoint")
    assert get_args(enums.FmuMethodName) == FMU_METHOD_NAMES == (*FMU_METHODS, "implicit")
    assert VARIANT_FORMULATIONS == {
        "elastic": ("aba",),
        "rigid-connecting": FORMULATIONS,
        "rigid": FORMULATIONS,
    }


def test_a_planted_mismatch_of_enum_and_literal_is_caught():
    class Wrong(enum.StrEnum):
        REDUCED = "reduced"
        EXPANSION = "expanded"

    enums.check_enumeration(enums.ModelFormulation, FORMULATIONS)  # the real one passes
    with pytest.raises(RuntimeError, match="Wrong"):
        enums.check_enumeration(Wrong, FORMULATIONS)
    with pytest.raises(RuntimeError, match="order"):
        enums.check_subset("order", ("rk5",), SIMULATION_METHODS)


def test_the_modules_use_the_one_definition():
    from ropearm import modal
    from ropearm.dynamics import topology
    from ropearm.model import description
    from ropearm.sim import simulate, tableaux

    assert simulate.METHODS == SIMULATION_METHODS
    assert simulate.IMPLICIT_METHODS == IMPLICIT_METHODS
    assert tuple(tableaux.TABLEAUX) == EXPLICIT_METHODS
    assert modal.VARIANTS == MODAL_VARIANTS
    assert description.ElasticityLaw is enums.ElasticityLaw
    assert description.ELASTICITY_LAWS == ELASTICITY_LAWS
    assert tuple(topology.VARIANTS) == VARIANTS
    assert tuple(topology.CODEGEN_MODES) == CODEGEN_MODES
    assert dict(topology.FORMULATIONS) == VARIANT_FORMULATIONS


# ------------------------------------------------------------- the FMU's method codes (C)
def test_the_header_method_codes_equal_the_python_enum():
    text = sources.kinds_header().read_text()
    entries = sources.parse_enum(text, sources.METHOD_ENUM)
    assert {n: c.value for n, c in entries.items()} == {
        f"RA_METHOD_{c.name}": c.value for c in FmuMethodCode
    }
    expected = {IntegrationMethod[c.name].value: c.value for c in FmuMethodCode}
    assert sources.method_codes() == expected == {"rk4": 0, "implicit-midpoint": 1}
    assert expected == fmu_build.METHOD_CODES
    assert tuple(expected) == FMU_METHODS  # the names in the order of their codes
    # ra_fmu.c uses the names, not bare codes
    core = (sources.fmu_source_dir() / "common" / "ra_fmu.c").read_text()
    assert "RA_METHOD_IMPLICIT_MIDPOINT" in core
    assert not re.search(r"method\s*[=!]=\s*\d", core)


def _swap_codes(text: str) -> str:
    """The header with the two method codes exchanged (still a valid enum)."""
    return text.replace("RA_METHOD_RK4 = 0", "RA_METHOD_RK4 = 1").replace(
        "RA_METHOD_IMPLICIT_MIDPOINT = 1", "RA_METHOD_IMPLICIT_MIDPOINT = 0"
    )


@pytest.mark.parametrize(
    "plant",
    [
        _swap_codes,
        lambda t: t.replace("/* implicit-midpoint */", "/* implicit */"),
        lambda t: t.replace("RA_METHOD_IMPLICIT_MIDPOINT", "RA_METHOD_MIDPOINT"),
        lambda t: re.sub(r"\n\s*RA_METHOD_IMPLICIT_MIDPOINT[^\n]*", "", t),
        lambda t: t.replace(
            "RA_METHOD_RK4 = 0,", "RA_METHOD_RK4 = 0,\n  RA_METHOD_RK2 = 2, /* rk2 */\n"
        ),
    ],
    ids=["swapped-codes", "wrong-name", "wrong-entry", "missing-entry", "extra-entry"],
)
def test_a_planted_header_mismatch_is_caught(plant):
    text = sources.kinds_header().read_text()
    assert sources.check_method_codes(text) == {"rk4": 0, "implicit-midpoint": 1}
    planted = plant(text)
    assert planted != text
    with pytest.raises(ValueError, match="RaMethod"):
        sources.check_method_codes(planted)


# --------------------------------------------------------------- build_fmu(method=...)
def test_fmu_method_names_and_alias_give_one_code():
    assert enums.fmu_method("implicit") == enums.fmu_method("implicit-midpoint")
    assert enums.fmu_method("implicit") == "implicit-midpoint"
    assert enums.fmu_method_code("implicit") == enums.fmu_method_code("implicit-midpoint") == 1
    assert enums.fmu_method_code("rk4") == 0
    assert fmu_build.METHODS == {"rk4": 0, "implicit-midpoint": 1, "implicit": 1}
    for bad in ("euler", "Implicit", None, 1):
        with pytest.raises(ValueError, match="must be one of"):
            enums.fmu_method(bad)


class _Reached(Exception):
    """Raised by the stand-in of ``variables``: build_fmu got as far as the method code."""


def _stub_model(formulation: str):
    """Just what build_fmu reads before the variables (no compile)."""
    model = SimpleNamespace(formulation=formulation, topology=SimpleNamespace(jacobian=False))
    model.with_jacobian = lambda: SimpleNamespace(
        formulation=formulation, topology=SimpleNamespace(jacobian=True)
    )
    return model


def _code_of(monkeypatch, tmp_path, method: str, formulation: str = "reduced"):
    def variables(model, fmi, h, code, has_jvp):
        raise _Reached(code, has_jvp)

    monkeypatch.setattr(fmu_build, "variables", variables)
    with pytest.raises(_Reached) as exc:
        fmu_build.build_fmu(
            _stub_model(formulation), tmp_path / "x.fmu", method=method, internal_step=1e-3
        )
    return exc.value.args


def test_build_fmu_accepts_implicit_and_implicit_midpoint_alike(monkeypatch, tmp_path):
    code_alias, jvp_alias = _code_of(monkeypatch, tmp_path, "implicit")
    code_name, jvp_name = _code_of(monkeypatch, tmp_path, "implicit-midpoint")
    assert code_alias == code_name == FmuMethodCode.IMPLICIT_MIDPOINT == 1
    assert jvp_alias and jvp_name  # both build the Jacobian in
    assert _code_of(monkeypatch, tmp_path, "rk4") == (FmuMethodCode.RK4, False)


@pytest.mark.parametrize("method", ["implicit", "implicit-midpoint"])
def test_build_fmu_refuses_the_implicit_method_on_the_expansion_formulation(tmp_path, method):
    with pytest.raises(ModelError, match="implicit needs the reduced formulation"):
        fmu_build.build_fmu(_stub_model("expansion"), tmp_path / "x.fmu", method=method)


def test_build_fmu_names_the_accepted_methods(tmp_path):
    with pytest.raises(ModelError, match="method") as exc:
        fmu_build.build_fmu(_stub_model("reduced"), tmp_path / "x.fmu", method="euler")
    assert "['implicit', 'implicit-midpoint', 'rk4']" in str(exc.value)
