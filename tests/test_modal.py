"""Vibration analysis: the calibration check and the predictions of the paper's frequencies,
rigid-body modes, a closed-form case."""

from __future__ import annotations

import math

import numpy as np
import pytest

import ropearm
from ropearm.modal import modal_analysis
from ropearm.model import (
    ConnectingRope,
    DrivingRope,
    Group,
    Link,
    ModelDescription,
    Mount,
    Platform,
    RopePoint,
    Tip,
)
from ropearm.model.presets import solid_box_inertia, solid_cylinder_inertia


def test_paper_frequencies_calibration_check(paper_model):
    """Calibration check, not a prediction: 1217 Hz (elastic) and 223 Hz (rigid-connecting,
    (M_v, K_dv)) are the targets ropearm/calibration.py fits the two rope stiffnesses to
    (two targets, two unknowns). The preset ships the root (brentq, xtol 1e-12 in log10 E):
    measured 8.5e-12 and 9.8e-12 relative; 1e-9 leaves room for the round-off of another
    machine's eigen solver."""
    assert modal_analysis(paper_model).f_max_hz == pytest.approx(1217.0, rel=1e-9)
    rc = modal_analysis(paper_model, variant="rigid-connecting")
    assert rc.f_max_hz == pytest.approx(223.0, rel=1e-9)


def test_paper_frequency_predictions(paper_model):
    """The predictions of the calibrated preset (MODEL.md section 6), each against the
    independent analysis (its figures are whole hertz, so within 0.5 Hz) and the paper:

    * K_cv x 10: measured 3842.22 Hz; independent 3842 Hz (0.22 Hz off); paper 3.84 kHz
      (0.058 % off; 0.1 %, inside the paper's own rounding of +-5 Hz = 0.13 %);
    * K_dv x 10: measured 1253.17 Hz; independent 1253 Hz (0.17 Hz off); paper 1.27 kHz
      (-1.33 % off, outside the paper's rounding: this geometry, the independent analysis
      included, gives 1253 Hz; 1.5 % bounds what is measured);
    * the exactly constrained rigid-connecting system (16 group coordinates): measured
      22.81 Hz, the independent analysis's "about 23 Hz" (two digits: within 0.5 Hz)."""
    kc10 = modal_analysis(paper_model, kc_scale=10).f_max_hz
    assert kc10 == pytest.approx(3842.0, abs=0.5)
    assert kc10 == pytest.approx(3840.0, rel=1e-3)
    kd10 = modal_analysis(paper_model, kd_scale=10).f_max_hz
    assert kd10 == pytest.approx(1253.0, abs=0.5)
    assert kd10 == pytest.approx(1270.0, rel=1.5e-2)
    rc = modal_analysis(paper_model, variant="rigid-connecting")
    assert rc.reduced.frequencies_hz.size == 16 and rc.reduced.n_zero_modes == 6
    assert rc.reduced.f_max_hz == pytest.approx(23.0, abs=0.5)


def test_rigid_body_modes_and_mass_normalisation(paper_model):
    res = modal_analysis(paper_model)
    assert int(np.sum(np.abs(res.frequencies_hz) < 1e-6)) == 6
    assert res.n_zero_modes == 6 and res.n_rigid_body_modes == 6
    assert np.all(res.rigid_body[:6]) and not np.any(res.rigid_body[6:])
    v, m = res.modes, res.mass_matrix
    assert np.max(np.abs(v.T @ m @ v - np.eye(v.shape[1]))) <= 1e-9
    assert res.is_equilibrium


def test_exact_linearization_is_close_to_the_paper_stiffness(paper_model):
    """The geometric stiffness of the 200 N pretension lowers f_max by well under 1 %."""
    exact = modal_analysis(paper_model, exact=True)
    assert exact.n_zero_modes == 6
    assert -1e-2 < exact.settings["exact_vs_paper_f_max_rel"] < 0.0


def _two_body_model(ea_x: float, ea_y: float) -> ModelDescription:
    """Platform + one link, no tip; rope A at phi = 90 deg stiffens the x axis only, rope B at
    phi = 0 the y axis only (each a single straight division across the joint)."""
    rd, h, ell = 0.015, 0.005, 0.06
    link = Link(ell, 0.1, (0.0, 0.0, ell / 2), solid_cylinder_inertia(0.1, 0.02, ell))
    conn = ConnectingRope(area_m2=1e-6, youngs_modulus_pa=1e9, joint_radius_m=0.02, length_m=ell)
    ropes = tuple(
        DrivingRope(
            name=n,
            points=(RopePoint(0, (px, py, 0.6 - h)), RopePoint(1, (px, py, h))),
            youngs_modulus_pa=ea / 1e-6,
            area_m2=1e-6,
            pretension_n=50.0,
            friction=(),
        )
        for n, px, py, ea in (("x", 0.0, rd, ea_x), ("y", rd, 0.0, ea_y))
    )
    return ModelDescription(
        name="two-body",
        platform=Platform(200.0, (0.0, 0.0, 0.0), solid_box_inertia(200.0, 1.0, 1.2, 0.8)),
        mount=Mount((0.0, 0.0, 0.6)),
        groups=(Group((link,), conn),),
        tip=Tip(0.0, (0.0, 0.0, 0.0), ((0.0,) * 3,) * 3),
        driving_ropes=ropes,
    )


def test_two_body_closed_form():
    """Two free bodies on a joint with a torsion spring k: after eliminating the centre of
    mass, M = [[I1 + mu a1^2, mu a1 a2], [mu a1 a2, I2 + mu a2^2]] (mu = m1 m2 / (m1 + m2)),
    K = k [[1, -1], [-1, 1]], so omega^2 = k (M11 + M22 + 2 M12) / det M. Here k = E A rd^2
    / l per axis (paper K_dv), l = 2 h."""
    rd, h = 0.015, 0.005
    desc = _two_body_model(2.0e5, 7.0e4)
    res = modal_analysis(ropearm.Model(desc))
    m1, m2 = desc.platform.mass_kg, desc.links[0].mass_kg
    mu = m1 * m2 / (m1 + m2)
    a1, a2 = 0.6, desc.links[0].com_m[2]
    expected = []
    for axis, ea in ((0, 2.0e5), (1, 7.0e4)):
        i1 = desc.platform.inertia_kg_m2[axis][axis]
        i2 = desc.links[0].inertia_kg_m2[axis][axis]
        k = ea * rd**2 / (2 * h)
        m11, m22, m12 = i1 + mu * a1**2, i2 + mu * a2**2, mu * a1 * a2
        omega2 = k * (m11 + m22 + 2 * m12) / (m11 * m22 - m12**2)
        expected.append(math.sqrt(omega2) / (2 * math.pi))
    got = res.frequencies_hz[res.n_zero_modes :]
    assert res.n_zero_modes == 6 and got.size == 2
    assert np.allclose(np.sort(got), np.sort(expected), rtol=1e-10, atol=0)


@pytest.mark.slow
def test_calibration_reproduces_the_preset_moduli():
    """The calibration is code: rerunning it gives the moduli the paper preset ships."""
    from ropearm.calibration import calibrate
    from ropearm.model.presets import PAPER_CONNECTING_E_PA, PAPER_DRIVING_E_PA

    cal = calibrate()
    assert cal["connecting_youngs_modulus_pa"] == pytest.approx(PAPER_CONNECTING_E_PA, rel=1e-8)
    assert cal["driving_youngs_modulus_pa"] == pytest.approx(PAPER_DRIVING_E_PA, rel=1e-8)


def test_bad_options(paper_model):
    with pytest.raises(ValueError, match="variant: must be one of"):
        modal_analysis(paper_model, variant="rigid")
    with pytest.raises(ropearm.ModelError, match="kc_scale"):
        modal_analysis(paper_model, kc_scale=-1.0)
