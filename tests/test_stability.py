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


def test_predicted_bound(paper_model):
    res = stability_analysis(paper_model, "rk4")
    f_max = modal_analysis(paper_model).f_max_hz
    assert res.predicted_dt_max_s == pytest.approx(
        2 * math.sqrt(2) / (2 * math.pi * f_max), rel=1e-12
    )
    assert res.predicted_dt_max_s == pytest.approx(3.7e-4, rel=1e-2)  # paper: 3.8e-4 s
    rc = stability_analysis(paper_model, "rk4", variant="rigid-connecting").summary()
    assert rc["predicted_dt_max_s"] == pytest.approx(2e-3, rel=2e-2)  # paper: 2e-3 s
    assert rc["reduced_predicted_dt_max_s"] > 5 * rc["predicted_dt_max_s"]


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
    assert modal_analysis(soft).frequencies_hz[0] >= 0.0  # the paper's K_v cannot see it
    assert modal_analysis(soft, exact=True).frequencies_hz[0] < -10.0
