"""The compiled library gives what CasADi's own evaluation of the same graph gives."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import random_state

from ropearm.model import preset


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


def test_straight_configuration_is_finite_with_derivatives(small_capstan_model):
    """Collinear divisions: values and first derivatives (Jacobian) stay finite."""
    import casadi as ca

    model = small_capstan_model
    sm = model.symbolic()
    jac = ca.Function(
        "xdot_jacobian",
        [sm.x, sm.u, sm.p],
        [ca.jacobian(sm.with_derived(sm.xdot), ca.vertcat(sm.x, sm.u))],
    )
    x = np.zeros(model.nx)
    x[3] = 1.0
    for rate in (0.0, 1e-3):
        u = np.zeros(model.nu)
        u[model.topology.n_ropes : 2 * model.topology.n_ropes] = rate
        assert np.all(np.isfinite(model.ode(x, u)))
        assert np.all(np.isfinite(np.array(jac(x, u, model.p))))


def test_parameters_are_inputs_not_code(small_model):
    """Another model of the same topology reuses the compiled library (no regeneration)."""
    other = preset("small").replace_values(
        {"groups[0].links[1].mass_kg": 0.3, "driving_ropes[*].pretension_n": 150.0}
    )
    model = small_model.with_description(other)
    assert model.built.key == small_model.built.key
    assert not np.array_equal(model.p, small_model.p)
