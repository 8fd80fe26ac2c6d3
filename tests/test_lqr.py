"""LQR design on the shape subsystem (ropearm.control.lqr), small preset."""

from __future__ import annotations

import importlib

import numpy as np
import pytest

import ropearm
from ropearm.linearize import linearize
from ropearm.model.errors import ModelError
from ropearm.sim.state import example1_state

# the module (the package may export the function under the same name)
L = importlib.import_module("ropearm.control.lqr")


@pytest.fixture(scope="module")
def rigid():
    return ropearm.Model.from_preset("small", variant="rigid")


@pytest.fixture(scope="module")
def plain(rigid):
    return L.lqr(rigid, {"angles": 1.0, "rates": 0.1}, 1e-4)


@pytest.fixture(scope="module")
def example2(rigid):
    return L.example2_design(rigid)


def _match(full: np.ndarray, poles: np.ndarray) -> float:
    """Largest relative distance of every shape pole to the nearest full closed-loop pole."""
    return max(float(np.min(np.abs(full - p)) / abs(p)) for p in poles)


@pytest.mark.parametrize("which", ["plain", "example2"])
def test_poles_left_half_plane_and_full_loop(which, plain, example2):
    d = plain if which == "plain" else example2[0]
    assert d.open_loop_unstable.size == 4  # small preset: 2 n_groups buckling modes
    assert np.isclose(d.open_loop_unstable.real.max(), 30.918, atol=1e-3)
    assert d.poles.real.max() < 0
    assert d.exact
    # the full linearization closed by the same sensor gain: the shape poles and 12 zeros
    full = np.linalg.eigvals(d.closed_loop_full())
    full = full[np.argsort(np.abs(full))]
    assert full.size - d.poles.size == 12 == d.n_zero_modes
    assert np.abs(full[:12]).max() < 1e-6
    assert _match(full[12:], d.poles) < 1e-9
    assert _match(d.poles, full[12:]) < 1e-9


def test_momentum_elimination(rigid, plain):
    ss = linearize(rigid, outputs=("linear_momentum", "angular_momentum"))
    # the embedded shape states carry zero momentum, and the subspace is invariant
    assert np.abs(ss.C @ plain.embedding).max() < 1e-12
    assert np.abs(ss.C @ plain.closed_loop_full() @ plain.embedding).max() < 1e-9


def test_riccati_residual(plain, example2):
    for d in (plain, example2[0]):
        a = d.A_s - d.B_s @ d.K0
        b, p, q, r = d.B_s, d.P, d.Q, d.R
        res = a.T @ p + p @ a - p @ b @ np.linalg.solve(r, b.T @ p) + q
        scale = np.linalg.norm(a.T @ p) + np.linalg.norm(q)
        assert np.linalg.norm(res) / scale < 1e-9
        k_lqr = np.linalg.solve(r, b.T @ p)
        assert np.allclose(d.K @ d.C_s, d.K0 + k_lqr, rtol=1e-9, atol=1e-9 * np.abs(d.K).max())


def test_discrete_riccati(rigid):
    d = L.lqr(rigid, {"angles": 1.0, "rates": 0.1}, 1e-4, period_s=0.01, cancel_stiffness=True)
    assert np.abs(d.poles_z).max() < 1
    phi, gam = L._zoh(d.A_s, d.B_s, 0.01)
    phi = phi - gam @ d.K0  # the cancellation is held too
    q, r, p = d.Q * 0.01, d.R * 0.01, d.P
    k = np.linalg.solve(r + gam.T @ p @ gam, gam.T @ p @ phi)
    res = phi.T @ p @ phi - p - phi.T @ p @ gam @ k + q
    assert np.linalg.norm(res) / np.linalg.norm(p) < 1e-9
    assert d.feedback_inputs()["feedback"]["period_s"] == 0.01


def test_example2_linear_settling_and_tension(example2, rigid):
    d, js = example2
    assert d.max_pole_magnitude <= 10.0  # RK4 at 0.1 s: |lambda| dt <= 1
    rng = d.tension_range(example1_state(rigid), 30.0)
    assert rng["final_max_group_bending_rad"] < 1e-6
    assert rng["settling_time_s"] < 30.0
    assert rng["min"] > L.EXAMPLE2_MIN_TENSION_N
    fb = js["feedback"]
    assert js["motor_tension"] == [200.0] * 6
    assert fb["sensors"] == ["group_bending", "group_bending_rate"]
    assert np.array(fb["gain"]).shape == (6, 8)
    assert fb["drive_min"] == L.EXAMPLE2_MIN_TENSION_N and fb["period_s"] is None


def test_example2_nonlinear_rk4(example2, rigid):
    """Python RK4 at dt = 0.1 s over model.ode, Example 1's joint rates, platform at rest."""
    d, js = example2
    ss = d.state_space
    cy = np.vstack([ss.C[ss.output_index(s)] for s in d.sensors])
    gain, t0 = np.array(js["feedback"]["gain"]), np.array(js["motor_tension"])
    drive = rigid.u_layout.slice("drive")

    def rhs(x):
        u = np.zeros(rigid.nu)
        u[drive] = np.maximum(t0 - gain @ (cy @ ss.to_local(x)), 10.0)
        return np.asarray(rigid.ode(x, u), dtype=float).ravel()

    x = ropearm.initial_state(rigid, joint_rates_rad_s=0.01)
    dt, lo = 0.1, np.inf
    for _ in range(300):
        k1 = rhs(x)
        k2 = rhs(x + dt / 2 * k1)
        k3 = rhs(x + dt / 2 * k2)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + rhs(x + dt * k3))
        lo = min(lo, float((t0 - gain @ (cy @ ss.to_local(x))).min()))
    y = cy @ ss.to_local(x)
    assert np.abs(y[:4]).max() < 1e-6
    assert lo > L.EXAMPLE2_MIN_TENSION_N


def test_elastic_output_feedback():
    el = ropearm.Model.from_preset("small", variant="elastic")
    d = L.lqr(el, {"angles": 1.0, "rates": 1.0}, 1e4)
    assert not d.exact and "least squares" in d.method
    assert d.input_units == ["m"] * 6
    assert d.poles.real.max() < 0
    full = np.linalg.eigvals(d.closed_loop_full())
    assert np.sort(np.abs(full))[12] > 0.5 and full.real.max() < 1e-6
    assert "l_drive" in d.feedback_inputs(0.0)


@pytest.mark.parametrize(
    ("kw", "field"),
    [
        ({"q_weights": [1.0, 2.0]}, "q_weights"),
        ({"q_weights": -1.0}, "q_weights"),
        ({"q_weights": float("nan")}, "q_weights"),
        ({"q_weights": {"angle": 1.0}}, "q_weights"),
        ({"r_weights": [1.0] * 5}, "r_weights"),
        ({"r_weights": 0.0}, "r_weights"),
        ({"r_weights": [1.0] * 5 + [float("nan")]}, "r_weights"),
        ({"sensors": ["tip_position"]}, "sensors"),
        ({"period_s": -0.1}, "period_s"),
    ],
)
def test_bad_arguments_refused(rigid, kw, field):
    args = {"q_weights": 1.0, "r_weights": 1e-4, **kw}
    with pytest.raises(ModelError) as err:
        L.lqr(rigid, **args)
    assert err.value.field == field


def test_feedback_json_parses(example2):
    feedback = pytest.importorskip("ropearm.control.feedback")
    js = example2[1]
    parsed = feedback.parse_feedback(js["feedback"], len(js["motor_tension"]))
    assert np.allclose(parsed["gain"], example2[0].K, rtol=0, atol=0)
