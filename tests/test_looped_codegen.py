"""Looped code generation (issue 15): the looped and the unrolled generated code are the same
model.

Both evaluate the same formulas on the same spatial primitives; they differ only in the
order of a few sums (the rope pulls on a body, the mass matrix columns of the rigid
formulations), so they agree to round-off: 1e-12 relative to the largest entry of each
compared block (or 1, for blocks that are zero physically, such as the momentum). A 10 x 12
arm, out of reach of the unrolled code in CI time, builds looped and conserves energy and
momentum on Numerical Example 1's analogue.
"""

from __future__ import annotations

import numpy as np
import pytest
from fmpy import simulate_fmu

import ropearm
from ropearm.codegen.compile import FLAGS
from ropearm.dynamics.topology import LOOPED_ABOVE, Topology, automatic_codegen
from ropearm.enums import ELASTIC_FORMULATION, VARIANT_FORMULATIONS
from ropearm.fmu import build_fmu
from ropearm.model import preset
from ropearm.model.presets import rope_arm
from ropearm.sim.state import example1_state

REL = 1e-12
#: every variant with each of its formulations (None: the elastic variant's only one)
VARIANTS = [
    (variant, None if f == ELASTIC_FORMULATION else f)
    for variant, formulations in VARIANT_FORMULATIONS.items()
    for f in formulations
]


def small_description():
    """The small preset with capstan friction on every hole and one rope on Hooke's law:
    every kernel of the rope network is in the graph."""
    return preset("small").replace_values(
        {"driving_ropes[*].friction": 0.15, "driving_ropes[1].law": "hooke"}
    )


def pair(description, variant: str, formulation: str | None) -> tuple:
    """The looped and the unrolled model (with the Jacobian where the formulation has one)."""
    options = {
        "variant": variant,
        "formulation": formulation,
        "jacobian": formulation != "expansion",
    }
    return (
        ropearm.Model(description, codegen="looped", **options),
        ropearm.Model(description, codegen="unrolled", **options),
    )


def random_state(top: Topology, rng: np.random.Generator) -> np.ndarray:
    """Any platform pose, joint (or group) angles in [-0.3, 0.3] rad, rates ~ 1 rad/s."""
    quat = rng.normal(size=4)
    quat /= np.linalg.norm(quat)
    n = top.n_coordinates
    return np.concatenate(
        [rng.normal(size=3), quat, rng.uniform(-0.3, 0.3, n), rng.normal(size=6 + n)]
    )


def random_input(model: ropearm.Model, rng: np.random.Generator) -> np.ndarray:
    """Reel-ins of a few mm (or motor tensions of 100-300 N), rates and wrenches."""
    u = rng.normal(size=model.nu)
    n = model.topology.n_ropes
    u[:n] = rng.uniform(100.0, 300.0, n) if model.variant == "rigid" else 3e-3 * u[:n]
    return u


def assert_blocks_close(a: np.ndarray, b: np.ndarray, layout=None, what: str = "") -> None:
    """Every block of ``a`` within REL of ``b``, relative to the block's largest entry."""
    blocks = layout.offsets().items() if layout is not None else [("all", (0, (b.size,)))]
    for name, (k, shape) in blocks:
        size = int(np.prod(shape))
        x, y = a[k : k + size], b[k : k + size]
        scale = max(1.0, float(np.max(np.abs(y)))) if size else 1.0
        err = float(np.max(np.abs(x - y))) if size else 0.0
        assert err <= REL * scale, f"{what} {name}: {err:.3e} > {REL:g} x {scale:.3e}"


def assert_same_functions(
    looped: ropearm.Model, unrolled: ropearm.Model, rng: np.random.Generator, jvp: bool = False
) -> None:
    """At a random state and input: the right-hand side and the outputs (and with ``jvp``,
    where the formulation has one, a Jacobian product) of the two codes within REL."""
    x, u = random_state(looped.topology, rng), random_input(looped, rng)
    assert_blocks_close(
        looped.library.ode(x, u, looped.p, looped.d),
        unrolled.library.ode(x, u, unrolled.p, unrolled.d),
        what="xdot",
    )
    assert_blocks_close(
        looped.library.outputs(x, u, looped.p, looped.d),
        unrolled.library.outputs(x, u, unrolled.p, unrolled.d),
        looped.y_layout,
        "y",
    )
    if jvp and looped.topology.jacobian:
        dx = rng.normal(size=x.size)
        assert_blocks_close(
            looped.library.jvp(x, u, looped.p, looped.d, dx),
            unrolled.library.jvp(x, u, unrolled.p, unrolled.d, dx),
            what="J dx",
        )


@pytest.mark.parametrize(("variant", "formulation"), VARIANTS)
def test_looped_equals_unrolled_on_the_small_arm(variant, formulation):
    looped, unrolled = pair(small_description(), variant, formulation)
    assert looped.topology.codegen == "looped" and unrolled.topology.codegen == "unrolled"
    assert looped.built.key != unrolled.built.key
    rng = np.random.default_rng(15)
    for _ in range(3):
        assert_same_functions(looped, unrolled, rng, jvp=True)


def _trajectory(model: ropearm.Model, t_end: float, dt: float, x0=None):
    x0 = example1_state(model) if x0 is None else x0
    tensions = {"motor_tension": [150.0] * model.topology.n_ropes}
    return ropearm.simulate(
        model, x0, t_end=t_end, dt=dt, inputs=tensions if model.variant == "rigid" else None
    )


def assert_same_trajectory(looped: ropearm.Model, unrolled: ropearm.Model, t_end: float):
    """Numerical Example 1 (its initial state, RK4 at 3e-4 s) on both codes.

    The configuration agrees to REL. The rates and outputs agree to the trajectory's own
    round-off floor: the stiff arm amplifies a difference in the last bit of the joint rates
    (what the two codes' differently ordered sums make at every step) about 5000-fold in
    0.03 s, the same for both codes, so they are compared with 100 x the spread that one
    ulp-sized change of the initial rates produces in the unrolled run (one such change per
    step, all of one sign, would make 100 x over 100 steps)."""
    a, b = _trajectory(looped, t_end, 3e-4), _trajectory(unrolled, t_end, 3e-4)
    assert not a.diverged and not b.diverged
    nq = looped.topology.nq
    assert_blocks_close(a.states[-1][:nq], b.states[-1][:nq], what="q(t_end)")
    x0 = example1_state(unrolled)
    x0[nq:] *= 1.0 + np.finfo(float).eps
    c = _trajectory(unrolled, t_end, 3e-4, x0)
    for what, x, y, z in (("x", a.states, b.states, c.states), ("y", a.outputs, b.outputs,
                                                                  c.outputs)):  # fmt: skip
        floor = float(np.max(np.abs(z[-1] - y[-1])))
        err = float(np.max(np.abs(x[-1] - y[-1])))
        assert err <= max(100.0 * floor, REL * np.max(np.abs(y[-1]))), f"{what}: {err:.2e}"


@pytest.mark.parametrize(("variant", "formulation"), VARIANTS)
def test_looped_and_unrolled_trajectories_agree(variant, formulation):
    """0.03 s of Numerical Example 1 on the small arm."""
    assert_same_trajectory(*pair(small_description(), variant, formulation), 0.03)


@pytest.mark.slow
@pytest.mark.parametrize(("variant", "formulation"), [("elastic", None), ("rigid", "reduced")])
def test_looped_equals_unrolled_on_the_paper_arm(paper_model, variant, formulation):
    """The paper preset (unrolled by default): right-hand side, outputs and 0.1 s of
    Numerical Example 1 (elastic) or of the rigid arm (Example 2's variant)."""
    looped, unrolled = pair(preset("paper"), variant, formulation)
    assert_same_functions(looped, unrolled, np.random.default_rng(30))
    assert_same_trajectory(looped, unrolled, 0.1)


@pytest.mark.parametrize(("groups", "links"), [(1, 1), (1, 2), (2, 1)])
def test_looped_equals_unrolled_on_the_shortest_chains(groups, links):
    """Chains with no joint after the mount (1 x 1), one group (1 x 2: one connecting
    spring pair, no loop over groups) and one link per group (2 x 1): the loops of no step
    are left out, the mount joint's kernels carry the chain."""
    arm = rope_arm(n_groups=groups, links_per_group=links, name=f"arm{groups}x{links}")
    looped, unrolled = pair(arm, "elastic", None)
    assert_same_functions(looped, unrolled, np.random.default_rng(7))


def test_automatic_choice_and_override():
    small = Topology.of(preset("small"))
    big = Topology.of(rope_arm(n_groups=10, links_per_group=6, name="arm"))
    assert small.nv + small.n_divisions <= LOOPED_ABOVE < big.nv + big.n_divisions
    assert (small.codegen, big.codegen) == ("unrolled", "looped")
    assert automatic_codegen(small) == "unrolled"
    assert Topology.of(preset("small"), codegen="looped").codegen == "looped"
    assert small.digest() != small.with_codegen("looped").digest()
    with pytest.raises(ValueError, match="codegen: must be one of"):
        Topology.of(preset("small"), codegen="fast")


def test_each_mode_compiles_with_its_flag_set():
    """Looped code (kernels in loops) compiles with the vectorizing flag set, unrolled code
    (straight lines) at -O1 with CasADi's helpers inlined, and its derived parameters (run
    once per parameter set) at -O0; the RHS agreement above is measured on these builds."""
    for mode, kind in (("looped", "generated-looped"), ("unrolled", "generated")):
        meta = ropearm.Model(small_description(), codegen=mode).built.meta
        assert meta["generated_kind"] == kind
        assert meta["cflags"][kind] == list(FLAGS[kind])
        setup = "generated-setup" if mode == "unrolled" else kind
        assert meta["generated_kinds"] == {n: kind for n in meta["generated"]} | {"derived": setup}
    assert "-O0" in FLAGS["generated-setup"]
    assert "-fvect-cost-model=dynamic" in FLAGS["generated-looped"]


def test_looped_refuses_a_route_that_skips_a_body():
    desc = preset("small")
    rope = desc.to_dict()["driving_ropes"][0]
    bodies = [p["body"] for p in rope["points"]]
    skipping = desc.replace_values({"driving_ropes[0].points[1].body": bodies[1] + 1})
    top = Topology.of(skipping, codegen="unrolled")
    with pytest.raises(ValueError, match="codegen: rope 0: a division from body"):
        top.with_codegen("looped")
    assert automatic_codegen(top) == "unrolled"


def test_looped_fmu_matches_the_library(tmp_path):
    """The FMU of a looped model (the same generated objects) steps like ropearm.simulate."""
    model = ropearm.Model(small_description(), codegen="looped")
    fmu = build_fmu(model, tmp_path / "looped.fmu", fmi=3, internal_step=2.5e-4)
    names = [f"tip.position[{i}]" for i in range(3)]
    res = simulate_fmu(str(fmu), stop_time=0.05, step_size=1e-3, output=names)
    ref = ropearm.simulate(model, t_end=0.05, dt=2.5e-4, decimation=4)
    tip = np.column_stack([res[n] for n in names])
    assert np.max(np.abs(tip - ref.output("tip_position"))) <= REL * np.max(np.abs(tip))


@pytest.mark.slow
def test_a_10x12_arm_builds_looped_and_conserves():
    """Issue 15: 120 links, 3960 rope divisions. Numerical Example 1's analogue (its
    initial state) for 0.05 s, RK4 at 1e-4 s."""
    desc = rope_arm(n_groups=10, links_per_group=12, name="arm10x12")
    model = ropearm.Model(desc)
    assert model.topology.codegen == "looped"
    assert model.topology.n_divisions == 3960
    result = ropearm.simulate(model, example1_state(model), t_end=0.05, dt=1e-4)
    assert not result.diverged, result.message
    c = result.conservation()
    assert c["max_rel_err_energy"] <= 1e-8
    assert c["max_rel_err_linear_momentum"] <= 1e-10
    assert c["max_rel_err_angular_momentum"] <= 1e-10
    assert result.output("tension").min() > 0.0


def test_analyses_on_the_looped_graph_agree():
    """Vibration analysis (mass matrix by Newton-Euler columns, rope-length Jacobian) and
    the exact linearization differentiate the looped graph for a looped model; they agree
    with the unrolled graph's to round-off (eigenvalues of a stiff pencil: 1e-10)."""
    from ropearm.fmu.structure import dependencies
    from ropearm.fmu.variables import variables
    from ropearm.linearize import linearize
    from ropearm.modal import modal_analysis

    looped = ropearm.Model(preset("small"), codegen="looped", capstan=True)
    unrolled = ropearm.Model(preset("small"), codegen="unrolled", capstan=True)
    for exact in (False, True):
        fa = modal_analysis(looped, exact=exact).frequencies_hz
        fb = modal_analysis(unrolled, exact=exact).frequencies_hz
        assert np.max(np.abs(fa - fb)) <= 1e-10 * fb.max()
    la, lb = linearize(looped), linearize(unrolled)
    for name in ("A", "B", "C", "D"):
        a, b = getattr(la, name), getattr(lb, name)
        assert np.max(np.abs(a - b)) <= 1e-11 * max(1.0, np.max(np.abs(b))), name
    # the FMU's declared dependencies: never fewer than the exact (unrolled) ones
    da = dependencies(looped, variables(looped, 3, 1e-4, 0, False))
    db = dependencies(unrolled, variables(unrolled, 3, 1e-4, 0, False))
    for got, exact in ((da.outputs, db.outputs), (da.initial, db.initial)):
        assert all(set(exact[k]) <= set(got[k]) for k in exact)
