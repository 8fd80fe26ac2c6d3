"""One interface for the two expression graphs (:mod:`ropearm.dynamics.interface`), one
articulated-body algorithm (:mod:`ropearm.dynamics.steps`) and one table of outputs
(:mod:`ropearm.dynamics.outputs`) behind the layout, the CSV header and the FMU."""

from __future__ import annotations

import dataclasses
import re

import casadi as ca
import numpy as np
import pytest

import ropearm
from ropearm.dynamics import outputs
from ropearm.dynamics.interface import (
    ANALYSIS,
    EXPORTED,
    SymbolicDynamics,
    function_signature,
)
from ropearm.dynamics.layout import output_layout, pack_parameters
from ropearm.dynamics.looped.model import LoopedModel
from ropearm.dynamics.outputs import OUTPUTS, FmuOutput, OutputDecl
from ropearm.dynamics.symbolic import SymbolicModel
from ropearm.dynamics.topology import Topology
from ropearm.enums import ELASTIC_FORMULATION, VARIANT_FORMULATIONS
from ropearm.fmu.units import BASE_UNITS
from ropearm.fmu.variables import K_Y, K_Y_QUAT, K_Y_SUM, variables
from ropearm.model import preset

#: every variant with each of its formulations (None: the elastic variant's only one)
VARIANTS = [
    (variant, None if f == ELASTIC_FORMULATION else f)
    for variant, formulations in VARIANT_FORMULATIONS.items()
    for f in formulations
]


def _graphs(variant, formulation):
    kw = dict(variant=variant, formulation=formulation, capstan=True)
    jacobian = formulation != "expansion"
    tops = [
        Topology.of(preset("small"), codegen=c, jacobian=jacobian, **kw)
        for c in ("unrolled", "looped")
    ]
    return SymbolicModel(tops[0]), LoopedModel(tops[1])


def _protocol_members() -> tuple[list[str], list[str]]:
    """(data members, methods) the protocol declares."""
    data = list(SymbolicDynamics.__annotations__)
    methods = [
        n for n, v in vars(SymbolicDynamics).items() if callable(v) and not n.startswith("_")
    ]
    return data, methods


def test_both_graphs_declare_and_satisfy_the_protocol():
    data, methods = _protocol_members()
    assert {"functions", "analysis_functions", "mass_matrix", "full_residual"} <= set(methods)
    assert {"with_derived", "inverse_dynamics_residual"} <= set(methods)
    assert {"x", "u", "p", "d", "xdot", "y", "kinematic_rates", "y_layout"} <= set(data)
    for cls in (SymbolicModel, LoopedModel):
        assert SymbolicDynamics in cls.__mro__  # declared (a data protocol: no issubclass)
        for name in methods:  # each implemented by the class, not the protocol's stub
            assert getattr(cls, name) is not getattr(SymbolicDynamics, name), (cls, name)
    for variant, formulation in VARIANTS:
        for g in _graphs(variant, formulation):
            assert isinstance(g, SymbolicDynamics)
            missing = [n for n in data if not hasattr(g, n)]
            assert not missing, (type(g).__name__, variant, formulation, missing)


@pytest.mark.parametrize(("variant", "formulation"), VARIANTS)
def test_the_same_functions_with_the_same_signatures(variant, formulation):
    """The exported and the analysis functions of the two graphs of one topology have the
    same names, input and output names and sizes (the derived parameters ``d`` excepted,
    whose packing is each graph's own), and the analysis functions agree in value."""
    unrolled, looped = _graphs(variant, formulation)
    expected = [n for n in EXPORTED if n != "ode_jvp" or formulation != "expansion"]
    fu, fl = unrolled.functions(), looped.functions()
    au, al = unrolled.analysis_functions(), looped.analysis_functions()
    assert list(fu) == list(fl) == expected
    assert list(au) == list(al) == list(ANALYSIS)

    def without_d(sig):
        name, ins, outs = sig
        return (
            name,
            tuple((n, s if n != "d" else None) for n, s in ins),
            tuple((n, s if n != "d" else None) for n, s in outs),
        )

    for name in fu:
        assert without_d(function_signature(fu[name])) == without_d(function_signature(fl[name]))
    top = unrolled.top
    for name in au:
        assert function_signature(au[name]) == function_signature(al[name])
    # the same values (the looped graph is the same model to round-off)
    desc = preset("small")
    p = pack_parameters(desc, top)
    rng = np.random.default_rng(3)
    x = np.zeros(top.nx)
    x[3] = 1.0
    x[7 : top.nq] = 0.1 * rng.standard_normal(top.nq - 7)
    x[top.nq :] = 0.1 * rng.standard_normal(top.nv)
    u = 0.01 * rng.standard_normal(unrolled.u_layout.size)
    for name in au:
        a, b = (np.array(f[name](x, u, p)).ravel() for f in (au, al))
        assert np.max(np.abs(a - b)) <= 1e-9 * max(1.0, np.max(np.abs(a))), name
    # mass matrix and residuals of the protocol
    acc = rng.standard_normal(6 + top.n_joints)
    acc_f = rng.standard_normal(top.nv)
    values = []
    for g in (unrolled, looped):
        a = type(g.x).sym("a", acc.size)
        b = type(g.x).sym("b", acc_f.size)
        f = ca.Function(
            "f", [g.x, g.u, g.p, a, b],
            [g.with_derived(e) for e in (g.mass_matrix(), g.full_residual(a),
                                         g.inverse_dynamics_residual(b))],
        )  # fmt: skip
        values.append([np.array(v) for v in f(x, u, p, acc, acc_f)])
    for a, b in zip(*values, strict=True):
        assert np.max(np.abs(a - b)) <= 1e-9 * max(1.0, np.max(np.abs(a)))


def test_the_unrolled_aba_and_the_looped_kernels_share_the_steps():
    """Both call the per-node steps of ropearm.dynamics.steps (one definition)."""
    import inspect

    from ropearm.dynamics import algorithms
    from ropearm.dynamics.looped import chain_kernels

    for module in (algorithms, chain_kernels):
        src = inspect.getsource(module)
        for step in ("aba_inward", "aba_outward", "body_bias", "rnea_outward", "rnea_inward"):
            assert f"steps.{step}(" in src, (module.__name__, step)
        assert "minus_outer" not in src  # the projection lives in the steps only


# ---------------------------------------------------------------------- the output table
def test_the_output_layout_is_the_declared_table():
    """An arm alone has the declared outputs without the contact ones; with an obstacle,
    every declared output, in table order."""
    alone = Topology.of(preset("small"))
    assert [n for n, _ in output_layout(alone).blocks] == [d.name for d in OUTPUTS if not d.contact]
    top = dataclasses.replace(alone, obstacles=(("sphere", "world"),))
    layout = output_layout(top)
    assert [n for n, _ in layout.blocks] == [d.name for d in OUTPUTS]
    for decl in OUTPUTS:
        assert layout.shape(decl.name) == decl.shape_of(top)
        assert all(u in BASE_UNITS for u in decl.units), decl.name
        if not isinstance(decl.unit, str):
            assert len(decl.unit) == decl.size_of(top)
        assert decl.description
    assert set(outputs.FMU_ORDER) <= {d.name for d in OUTPUTS if d.fmu}


def _matching(vars_, template: str) -> list:
    """The variables whose names fit ``template`` (its fields: any index or name)."""
    parts = re.split(r"\{\w+\}", template)
    pattern = re.compile(r"[^\[\].]+".join(re.escape(p) for p in parts))
    return [v for v in vars_ if pattern.fullmatch(v.name)]


@pytest.mark.parametrize("fixture", ["small_model", "small_obstacles_model"])
def test_every_declared_output_reaches_the_csv_header_and_the_fmu(fixture, request):
    small_model = request.getfixturevalue(fixture)
    result = ropearm.simulate(
        small_model, ropearm.example1_state(small_model), t_end=3e-3, dt=1e-3, decimation=1
    )
    header = result.column_names()
    top, yl = small_model.topology, small_model.y_layout
    vars_ = variables(small_model, 3, 1e-4, 0, False)
    shown = set()
    for decl in OUTPUTS:
        if not decl.present(top):
            assert not [c for c in result.column_names() if c.startswith(f"y.{decl.name}")]
            continue
        size = decl.size_of(top)
        cols = [c for c in header if c == f"y.{decl.name}" or c.startswith(f"y.{decl.name}[")]
        assert len(cols) == size, decl.name
        block = yl.slice(decl.name)
        for view in decl.fmu:
            got = _matching(vars_, view.name)
            count = {"quaternion": 4, "sum": 1}.get(view.kind, size)
            if view.entries == "rope_first":
                count = top.n_ropes
            assert len(got) == count, view.name
            for v in got:
                assert v.causality == "output" and v.vr not in shown, v.name
                shown.add(v.vr)
                assert block.start <= v.index < block.stop, v.name
                entry = v.index - block.start if v.kind == K_Y else 0
                assert v.unit == (view.unit or decl.unit_of(entry)), v.name
                assert v.kind == {"quaternion": K_Y_QUAT, "sum": K_Y_SUM}.get(view.kind, K_Y)
                if view.kind == "sum":
                    assert v.index2 == yl.slice(view.plus).start
    # every FMU output that reads y is a view of a declared output
    assert shown == {v.vr for v in vars_ if v.kind in (K_Y, K_Y_SUM, K_Y_QUAT)}


class _WithLayout:
    """``model`` with another output layout (a model of a table with one more output)."""

    def __init__(self, model, y_layout) -> None:
        self._model, self.y_layout = model, y_layout

    def __getattr__(self, name):
        return getattr(self._model, name)


def test_a_new_declaration_is_an_output_everywhere_at_once(small_model, monkeypatch):
    """One OutputDecl more: it is a block of the layout (so of the result files and the CSV
    header), FMU variables after the existing ones (their value references unchanged) with
    its unit, and the graphs refuse to build until both give it an expression."""
    before = variables(small_model, 3, 1e-4, 0, False)
    new = OutputDecl(
        "tip_speed", (2,), ("m/s", "rad/s"), "world", "speed of the tip (linear, angular)",
        (FmuOutput("tip.speed[{i}]", "tip speed, entry {i}"),),
    )  # fmt: skip
    monkeypatch.setattr(outputs, "OUTPUTS", (*OUTPUTS, new))
    monkeypatch.setattr(outputs, "OUTPUT_BY_NAME", {d.name: d for d in outputs.OUTPUTS})
    top = small_model.topology
    layout = output_layout(top)
    assert layout.names()[-2:] == ["tip_speed[0]", "tip_speed[1]"]
    after = variables(_WithLayout(small_model, layout), 3, 1e-4, 0, False)
    assert [(v.name, v.vr, v.unit, v.index) for v in after[: len(before)]] == [
        (v.name, v.vr, v.unit, v.index) for v in before
    ]
    added = after[len(before) :]
    assert [(v.name, v.unit, v.index, v.causality) for v in added] == [
        ("tip.speed[0]", "m/s", layout.slice("tip_speed").start, "output"),
        ("tip.speed[1]", "rad/s", layout.slice("tip_speed").start + 1, "output"),
    ]
    for cls in (SymbolicModel, LoopedModel):
        with pytest.raises(ValueError, match="tip_speed"):
            cls(Topology.of(preset("small"), codegen="looped" if cls is LoopedModel else None))
