"""Obstacles and contact (MODEL.md section 7; docs/contact.md).

The physical facts: the contact force is minus the gradient of the contact potential (finite
differences, every variant and both graphs); the contact never pulls and never makes energy;
a platform-fixed obstacle keeps the momentum, a world-fixed one changes it by exactly the
force and moment it exerts (instantaneous identities, to round-off); the tip pressed by a
constant force settles at ``delta = (F/k)^(1/n)``; a frictionless, undamped impact keeps the
energy to the integrator's order and a damped one has the restitution of an independent
one-degree-of-freedom integration of the Hunt-Crossley law. Plus: the unrolled and looped
graphs agree, an obstacle out of reach changes nothing (bit for bit), and bad input is
refused naming the field.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import ropearm
from ropearm.dynamics.graphs import expression_graph
from ropearm.dynamics.layout import pack_parameters
from ropearm.dynamics.topology import Topology
from ropearm.model import ModelDescription, ModelError, preset
from ropearm.sim.simulate import simulate

TIP_Z = 0.96  # the small preset's straight tip (m): mount at 0.6 m, 6 links of 0.06 m
RADIUS = 0.02  # its contact capsules' radius (the joint radius, m)


def scene(**contact) -> list[dict]:
    """Four obstacles around the small preset's straight arm, each shape and both frames,
    each penetrating it by 2 to 5 mm (the capsule's axis stays outside every obstacle, where
    the deepest-point distance is smooth)."""
    law = {"contact": contact} if contact else {}
    return [
        {"name": "wall", "shape": "halfspace", "position_m": [0, 0, TIP_Z + RADIUS - 0.003],
         "quaternion_wxyz": [0, 1, 0, 0], **law},
        {"name": "ball", "shape": "sphere", "frame": "platform", "position_m": [0.055, 0, 0.75],
         "radius_m": 0.04, **law},
        {"name": "block", "shape": "box", "position_m": [-0.054559, -0.0315, 0.85],
         "half_extents_m": [0.045, 0.05, 0.03],
         "quaternion_wxyz": [0.9659258262890683, 0, 0, 0.25881904510252074], **law},
        {"name": "bar", "shape": "capsule", "frame": "platform", "position_m": [0, 0.05, 0.68],
         "radius_m": 0.035, "length_m": 0.2,
         "quaternion_wxyz": [0.7071067811865476, 0, 0.7071067811865476, 0], **law},
    ]  # fmt: skip


def described(obstacles: list[dict], base: str = "small", **arm) -> ModelDescription:
    d = preset(base).to_dict()
    d["environment"] = {"obstacles": obstacles, **({"arm": arm} if arm else {})}
    return ModelDescription.from_dict(d)


def near_state(top: Topology, rng: np.random.Generator, angle=0.05, speed=0.3) -> np.ndarray:
    """A state near the straight arm (platform at the origin, identity attitude)."""
    n = top.n_coordinates
    return np.concatenate(
        [np.zeros(3), [1, 0, 0, 0], rng.uniform(-angle, angle, n), speed * rng.normal(size=6 + n)]
    )


GRAPHS = [
    ("elastic", None, "unrolled"),
    ("elastic", None, "looped"),
    ("rigid-connecting", "reduced", "unrolled"),
    ("rigid-connecting", "reduced", "looped"),
    ("rigid-connecting", "expansion", "unrolled"),
    ("rigid", "reduced", "unrolled"),
]


def graph(desc: ModelDescription, variant="elastic", formulation=None, codegen="unrolled"):
    top = Topology.of(desc, variant=variant, formulation=formulation, codegen=codegen)
    return top, expression_graph(top), pack_parameters(desc, top)


def function_of_x(sym, expr, name: str) -> ca.Function:
    return ca.Function(name, [sym.x, sym.u, sym.p], [sym.with_derived(expr)])


# ------------------------------------------------------------------ the law


@pytest.mark.parametrize(("variant", "formulation", "codegen"), GRAPHS)
def test_contact_force_is_minus_the_potential_gradient(variant, formulation, codegen):
    """At rest (no damping, no friction force) the contact's generalized force (the
    inverse-dynamics residual with the obstacles minus without) equals ``-dV/dq`` of the
    contact potential by central differences, in the formulation's own coordinates."""
    desc = described(scene(damping_s_per_m=0.0))
    top, sym, p = graph(desc, variant, formulation, codegen)
    alone_top, alone, p_alone = graph(preset("small"), variant, formulation, codegen)
    acc = ca.MX.zeros(top.nv, 1)  # the graph with obstacles is MX in both codes
    acc_alone = (ca.SX if codegen == "unrolled" else ca.MX).zeros(alone_top.nv, 1)
    res = function_of_x(sym, sym.inverse_dynamics_residual(acc), "res")
    res_alone = function_of_x(alone, alone.inverse_dynamics_residual(acc_alone), "res0")
    energy = function_of_x(sym, sym.y[sym.y_layout.slice("contact_energy")], "v")
    rng = np.random.default_rng(3)
    u = np.zeros(sym.u_layout.size)
    checked = 0
    for _ in range(3):
        x = near_state(top, rng, speed=0.0)
        q_contact = -(res(x, u, p) - res_alone(x, u, p_alone)).full().ravel()
        assert np.max(np.abs(q_contact)) > 1.0  # in contact: newtons, not round-off
        grad = np.zeros(top.nv)
        h = 1e-7
        for i in range(top.nv):
            xp, xm = x.copy(), x.copy()
            if i < 3:  # platform position: the platform frame is the world frame here
                xp[i] += h
                xm[i] -= h
            elif i < 6:  # platform attitude: a body-frame rotation of +-h about axis i - 3
                xp[3:7] = [1, *(0.5 * h * np.eye(3)[i - 3])]
                xm[3:7] = [1, *(-0.5 * h * np.eye(3)[i - 3])]
            else:
                xp[1 + i] += h
                xm[1 + i] -= h
            grad[i] = float(energy(xp, u, p) - energy(xm, u, p)) / (2 * h)
        scale = np.max(np.abs(q_contact))
        np.testing.assert_allclose(q_contact, -grad, atol=1e-6 * scale, rtol=0)
        checked += 1
    assert checked == 3


def test_contact_never_pulls_and_never_makes_energy():
    """At random penetrating states with fast separation and sliding, every pair's normal
    force is >= 0 and along the normal side (F . n >= 0), and the total energy's rate (no
    inputs, undamped ropes) is <= 0: damping and friction only dissipate."""
    desc = described(scene(damping_s_per_m=50.0, friction=0.5))
    top, sym, p = graph(desc)
    lay = sym.y_layout
    e_total = sum(sym.y[lay.slice(k)] for k in ("kinetic_energy", "spring_energy",
                                                  "rope_energy", "contact_energy"))  # fmt: skip
    rate = function_of_x(sym, ca.jtimes(e_total, sym.x, sym.xdot), "rate")
    out = function_of_x(sym, sym.y, "y")
    rng = np.random.default_rng(5)
    u = pack_inputs_at_rest(desc, top)
    in_contact = 0
    for _ in range(40):
        x = near_state(top, rng, angle=0.08, speed=2.0)
        y = lay.unpack(out(x, u, p).full().ravel())
        normal = np.asarray(y["contact_normal_force"]).ravel()
        assert np.all(normal >= 0.0)
        in_contact += int(np.any(normal > 0))
        assert float(rate(x, u, p)) <= 1e-9 * max(1.0, float(np.max(normal)))
    assert in_contact >= 10


def pack_inputs_at_rest(desc: ModelDescription, top: Topology) -> np.ndarray:
    """The input that holds the ropes at their pretension: zero reel-in, no wrench."""
    from ropearm.dynamics.layout import input_layout

    return np.zeros(input_layout(top).size)


def test_momentum_balance_of_world_and_platform_fixed_obstacles():
    """d(linear momentum)/dt is the world-fixed obstacles' force and d(angular momentum about
    the centre of mass)/dt their moment about it, exactly (round-off); platform-fixed
    obstacles add nothing (their reaction acts on the platform)."""
    desc = described(scene(damping_s_per_m=20.0, friction=0.4))
    top, sym, p = graph(desc)
    lay = sym.y_layout
    blocks = {k: sym.y[lay.slice(k)] for k in ("linear_momentum", "angular_momentum", "com",
                                                 "world_contact_force", "world_contact_moment",
                                                 "max_contact_force")}  # fmt: skip
    rates = [ca.jtimes(blocks[k], sym.x, sym.xdot) for k in ("linear_momentum",
                                                             "angular_momentum")]  # fmt: skip
    values = [blocks[k] for k in ("world_contact_force", "world_contact_moment", "com",
                                  "max_contact_force")]  # fmt: skip
    f = ca.Function("m", [sym.x, sym.u, sym.p], [sym.with_derived(e) for e in rates + values])
    rng = np.random.default_rng(7)
    u = np.zeros(sym.u_layout.size)
    world_contacts = 0
    for _ in range(10):
        x = near_state(top, rng, angle=0.08, speed=1.0)
        dp, dl, force, moment, com, largest = (v.full().ravel() for v in f(x, u, p))
        scale = max(1.0, float(largest[0]))  # round-off of the largest (internal) force
        np.testing.assert_allclose(dp, force, atol=1e-10 * scale, rtol=0)
        np.testing.assert_allclose(dl, moment - np.cross(com, force), atol=1e-10 * scale, rtol=0)
        world_contacts += int(np.max(np.abs(force)) > 1.0)
    assert world_contacts >= 3


def test_platform_fixed_obstacles_keep_the_momentum_along_a_run():
    """Only platform-fixed obstacles: a run through contact keeps both momenta as an arm
    alone does (the contact is internal)."""
    law = {"damping_s_per_m": 5.0, "friction": 0.3}
    ball, bar = (o for o in scene(**law) if o.get("frame") == "platform")
    ball["position_m"] = [0.06, 0, 0.75]  # touching the straight arm
    bar["position_m"] = [0, 0.055, 0.68]
    model = ropearm.Model(described([ball, bar]))
    x0 = np.zeros(model.nx)
    x0[3] = 1.0
    rates = model.x_layout.slice("joint_rates")
    x0[rates] = np.tile([-0.5, 0.5], model.topology.n_links)  # vibrates into both
    res = simulate(model, x0, t_end=0.3, dt=2e-5)
    assert not res.diverged
    assert res.output("max_contact_force").max() > 0.1
    for name in ("linear_momentum", "angular_momentum"):
        m = res.output(name)
        scale = max(np.max(np.abs(m)), 1e-3)
        assert np.max(np.abs(m - m[0])) <= 1e-9 * scale, name


# ------------------------------------------------------------------ closed forms


def wall_model(**contact) -> ropearm.Model:
    """The small preset with a world-fixed wall touching its straight tip."""
    wall = {"name": "wall", "shape": "halfspace", "position_m": [0, 0, TIP_Z + RADIUS],
            "quaternion_wxyz": [0, 1, 0, 0], "contact": contact}  # fmt: skip
    return ropearm.Model(described([wall]))


def at_rest(model: ropearm.Model, platform_velocity: float = 0.0) -> np.ndarray:
    x = np.zeros(model.nx)
    x[3] = 1.0
    x[model.x_layout.slice("linear_velocity")] = [0, 0, platform_velocity]
    return x


def test_pressed_tip_settles_at_the_hertz_penetration():
    """A constant tip force F into the wall: at rest the contact force is F and the
    penetration ``(F/k)^(1/n)`` (the straight arm stays straight; heavy damping settles it)."""
    k, n, force = 1e8, 1.5, 5.0
    model = wall_model(stiffness_n_per_m_n=k, exponent=n, damping_s_per_m=2000.0, friction=0.0)
    res = simulate(model, at_rest(model), t_end=2.0, dt=4e-4, inputs={"tip_force": [0, 0, force]})
    assert not res.diverged
    delta = -res.output("min_clearance")[-1]
    assert delta == pytest.approx((force / k) ** (1 / n), rel=1e-6)
    assert res.output("max_contact_force")[-1] == pytest.approx(force, rel=1e-6)
    np.testing.assert_allclose(res.output("world_contact_force")[-1], [0, 0, -force], atol=1e-5)


def total_energy(res) -> np.ndarray:
    return sum(res.output(k) for k in ("kinetic_energy", "spring_energy", "rope_energy",
                                       "contact_energy"))  # fmt: skip


def test_frictionless_elastic_impact_keeps_the_energy():
    """The arm flying tip first into the wall (c = 0, mu = 0) bounces back, its whole kinetic
    energy turned into contact potential and back; the energy error shrinks with the step and
    is below 1e-8 of it at 10 us. (Not RK4's clean h^4: the Hertz force's second derivative is
    unbounded at the onset of contact, so the steps that straddle it lose order; measured:
    1.7e-9 at 20 us, 7e-10 at 10 us.)"""
    model = wall_model(damping_s_per_m=0.0, friction=0.0)
    errors = []
    for dt in (2e-5, 1e-5):
        res = simulate(model, at_rest(model, 0.05), t_end=0.05, dt=dt)
        assert res.output("max_contact_force").max() > 1.0
        assert res.states[-1][model.x_layout.slice("linear_velocity")][2] < 0  # bounced
        e = total_energy(res)
        errors.append(np.max(np.abs(e - e[0])) / e[0])
    assert errors[1] < errors[0]
    assert errors[1] < 1e-8


def hunt_crossley_restitution(mass: float, k: float, n: float, c: float, v0: float) -> float:
    """The restitution of a point mass hitting a Hunt-Crossley contact at v0 (independent:
    SciPy's adaptive integrator on m delta'' = -k delta^n (1 + 1.5 c delta'))."""

    def rhs(_t, s):
        d, v = s
        f = max(0.0, k * max(d, 0.0) ** n * (1 + 1.5 * c * v))
        return [v, -f / mass]

    def leaves(_t, s):
        return s[0]

    leaves.terminal, leaves.direction = True, -1
    sol = solve_ivp(rhs, (0, 1.0), [1e-12, v0], events=leaves, rtol=1e-12, atol=1e-15,
                    max_step=1e-5)  # fmt: skip
    return -sol.y_events[0][0][1] / v0


def test_damped_impact_restitution_matches_hunt_crossley():
    """The whole free-floating system (straight, so rigid along its axis) hits the wall tip
    first: its restitution (platform velocity out / in) equals the one-degree-of-freedom
    Hunt-Crossley impact of the total mass, and is near ``1 - c v0`` at this low speed."""
    k, n, c, v0 = 1e8, 1.5, 0.4, 0.05
    model = wall_model(stiffness_n_per_m_n=k, exponent=n, damping_s_per_m=c, friction=0.0)
    res = simulate(model, at_rest(model, v0), t_end=0.08, dt=2e-5)
    vz = res.states[:, model.x_layout.slice("linear_velocity")][:, 2]
    assert res.output("max_contact_force")[-1] == 0.0  # the impact is over
    e = -vz[-1] / v0
    mass = model.description.platform.mass_kg + sum(lk.mass_kg for lk in model.description.links)
    mass += model.description.tip.mass_kg
    expected = hunt_crossley_restitution(mass, k, n, c, v0)
    assert e == pytest.approx(expected, abs=1e-6)
    assert e == pytest.approx(1 - c * v0, abs=2 * (c * v0) ** 2)


def slope_model(tan_slope: float, mu: float, v_eps: float) -> tuple[ropearm.Model, np.ndarray]:
    """The small preset's tip against a wall tilted by ``atan(tan_slope)`` about y (its
    inward normal ``-(sin, 0, cos)``), with contact capsules of 0.1 mm so that the contact
    point is the tip frame origin where the tip force acts (no couple about the contact);
    and the unit direction along the surface in which a push along +z slides."""
    th, r = np.arctan(tan_slope), 1e-4
    normal = np.array([-np.sin(th), 0.0, -np.cos(th)])  # the wall's outward normal
    quat = [np.cos((np.pi - th) / 2), 0.0, -np.sin((np.pi - th) / 2), 0.0]  # +z onto normal
    law = {"damping_s_per_m": 2000.0, "friction": mu, "velocity_eps_m_s": v_eps}
    wall = {"name": "slope", "shape": "halfspace", "contact": law, "quaternion_wxyz": quat,
            "position_m": list(np.array([0, 0, TIP_Z]) - r * normal)}  # fmt: skip
    model = ropearm.Model(described([wall], link_radius_m=r, tip_radius_m=r))
    return model, np.array([-np.cos(th), 0.0, np.sin(th)])


def test_sticking_on_a_tilted_surface_creeps_as_the_regularisation_allows():
    """The tip pushed along the arm (5 N) against a surface tilted by theta: with tan(theta)
    = 0.2 < mu = 0.3 it sticks and creeps down the slope at the regularisation's speed
    ``v_eps atanh(tan(theta) / mu)`` (0.80 mm/s; within 1 %, the settled mean of the last
    0.4 s); with tan(theta) = 0.4 > mu it slides more than ten times faster."""
    mu, v_eps, force = 0.3, 1e-3, 5.0

    def slope_speed(tan_slope: float) -> float:
        model, down = slope_model(tan_slope, mu, v_eps)
        res = simulate(model, at_rest(model), t_end=2.0, dt=4e-4,
                       inputs={"tip_force": [0, 0, force]})  # fmt: skip
        assert not res.diverged
        assert res.output("max_contact_force")[-1] > 0.8 * force
        late = res.times >= 1.6
        tip, t = res.output("tip_position")[late], res.times[late]
        return float(np.mean(np.diff(tip, axis=0) @ down / np.diff(t)))

    creep = v_eps * np.arctanh(0.2 / mu)
    assert slope_speed(0.2) == pytest.approx(creep, rel=0.01)
    assert slope_speed(0.4) > 10 * creep


def test_the_implicit_method_s_jacobian_includes_the_contact():
    """The generated Jacobian-vector product at a penetrating state equals central
    differences of the generated right-hand side (the contact's stiffness is in it), and the
    implicit midpoint method settles the pressed tip at the same penetration as RK4 at a step
    ten times RK4's."""
    # the wall and the sphere (a box's Jacobian is long to compile; its derivative is
    # CasADi's like the others')
    obstacles = scene(damping_s_per_m=5.0, friction=0.3)[:2]
    model = ropearm.Model(described(obstacles), jacobian=True)
    lib, rng = model.library, np.random.default_rng(13)
    x = near_state(model.topology, rng, angle=0.05, speed=0.2)
    u = model.zero_input()
    y = model.outputs(x, u)
    assert float(y["max_contact_force"]) > 100.0  # deep enough for the contact to dominate
    h = 1e-7
    for _ in range(3):
        dx = rng.normal(size=model.nx)
        fd = (lib.ode(x + h * dx, u, model.p, model.d) - lib.ode(x - h * dx, u, model.p,
                                                                  model.d)) / (2 * h)  # fmt: skip
        jdx = lib.jvp(x, u, model.p, model.d, dx)
        np.testing.assert_allclose(jdx, fd, atol=1e-5 * np.max(np.abs(jdx)), rtol=0)
    k, n, force = 1e8, 1.5, 5.0
    wall = wall_model(stiffness_n_per_m_n=k, exponent=n, damping_s_per_m=2000.0, friction=0.0)
    res = simulate(wall, at_rest(wall), t_end=2.0, dt=4e-3, method="implicit-midpoint",
                   inputs={"tip_force": [0, 0, force]})  # fmt: skip
    assert not res.diverged
    assert -res.output("min_clearance")[-1] == pytest.approx((force / k) ** (1 / n), rel=1e-6)


# ------------------------------------------------------------------ graphs and identity


def test_unrolled_and_looped_graphs_agree_with_obstacles():
    desc = described(scene(damping_s_per_m=10.0, friction=0.3))
    top, sym, p = graph(desc)
    _, loop, p_loop = graph(desc, codegen="looped")
    assert np.array_equal(p, p_loop)
    f, g = sym.analysis_functions(), loop.analysis_functions()
    rng = np.random.default_rng(11)
    u = np.zeros(sym.u_layout.size)
    for _ in range(5):
        x = near_state(top, rng, angle=0.08, speed=1.0)
        for name in ("outputs", "xdot", "potential_energy"):
            a, b = f[name](x, u, p).full().ravel(), g[name](x, u, p).full().ravel()
            np.testing.assert_allclose(b, a, atol=1e-11 * max(1.0, np.max(np.abs(a))), rtol=0)


@pytest.mark.parametrize("codegen", ["unrolled", "looped"])
def test_the_compiled_rhs_behind_its_broad_phase_equals_the_exact_graph(codegen):
    """The generated right-hand side skips the pairs that cannot touch (a real branch on a
    bounding-sphere distance); at states in and out of contact it equals the graph that
    evaluates every pair exactly, to round-off."""
    desc = described(scene(damping_s_per_m=10.0, friction=0.3))
    model = ropearm.Model(desc, codegen=codegen)
    top, sym, p = graph(desc, codegen=codegen)
    exact = sym.analysis_functions()["xdot"]
    rng = np.random.default_rng(17)
    u = np.zeros(sym.u_layout.size)
    for angle in (0.02, 0.05, 0.1, 0.3):
        x = near_state(top, rng, angle=angle, speed=1.0)
        a = exact(x, u, p).full().ravel()
        b = model.ode(x, u)
        np.testing.assert_allclose(b, a, atol=1e-11 * max(1.0, np.max(np.abs(a))), rtol=0)


def test_obstacles_out_of_contact_leave_the_exact_modes():
    """The exact linearization (modal_analysis(exact=True), automatic differentiation of the
    implemented dynamics) of the straight arm beside obstacles 5 mm clear of it is the arm's
    alone, to round-off: a contact at a positive clearance has no force and no stiffness."""
    from ropearm.modal import modal_analysis

    alone = modal_analysis(ropearm.Model(preset("small")), exact=True)
    ball = {**scene()[1], "position_m": [0.065, 0, 0.75]}  # 5 mm clear
    bar = {**scene()[3], "position_m": [0, 0.06, 0.68]}  # 5 mm clear
    beside = modal_analysis(ropearm.Model(described([ball, bar])), exact=True)
    assert beside.is_equilibrium
    np.testing.assert_allclose(beside.frequencies_hz, alone.frequencies_hz, rtol=1e-9, atol=1e-6)


def test_the_automatic_step_resolves_a_stiff_contact():
    """``auto_step`` is the arm's while the contact frequency at the reference force is
    below the arm's highest mode, and shrinks by their ratio above it."""
    from ropearm.modal import modal_analysis
    from ropearm.stability import auto_step, contact_frequency_hz

    alone = ropearm.Model(preset("small"))
    f_arm = modal_analysis(alone).f_max_hz
    soft = ropearm.Model(described([scene()[1]]))
    assert contact_frequency_hz(soft.description) < f_arm
    assert auto_step(soft) == auto_step(alone)
    law = {"stiffness_n_per_m_n": 1e12}
    stiff = ropearm.Model(described([{**scene()[1], "contact": law}]))
    f_c = contact_frequency_hz(stiff.description)
    assert f_c > f_arm
    assert auto_step(stiff) == pytest.approx(auto_step(alone) * f_arm / f_c, rel=1e-9)


def test_an_arm_alone_has_no_contact_parameters_outputs_or_digest():
    """Without obstacles the topology, layouts and model JSON are an arm's alone."""
    desc = preset("small")
    top = Topology.of(desc)
    assert "obstacles" not in top.to_dict()
    assert "environment" not in desc.to_dict()
    assert not [n for n, _ in ropearm.dynamics.layout.parameter_layout(top).blocks
                if n.startswith(("arm.", "obstacles."))]  # fmt: skip
    assert "clearance" not in dict(ropearm.dynamics.layout.output_layout(top).blocks)
    empty = ModelDescription.from_dict({**desc.to_dict(), "environment": {"obstacles": []}})
    assert Topology.of(empty).digest() == top.digest()


def test_an_obstacle_out_of_reach_changes_nothing_bit_for_bit(small_model):
    """Numerical Example 1 with a far sphere: the same states, bit for bit."""
    far = described([{"name": "far", "shape": "sphere", "position_m": [50.0, 0, 0],
                      "radius_m": 1.0}])  # fmt: skip
    with_far = ropearm.Model(far)
    a = simulate(small_model, t_end=0.05, dt=1e-4)
    b = simulate(with_far, t_end=0.05, dt=1e-4)
    assert np.array_equal(a.states, b.states)
    assert b.output("max_contact_force").max() == 0.0


# ------------------------------------------------------------------ bad input


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"shape": "cone"}, "environment.obstacles[0].shape"),
        ({"radius_m": -0.1}, "environment.obstacles[0].radius_m"),
        ({"radius_m": float("nan")}, "environment.obstacles[0].radius_m"),
        ({"position_m": [0, float("nan"), 1]}, "environment.obstacles[0].position_m[1]"),
        ({"quaternion_wxyz": [1, 1, 0, 0]}, "environment.obstacles[0].quaternion_wxyz"),
        ({"contact": {"exponent": 0.5}}, "environment.obstacles[0].contact.exponent"),
        ({"contact": {"stiffness_n_per_m_n": 0}},
         "environment.obstacles[0].contact.stiffness_n_per_m_n"),
        ({"contact": {"friction": float("inf")}}, "environment.obstacles[0].contact.friction"),
        ({"colour": "red"}, "environment.obstacles[0].colour"),
        ({"frame": "moon"}, "environment.obstacles[0].frame"),
        ({"name": ""}, "environment.obstacles[0].name"),
    ],
)  # fmt: skip
def test_bad_obstacles_are_refused_naming_the_field(change, field):
    ball = {"name": "ball", "shape": "sphere", "position_m": [1, 0, 0], "radius_m": 0.1}
    with pytest.raises(ModelError) as err:
        described([{**ball, **change}])
    assert err.value.field == field


def test_duplicate_names_and_bad_arm_geometry_are_refused():
    ball = {"name": "ball", "shape": "sphere", "position_m": [1, 0, 0], "radius_m": 0.1}
    with pytest.raises(ModelError, match="unique") as err:
        described([ball, ball])
    assert err.value.field == "environment.obstacles[1].name"
    with pytest.raises(ModelError) as err:
        described([ball], link_radius_m=[0.02, 0.02])
    assert err.value.field == "environment.arm.link_radius_m"


def test_an_obstacle_overlapping_the_start_is_refused_by_name():
    """The deepest overlap is named (the wall, obstacle 0, 3 mm into the tip; the sphere
    beside it overlaps less), and nothing is integrated."""
    model = ropearm.Model(described([scene()[0], {**scene()[1], "position_m": [0.059, 0, 0.75]}]))
    with pytest.raises(ModelError, match=r"'wall' overlaps (the tip|link 6)") as err:
        simulate(model, at_rest(model), t_end=0.01, dt=1e-4)
    assert err.value.field == "environment.obstacles[0]"
    assert "penetration 0.003" in str(err.value)
