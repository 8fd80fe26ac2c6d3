"""The compiled library gives what CasADi's own evaluation of the same graph gives."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import random_state

from ropearm.model import preset
from ropearm.sim.state import example1_state, initial_state


@pytest.mark.parametrize("fixture", ["small_model", "small_capstan_model"])
def test_compiled_matches_casadi(fixture, request):
    model = request.getfixturevalue(fixture)
    funcs = model.symbolic().functions()
    rng = np.random.default_rng(5)
    d_ref = np.array(funcs["derived"](model.p)).ravel()
    assert np.max(np.abs(model.d - d_ref)) <= 1e-12 * np.max(np.abs(d_ref))
    for _ in range(10):
        x = random_state(model, rng, angle=0.05, speed=0.2)
        u = rng.normal(size=model.nu) * 1e-3
        for name, compiled in (("ode", model.library.ode), ("outputs", model.library.outputs)):
            ref = np.array(funcs[name](x, u, model.p, model.d)).ravel()
            got = compiled(x, u, model.p, model.d)
            assert np.all(np.isfinite(got))
            assert np.max(np.abs(got - ref)) <= 1e-12 * np.max(np.abs(ref)), name


def _central_differences(model, x, u, h):
    """d(xdot)/dx of the compiled right-hand side by central differences of step h, every
    component of the state vector perturbed as the right-hand side sees it (the quaternion's
    four numbers one by one, not renormalised)."""
    lib = model.library
    cols = []
    for i in range(model.nx):
        e = np.zeros(model.nx)
        e[i] = h
        cols.append(lib.ode(x + e, u, model.p, model.d) - lib.ode(x - e, u, model.p, model.d))
    return np.column_stack(cols) / (2 * h)


def test_straight_configuration_jacobian_matches_finite_differences(small_capstan_model):
    """Collinear divisions (straight arm): the compiled Jacobian is the derivative of the
    compiled right-hand side, at rest and in motion (Example 1's velocities, a turned
    platform, so that the quaternion columns are not zero), with the motors still and
    reeling in (capstan friction sliding).

    Central differences F(h), h = 1e-6 (rad, m, rad/s, quaternion units; the sliding speeds
    move by 1.5e-8 m/s, far below the 1e-4 m/s of the tanh sign regularisation), against
    |J - F| <= 1e-7 x scale, scale = the row's max |J| (for the acceleration rows the
    stiffest rope term, max |J| over all of them: the round-off of every acceleration comes
    from it). Truncation: O(h^2) where smooth, but O(h) wherever friction slides, from the
    kink of the hole angle at collinear divisions (it is |cross product| beyond eps = 1e-12;
    the central difference of a kink is the mean of its one-sided slopes, which is what
    the regularised derivative gives, up to O(h)). |F(2h) - F(h)| estimates it: at most
    4.8e-8 x scale, and |J - F(h)| measures 4.8e-8 x scale. Round-off: one evaluation is
    accurate to about eps x scale (measured 0.73 eps x scale / h at h = 1e-9), so
    2e-10 x scale at h = 1e-6."""
    model = small_capstan_model.with_jacobian()
    top = model.topology
    nq, nr = top.nq, top.n_ropes
    lib = model.library
    rest = np.zeros(model.nx)
    rest[3] = 1.0
    moving = example1_state(model)
    quat = np.array([0.9, 0.1, -0.3, 0.2])
    moving[3:7] = quat / np.linalg.norm(quat)
    for x in (rest, moving):
        for rate in (0.0, 1e-3):
            u = np.zeros(model.nu)
            u[nr : 2 * nr] = rate
            assert np.all(np.isfinite(lib.ode(x, u, model.p, model.d)))
            jac = np.column_stack([lib.jvp(x, u, model.p, model.d, e) for e in np.eye(model.nx)])
            assert np.all(np.isfinite(jac))
            scale = np.max(np.abs(jac), axis=1)
            scale[nq:] = np.max(scale[nq:])
            err = np.abs(jac - _central_differences(model, x, u, 1e-6))
            assert np.all(err <= 1e-7 * scale[:, None]), (np.max(err / scale[:, None]), rate)
    assert np.max(np.abs(jac[:, 3:7])) > 0.1  # the quaternion columns are checked, not zero


def test_parameters_are_inputs_not_code(small_model):
    """Another model of the same topology reuses the compiled library (no regeneration), and
    its numbers change the dynamics: at the straight arm at rest every division carries the
    new pretension (its definition), and the state derivative differs."""
    other = preset("small").replace_values(
        {"groups[0].links[1].mass_kg": 0.3, "driving_ropes[*].pretension_n": 150.0}
    )
    model = small_model.with_description(other)
    assert model.built.key == small_model.built.key
    assert not np.array_equal(model.p, small_model.p)
    straight = initial_state(model)
    for m, t0 in ((small_model, 200.0), (model, 150.0)):
        assert [r.pretension_n for r in m.description.driving_ropes] == [t0] * m.topology.n_ropes
        assert np.allclose(m.outputs(straight)["tension"], t0, rtol=1e-12, atol=0)
    x = random_state(model, np.random.default_rng(3), angle=0.05, speed=0.2)
    new, old = model.ode(x), small_model.ode(x)
    assert np.max(np.abs(new - old)) > 1e-3 * np.max(np.abs(old))  # round-off: 1e-15
