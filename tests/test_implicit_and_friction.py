"""Implicit integration of the elastic model, friction dissipation, and commanding the arm."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from scipy.interpolate import CubicSpline

import ropearm
from ropearm.commands import bending_schedule, bent_state, drive_for_bending, tensions_for_bending
from ropearm.modal import mass_matrix, modal_analysis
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


def test_rk4_diverges_where_implicit_converges(small_model):
    """At 10 x the RK4 bound h, RK4 diverges on Numerical Example 1 and the implicit midpoint
    rule does not, and it is accurate there, against RK4 at h / 80 (converged: halving its
    step moves the tip by 1.3e-10 m), over 40 steps, every step compared on the tip:

    * Example 1 (every mode excited, the kilohertz rope modes far beyond what h resolves):
      the error at h is within 1.5 x the difference of the runs at h and h / 2, the
      Richardson estimate (4 / 3 for a second-order error, 1.5 for an order of 1.6;
      measured 1.30);
    * the lowest elastic mode alone (16 Hz, the rope modes left unexcited): second order,
      the error falls 3.5 to 4.5 x when the step halves (measured 3.86)."""
    bound = stability_analysis(small_model, "rk4").predicted_dt_max_s
    h, n = 10 * bound, 40
    x0 = ropearm.example1_state(small_model)
    assert ropearm.simulate(small_model, x0, t_end=n * h, dt=h).diverged
    modal = modal_analysis(small_model)
    mode = modal.modes[:, modal.n_zero_modes]
    x_mode = ropearm.initial_state(small_model)
    x_mode[small_model.topology.nq :] = 0.01 * mode / np.max(np.abs(mode[6:]))
    errors = {}
    for name, x in (("example1", x0), ("mode", x_mode)):
        ref = ropearm.simulate(small_model, x, t_end=n * h, dt=h / 80, decimation=80)
        tip_ref = ref.output("tip_position")
        tips = []
        for k in (1, 2):
            res = ropearm.simulate(
                small_model, x, t_end=n * h, dt=h / k, decimation=k, method="implicit-midpoint"
            )
            assert not res.diverged, res.message
            assert np.allclose(res.times, ref.times, rtol=0.0, atol=1e-12)
            tips.append(res.output("tip_position"))
        errors[name] = [np.max(np.abs(tip - tip_ref)) for tip in tips]
        errors[name].append(np.max(np.abs(tips[0] - tips[1])))
    e_h, _, diff = errors["example1"]
    assert e_h <= 1.5 * diff, errors
    e_h, e_h2, _ = errors["mode"]
    assert 3.5 <= e_h / e_h2 <= 4.5, errors


def test_friction_never_adds_energy_small(small_capstan_model):
    """Capstan friction (mu = 0.15), no motor input, Numerical Example 1 on the small arm:
    the mechanical energy (kinetic + elastic) changes by the work of friction, dE/dt = P =
    v^T (Q_capstan - Q_frictionless) (the rope forces' difference, M(q) times the
    difference of the accelerations with and without friction), and P <= 0 at every
    sample: friction only takes energy out (measured: 0 at the straight start, below
    -6e-8 W after it).

    The balance E(t) - E(0) = int P dt (trapezoid on the samples) holds within the RK4
    energy error of the same run without friction (measured 6.4e-10 J) plus the
    trapezoid's error, estimated by the same integral on every other sample (7e-11 J);
    measured 1.1e-10 J while friction takes 4.1e-6 J. Per sample the energy rises by at
    most twice the frictionless run's largest energy change per sample (measured 3.0e-11
    J against 4.2e-11 J; friction takes 1.4e-9 J per sample on average)."""
    model = small_capstan_model
    frictionless = model.with_description(
        model.description.replace_values({"driving_ropes[*].friction": 0.0})
    )
    nq = model.topology.nq
    res = ropearm.simulate(model, t_end=0.3, dt=1e-4)
    free = ropearm.simulate(frictionless, t_end=0.3, dt=1e-4)
    assert not res.diverged and not free.diverged
    e, e_free = res.total_energy, free.total_energy
    power = np.array(
        [
            x[nq:] @ mass_matrix(model, x) @ (model.ode(x) - frictionless.ode(x))[nq:]
            for x in res.states
        ]
    )
    assert np.all(power <= 0.0)
    dt = np.diff(res.times)
    work = np.concatenate([[0.0], np.cumsum(0.5 * (power[1:] + power[:-1]) * dt)])
    coarse = np.concatenate(
        [[0.0], np.cumsum(0.5 * (power[2::2] + power[:-2:2]) * np.diff(res.times[::2]))]
    )
    tol = np.max(np.abs(e_free - e_free[0])) + np.max(np.abs(work[::2] - coarse))
    assert np.max(np.abs(e - e[0] - work)) <= tol
    assert e[-1] - e[0] < -1e3 * tol  # friction really dissipates
    assert np.max(np.diff(e)) <= 2 * np.max(np.abs(np.diff(e_free)))


def test_friction_never_adds_energy_paper():
    """The same on the paper arm at its Example 1 step (3e-4 s, where the samples do not
    resolve the friction power of the kilohertz rope modes, so no balance on them): the
    energy never increases, to 1e-9 of E(0) per sample (friction takes 8e-6 J per sample
    on average, the largest change per sample is a fall of 7e-10 J), and does decrease."""
    model = ropearm.Model(preset("paper").replace_values({"driving_ropes[*].friction": 0.15}))
    res = ropearm.simulate(model, t_end=0.3, dt=3e-4)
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
