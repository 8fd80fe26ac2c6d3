"""Rigid-rope variants: reduction and expansion against Pinocchio, against each other, and
their conservation properties; Numerical Example 2 and why its straight arm is unstable."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from test_rigid_body_vs_pinocchio import pinocchio_model, rel_err, to_pinocchio

import ropearm
from ropearm.dynamics.topology import constraint_matrix, group_matrix
from ropearm.model import preset
from ropearm.sim.state import EXAMPLE1_STATE, example2_inputs, full_joint_values


def _consistent_state(model, rng):
    """A random state that satisfies the rigid connecting constraint (full coordinates)."""
    top = model.topology
    quat = rng.normal(size=4)
    quat /= np.linalg.norm(quat)
    ga, gr = rng.uniform(-0.05, 0.05, 2 * top.n_groups), rng.normal(size=2 * top.n_groups)
    t = group_matrix(top)[6:, 6:]
    return (
        np.concatenate([rng.normal(size=3), quat, t @ ga, rng.normal(size=6) * 0.3, t @ gr * 0.3]),
        ga,
        gr,
    )


def _pinocchio_bias(pm, pd, elastic, x, u):
    """b = Q - C from Pinocchio, with the rope forces of ropearm as external wrenches."""
    funcs = elastic.symbolic().analysis_functions()
    q, v = to_pinocchio(x, elastic.topology.nq)
    wrenches = np.array(funcs["rope_wrenches"](x, u, elastic.p)).reshape(-1, 6)
    fext = [pin.Force.Zero() for _ in range(pm.njoints)]
    for body in range(elastic.topology.n_links + 1):
        fext[body + 1] = pin.Force(wrenches[body, :3], wrenches[body, 3:])
    mass = pin.crba(pm, pd, q)
    mass = np.triu(mass) + np.triu(mass, 1).T
    return mass, -pin.rnea(pm, pd, q, v, np.zeros(pm.nv), fext)


@pytest.mark.parametrize("variant", ["rigid-connecting", "rigid"])
def test_reduced_and_expanded_dynamics_match_pinocchio(variant):
    desc = preset("small")
    reduced = ropearm.Model(desc, variant=variant, formulation="reduced")
    expanded = ropearm.Model(desc, variant=variant, formulation="expansion")
    top = expanded.topology
    pm = pinocchio_model(desc)
    pd = pm.createData()
    t = group_matrix(top)
    g = constraint_matrix(top)
    rng = np.random.default_rng(2)
    u = np.zeros(reduced.nu)
    if variant == "rigid":
        u[: top.n_ropes] = rng.uniform(100.0, 300.0, top.n_ropes)  # motor tensions (N)
    for _ in range(10):
        x, ga, gr = _consistent_state(expanded, rng)
        # the same rope forces as the elastic model would apply with these tensions
        ropes_model = expanded
        funcs = ropes_model.symbolic().analysis_functions()
        q, v = to_pinocchio(x, top.nq)
        wr = np.array(funcs["rope_wrenches"](x, u, ropes_model.p)).reshape(-1, 6)
        fext = [pin.Force.Zero() for _ in range(pm.njoints)]
        for body in range(top.n_links + 1):
            fext[body + 1] = pin.Force(wr[body, :3], wr[body, 3:])
        mass = pin.crba(pm, pd, q)
        mass = np.triu(mass) + np.triu(mass, 1).T
        bias = -pin.rnea(pm, pd, q, v, np.zeros(pm.nv), fext)
        a_red = np.linalg.solve(t.T @ mass @ t, t.T @ bias)
        xr = np.concatenate([x[:7], ga, x[top.nq : top.nq + 6], gr * 0.3])
        got_red = reduced.ode(xr, u)[reduced.topology.nq :]
        assert rel_err(got_red, a_red) <= 1e-9
        # expansion: the KKT system with ropearm's Baumgarte right-hand side
        alpha, beta = 2 * expanded.baumgarte_rate, expanded.baumgarte_rate**2
        gamma = -alpha * g @ x[top.nq :] - beta * g[:, 6:] @ x[7 : top.nq]
        kkt = np.block([[mass, g.T], [g, np.zeros((g.shape[0], g.shape[0]))]])
        a_exp = np.linalg.solve(kkt, np.concatenate([bias, gamma]))[: top.nv]
        got_exp = expanded.ode(x, u)[top.nq :]
        assert rel_err(got_exp, a_exp) <= 1e-9
        # on a consistent state both formulations give the same motion
        assert rel_err(got_exp, t @ got_red) <= 1e-9


def test_rigid_energy_plus_motor_work_is_conserved():
    """Constant motor tensions, no friction: E_kin + sum T l(q) is constant (the motors' work
    is -T dl). 0.2 s of the small arm at dt = 1e-3 s (before the buckling grows large)."""
    model = ropearm.Model(preset("small"), variant="rigid")
    x0 = ropearm.initial_state(model, EXAMPLE1_STATE)
    res = ropearm.simulate(model, x0, t_end=0.2, dt=1e-3, inputs=example2_inputs(model))
    assert not res.diverged
    e = res.output("kinetic_energy") + res.output("rope_energy")
    exchanged = np.ptp(res.output("kinetic_energy"))
    assert exchanged > 1e-5 * abs(e[0])  # energy really moves between motion and ropes
    assert np.max(np.abs(e - e[0])) <= 1e-6 * abs(e[0])
    assert np.max(np.abs(e - e[0])) <= 1e-6 * exchanged


@pytest.mark.slow
def test_example2_stable_analogue_long_run():
    """The rigid-connecting paper arm (elastic driving ropes keep it stable) for 100 s:
    momentum drift <= 1e-9, and it is conservative: the energy drift (measured 7.6e-7 of
    E(0) at this step, 3.1e-8 at half of it: RK4's order) stays below 1e-6 of E(0) while
    3e-3 of E(0) moves between motion and ropes. (The joints of a group are equal by
    construction of the reduction, so the constraint violation is no check here; the
    expansion formulation's is, in test_expansion_and_reduction_agree_on_the_tip.)"""
    model = ropearm.Model(preset("paper"), variant="rigid-connecting")
    x0 = ropearm.initial_state(model, EXAMPLE1_STATE)
    res = ropearm.simulate(model, x0, t_end=100.0, dt=2.5e-3, decimation=40)
    assert not res.diverged, res.message
    c = res.conservation()
    assert c["max_rel_err_linear_momentum"] <= 1e-9
    assert c["max_rel_err_angular_momentum"] <= 1e-9
    assert c["max_rel_err_energy"] <= 1e-6
    e0 = res.total_energy[0]
    assert np.ptp(res.output("rope_energy")) > 1e-3 * e0  # energy moves through the ropes
    assert np.max(np.abs(res.output("group_bending"))) > 1e-3  # the arm does move


def test_expansion_and_reduction_agree_on_the_tip():
    """Both formulations of rigid-connecting, RK4 at dt = 5e-4 s (converged: halving the
    step changes the tip by < 1e-9 m), 0.5 s: tips within 1e-6 m, violation <= 1e-8."""
    desc = preset("small")
    red = ropearm.Model(desc, variant="rigid-connecting", formulation="reduced")
    exp = ropearm.Model(desc, variant="rigid-connecting", formulation="expansion")
    x_red = ropearm.initial_state(red, EXAMPLE1_STATE)
    r1 = ropearm.simulate(red, x_red, t_end=0.5, dt=5e-4)
    r2 = ropearm.simulate(exp, ropearm.initial_state(exp, EXAMPLE1_STATE), t_end=0.5, dt=5e-4)
    r3 = ropearm.simulate(red, x_red, t_end=0.5, dt=2.5e-4)
    tip1, tip2 = r1.output("tip_position"), r2.output("tip_position")
    assert np.max(np.abs(tip1[-1] - r3.output("tip_position")[-1])) < 1e-9
    assert np.max(np.abs(tip1 - tip2)) <= 1e-6
    assert np.max(r2.output("constraint_violation")) <= 1e-8
    angles = full_joint_values(red.topology, r1.state("group_angles"))
    assert np.allclose(angles, r2.state("joint_angles"), atol=1e-8)


def test_example2_buckles_for_a_physical_reason(paper_model):
    """Rigid ropes at constant tension T pull the straight arm into bending: the rope path
    between two holes at +-h from a joint shortens as l = 2h + y theta - h theta^2 / 4, so
    the three ropes of a group (sum y = 0) give d^2(sum l)/d theta^2 = -3 h / 2 per joint:
    a negative stiffness -3 T h / 2 that the rigid connecting ropes do not resist."""
    desc = paper_model.description
    h = 0.005
    last = [r for r, rope in enumerate(desc.driving_ropes) if rope.name.startswith("rope[4,")]
    x0 = ropearm.initial_state(paper_model)
    joint = 2 * (desc.n_links - 3)  # alpha of a joint that only the last group's ropes cross
    delta = 1e-4
    lengths = []
    for s in (-1, 0, 1):
        x = x0.copy()
        x[7 + joint] = s * delta
        lengths.append(paper_model.outputs(x)["rope_length"][last].sum())
    second = (lengths[0] - 2 * lengths[1] + lengths[2]) / delta**2
    assert second == pytest.approx(-1.5 * h, rel=1e-4)
    # ... and Numerical Example 2 as specified therefore collapses instead of running 100 s
    rigid = paper_model.with_variant("rigid")
    inputs = example2_inputs(rigid)
    res = ropearm.simulate(
        rigid, ropearm.initial_state(rigid, EXAMPLE1_STATE), t_end=100.0, dt=0.1, inputs=inputs
    )
    assert res.diverged


def test_example2_growth_rate_is_the_linearization(paper_model):
    """Numerical Example 2 as the paper states it, resolved in time: a small bending along
    the fastest unstable mode grows at the unstable eigenvalue of the linearization at the
    straight arm at rest (MODEL.md: ten unstable modes in group coordinates, the fastest at
    about 24.5 1/s; measured 24.528 1/s).

    Linearization: central differences (step 1e-6; measured to change by 1e-9 relative
    from 1e-5 to 1e-7) of the compiled right-hand side in the group angles and all
    velocities (the free platform's pose does not enter the dynamics). The run starts on
    the unstable manifold (angles eps v, rates lambda eps v) with eps = 1e-10 rad and
    grows to 2e-5 rad in 0.5 s. The growth rate fitted to log(group bending . v) differs
    from lambda by RK4's (lambda dt)^4 / 120 = 3e-9 at dt = 1e-3 s, by the nonlinearity
    (amplitude^2, 1e-9) and by the other modes (started at about 1e-8 of the amplitude by
    the finite-difference eigenvector, all slower): measured 2e-8 relative; 1e-7 is the
    bound."""
    rigid = paper_model.with_variant("rigid")
    top = rigid.topology
    nq, ng = top.nq, 2 * top.n_groups
    x0 = ropearm.initial_state(rigid)
    u = np.zeros(rigid.nu)
    u[: top.n_ropes] = example2_inputs(rigid)["motor_tension"]
    tangent = np.r_[7:nq, nq : rigid.nx]
    a = np.zeros((tangent.size, tangent.size))
    for c, i in enumerate(tangent):
        e = np.zeros(rigid.nx)
        e[i] = 1e-6
        a[:, c] = (rigid.ode(x0 + e, u) - rigid.ode(x0 - e, u))[tangent] / 2e-6
    lam = np.linalg.eigvals(a)
    assert np.sum(lam.real > 1e-3) == ng  # ten unstable modes (one per group coordinate)
    k = a[ng + 6 :, :ng]  # group accelerations by group angles (no velocity terms at rest)
    w, vecs = np.linalg.eig(k)
    fastest = np.argmax(w.real)
    rate = float(np.sqrt(w[fastest].real))
    assert rate == pytest.approx(np.max(lam.real), rel=1e-12)
    assert rate == pytest.approx(24.5, abs=0.05)
    v = vecs[:, fastest].real
    v /= np.linalg.norm(v)
    eps = 1e-10
    x = x0.copy()
    x[7:nq] = eps * v
    x[nq + 6 :] = rate * eps * v
    res = ropearm.simulate(
        rigid, x, t_end=0.5, dt=1e-3, decimation=10, inputs=example2_inputs(rigid)
    )
    assert not res.diverged, res.message
    bending = res.output("group_bending").reshape(res.times.size, ng) @ v
    assert np.all(bending > 0.0)
    fitted = np.polyfit(res.times, np.log(bending), 1)[0]
    assert fitted == pytest.approx(rate, rel=1e-7)


@pytest.mark.parametrize("name", ["small", "paper"])
def test_group_mass_matrix_is_the_reduced_crba(name):
    """The reduced formulation's mass matrix, built in group coordinates directly (one
    force walk per group coordinate), is T^T M T of the full CRBA to round-off at a generic
    state, with fewer operations."""
    import casadi as ca

    from ropearm.dynamics.algorithms import crba, crba_mapped

    model = ropearm.Model(preset(name), variant="rigid")
    sm = model.symbolic()
    t = group_matrix(model.topology)
    full = ca.vertcat(*[ca.horzcat(*row) for row in crba(sm.chain, sm.chain_state)])
    mapped = ca.vertcat(*[ca.horzcat(*row) for row in crba_mapped(sm.chain, sm.chain_state, t)])
    args = [sm.x, sm.p, sm.d]
    reference = ca.Function("ref", args, [ca.mtimes([t.T, full, t])])
    direct = ca.Function("direct", args, [mapped])
    assert direct.n_instructions() < reference.n_instructions()
    rng = np.random.default_rng(7)
    for _ in range(3):
        x = ropearm.initial_state(model)
        n = model.topology.n_coordinates
        x[7 : 7 + n] = rng.normal(0.0, 0.2, n)
        quat = rng.normal(size=4)
        x[3:7] = quat / np.linalg.norm(quat)
        a = np.array(reference(x, model.p, model.d))
        b = np.array(direct(x, model.p, model.d))
        assert np.abs(a - b).max() <= 1e-14 * np.abs(a).max()
