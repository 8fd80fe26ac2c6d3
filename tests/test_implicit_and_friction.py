"""Implicit integration of the elastic model, friction dissipation, and commanding the arm."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from scipy.interpolate import CubicSpline

import ropearm
from ropearm.commands import bending_schedule, bent_state, drive_for_bending, tensions_for_bending
from ropearm.model import preset
from ropearm.stability import stability_analysis
from ropearm.statics import equilibrium


def cvodes_reference(model, x0, times):
    """CasADi's CVODES on the same expression graph, tolerances 1e-12 (reference only)."""
    sm = model.symbolic()
    xdot = sm.with_derived(sm.xdot)
    u = np.zeros(model.nu)
    dae = {"x": sm.x, "p": sm.p, "ode": ca.substitute(xdot, sm.u, ca.DM(u))}
    integ = ca.integrator(
        "ref",
        "cvodes",
        dae,
        0.0,
        list(times),
        {"abstol": 1e-12, "reltol": 1e-12, "max_num_steps": 200000},
    )
    return np.array(integ(x0=x0, p=model.p)["xf"]).T


def test_implicit_midpoint_and_rk4_converge_to_cvodes(small_model):
    """Against CVODES: RK4 at a small step matches the whole state; the implicit midpoint
    rule converges at second order on the tip position (its large steps alias the
    kilohertz rope modes, which carry almost no energy, so the slow motion is the measure)."""
    x0 = ropearm.example1_state(small_model)
    t_end = 0.1
    ref = cvodes_reference(small_model, x0, [t_end])[-1]
    tip_ref = small_model.outputs(ref)["tip_position"]
    rk4 = ropearm.simulate(small_model, x0, t_end=t_end, dt=1e-5)
    assert np.max(np.abs(rk4.states[-1] - ref)) <= 1e-6
    assert np.max(np.abs(rk4.output("tip_position")[-1] - tip_ref)) <= 1e-12
    errors = []
    for dt in (1e-3, 5e-4):
        res = ropearm.simulate(small_model, x0, t_end=t_end, dt=dt, method="implicit-midpoint")
        errors.append(np.max(np.abs(res.output("tip_position")[-1] - tip_ref)))
    assert errors[1] < errors[0] / 3.0  # second order: about 4x smaller at half the step
    assert errors[1] <= 1e-6


@pytest.mark.slow
def test_implicit_elastic_example1_at_ten_times_the_rk4_bound(paper_model):
    bound = stability_analysis(paper_model, "rk4").predicted_dt_max_s
    x0 = ropearm.example1_state(paper_model)
    ref = ropearm.simulate(paper_model, x0, t_end=1.0, dt=3e-4, decimation=1)
    res = ropearm.simulate(paper_model, x0, t_end=1.0, dt=10 * bound, method="implicit-midpoint")
    assert not res.diverged, res.message
    tip_ref = CubicSpline(ref.times, ref.output("tip_position"))(res.times)
    assert np.max(np.abs(res.output("tip_position") - tip_ref)) <= 1e-4
    # energy drift is reported and bounded (implicit midpoint keeps it from growing)
    assert res.conservation()["max_rel_err_energy"] <= 1e-6
    assert res.metadata["settings"]["newton_iterations"] > 0


def test_rk4_diverges_where_implicit_does_not(small_model):
    x0 = ropearm.example1_state(small_model)
    bound = stability_analysis(small_model, "rk4").predicted_dt_max_s
    assert ropearm.simulate(small_model, x0, t_end=0.2, dt=10 * bound).diverged
    res = ropearm.simulate(small_model, x0, t_end=0.2, dt=10 * bound, method="implicit-midpoint")
    assert not res.diverged


@pytest.mark.parametrize("name", ["small", "paper"])
def test_friction_never_adds_energy(name):
    """Capstan friction (mu = 0.15), no motor input, Numerical Example 1: the mechanical
    energy (kinetic + elastic) never increases, to 1e-9 relative, and does decrease."""
    model = ropearm.Model(preset(name).replace_values({"driving_ropes[*].friction": 0.15}))
    res = ropearm.simulate(model, t_end=0.3, dt=1e-4 if name == "small" else 3e-4)
    assert not res.diverged
    e = res.total_energy
    assert np.max(np.diff(e)) <= 1e-9 * e[0]
    assert e[-1] < e[0] * (1 - 1e-8)


TEN_DEG = np.deg2rad(10.0)


def test_bending_command_elastic(paper_model):
    """Reel-in lengths for 10 deg about x and y in every group: the static equilibrium of
    the elastic arm under them is within 0.1 deg of the request in every group."""
    target = np.full((5, 2), TEN_DEG)
    u = np.zeros(paper_model.nu)
    u[:15] = drive_for_bending(paper_model, target)
    eq = equilibrium(paper_model, u, bent_state(paper_model, target))
    assert eq.converged
    assert np.max(np.abs(np.rad2deg(eq.group_bending_rad - target))) <= 0.1
    assert np.min(paper_model.outputs(eq.state, u)["tension"]) > 0.0


def test_bending_command_rigid(paper_model):
    rigid = paper_model.with_variant("rigid")
    target = np.full((5, 2), TEN_DEG)
    u = np.zeros(rigid.nu)
    u[:15] = tensions_for_bending(rigid, target)
    assert np.all(u[:15] > 0.0)
    eq = equilibrium(rigid, u, bent_state(rigid, target))
    assert eq.converged
    assert np.max(np.abs(np.rad2deg(eq.group_bending_rad - target))) <= 0.1


def test_bending_schedule_is_a_drive_law(small_model):
    sched = bending_schedule(small_model, [(0.0, np.zeros((2, 2))), (0.5, np.full((2, 2), 0.05))])
    u_end = small_model.library.inputs(sched.encode(), small_model.topology.n_ropes, 1.0)
    assert np.allclose(u_end[:6], drive_for_bending(small_model, np.full((2, 2), 0.05)))
    res = ropearm.simulate(small_model, t_end=0.05, dt=1e-4, inputs=sched)
    assert not res.diverged
    with pytest.raises(ropearm.ModelError, match="group_bending_rad"):
        drive_for_bending(small_model, np.zeros((3, 2)))
