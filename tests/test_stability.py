"""Stability of explicit Runge-Kutta methods: from the tableau, predicted and measured."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ropearm.modal import modal_analysis
from ropearm.sim.tableaux import TABLEAUX, tableau
from ropearm.stability import (
    amplification,
    imaginary_axis_bound,
    measured_step_bound,
    stability_analysis,
)


def test_imaginary_axis_bounds_from_the_tableau():
    assert imaginary_axis_bound(tableau("rk4")) == pytest.approx(2 * math.sqrt(2), rel=1e-12)
    assert imaginary_axis_bound(tableau("rk3")) == pytest.approx(math.sqrt(3), rel=1e-12)
    assert imaginary_axis_bound(tableau("euler")) == 0.0
    assert imaginary_axis_bound(tableau("rk2")) == 0.0
    for name, tab in TABLEAUX.items():
        beta = imaginary_axis_bound(tab)
        if beta > 0:  # inside the interval |E| <= 1, just outside > 1
            y = np.linspace(0.0, beta, 200)
            assert np.all(amplification(tab, 1j * y) <= 1.0 + 1e-12), name
            assert amplification(tab, 1j * beta * 1.001) > 1.0, name
        else:
            assert amplification(tab, 1e-3j) > 1.0, name


def test_predicted_bound_calibration_check(paper_model):
    """h_max = beta / (2 pi f_max) with beta from the tableau; and a calibration check, not a
    prediction: f_max is 1217 Hz (elastic) and 223 Hz (rigid-connecting, (M_v, K_dv)) by
    calibration (ropearm/calibration.py, reached to 1e-11), so the bounds are those of the
    calibration targets to 1e-9: 3.699e-4 s (paper: 3.8e-4 s, 2.7 % above) and 2.019e-3 s
    (paper: 2e-3 s)."""
    beta = imaginary_axis_bound(tableau("rk4"))
    res = stability_analysis(paper_model, "rk4")
    f_max = modal_analysis(paper_model).f_max_hz
    assert res.beta_imag == beta and res.f_max_hz == f_max
    assert res.predicted_dt_max_s == pytest.approx(beta / (2 * math.pi * f_max), rel=1e-12)
    assert res.predicted_dt_max_s == pytest.approx(beta / (2 * math.pi * 1217.0), rel=1e-9)
    rc = stability_analysis(paper_model, "rk4", variant="rigid-connecting").summary()
    assert rc["predicted_dt_max_s"] == pytest.approx(beta / (2 * math.pi * 223.0), rel=1e-9)
    assert rc["predicted_dt_max_s"] == pytest.approx(2e-3, rel=2e-2)  # paper: 2e-3 s


def test_rigid_connecting_reduced_bound_prediction(paper_model):
    """A prediction: the exactly constrained rigid-connecting system (group coordinates) has
    f_max about 23 Hz (MODEL.md: the independent analysis; measured 22.81 Hz, within
    0.5 Hz of it), so its RK4 bound is about 10 times the paper's 2e-3 s (measured
    1.973e-2 s)."""
    beta = imaginary_axis_bound(tableau("rk4"))
    rc = stability_analysis(paper_model, "rk4", variant="rigid-connecting").summary()
    f_red = modal_analysis(paper_model, variant="rigid-connecting").reduced.f_max_hz
    assert rc["reduced_f_max_hz"] == f_red
    assert f_red == pytest.approx(23.0, abs=0.5)
    assert rc["reduced_predicted_dt_max_s"] == pytest.approx(
        beta / (2 * math.pi * f_red), rel=1e-12
    )


def _softened(model, factor: float, scale_pretension: bool):
    d = model.description
    changes = {
        "driving_ropes[*].youngs_modulus_pa": d.driving_ropes[0].youngs_modulus_pa * factor,
        "groups[*].connecting_rope.youngs_modulus_pa": d.groups[0].connecting_rope.youngs_modulus_pa
        * factor,
    }
    if scale_pretension:
        changes["driving_ropes[*].pretension_n"] = d.driving_ropes[0].pretension_n * factor
    return model.with_description(d.replace_values(changes))


@pytest.mark.slow
def test_measured_bound_and_youngs_modulus_study(paper_model):
    """Bisection on Numerical Example 1: within 5 % of the prediction; E / 100 (at the same
    prestrain, so the pretension scales with E) multiplies the bound by 10 within 5 %."""
    res = stability_analysis(paper_model, "rk4", measure=True)
    assert res.measured_dt_max_s == pytest.approx(res.predicted_dt_max_s, rel=5e-2)
    soft = _softened(paper_model, 1e-2, scale_pretension=True)
    dt_soft, _ = measured_step_bound(soft, "rk4", guess=10 * res.predicted_dt_max_s)
    assert dt_soft / res.measured_dt_max_s == pytest.approx(10.0, rel=5e-2)


def test_softer_ropes_at_full_pretension_buckle(paper_model):
    """Why the E / 100 study scales the pretension: 200 N on ropes 100 times softer exceeds
    the bending stiffness; the exact linearization (with the geometric stiffness the paper's
    K_v leaves out) has negative eigenvalues, the straight arm is no longer stable."""
    soft = _softened(paper_model, 1e-2, scale_pretension=False)
    # the paper's K_v cannot see it: it has no pretension term, so softening both ropes by
    # 100 only scales its spectrum by 1 / 10 (measured to 2.8e-11) and keeps it positive
    stiff, paper = modal_analysis(paper_model), modal_analysis(soft)
    nz = stiff.n_zero_modes
    assert nz == paper.n_zero_modes == 6
    assert np.allclose(paper.frequencies_hz[nz:], stiff.frequencies_hz[nz:] / 10, rtol=1e-9)
    assert modal_analysis(soft, exact=True).frequencies_hz[0] < -10.0
