"""Calibration of the paper preset's two rope stiffnesses to the paper's frequencies.

Two targets, two unknowns (MODEL.md section 6): the highest natural frequency of
``(M_v, K_dv)`` (223 Hz) fixes ``E_d A_d`` (it scales with sqrt(E_d A_d)); then the highest
frequency of ``(M_v, K_cv + K_dv)`` (1217 Hz) fixes ``E_c A_c`` (a 1-D root). The rope areas
stay at 1 mm diameter and the Young's moduli absorb the calibration. The two other figures
of the paper (K_cv x 10: 3.84 kHz, K_dv x 10: 1.27 kHz) are then predictions.

Run ``python -m ropearm.calibration`` to recompute the moduli (and paste them into
``ropearm/model/presets.py``).
"""

from __future__ import annotations

import json

import scipy.optimize as so

from .compiled import Model
from .modal import modal_analysis
from .model.presets import PAPER_CONNECTING_E_PA, PAPER_DRIVING_E_PA, rope_arm

TARGET_RIGID_CONNECTING_HZ = 223.0
TARGET_ELASTIC_HZ = 1217.0


def _model(ec: float, ed: float, base: Model | None) -> Model:
    desc = rope_arm(
        name="paper", n_groups=5, links_per_group=6, connecting_e_pa=ec, driving_e_pa=ed
    )
    return base.with_description(desc) if base is not None else Model(desc)


def calibrate() -> dict:
    """Young's moduli (Pa) of the connecting and driving ropes that hit both targets."""
    base = _model(PAPER_CONNECTING_E_PA, PAPER_DRIVING_E_PA, None)
    f_d = modal_analysis(base, variant="rigid-connecting").f_max_hz
    ed = PAPER_DRIVING_E_PA * (TARGET_RIGID_CONNECTING_HZ / f_d) ** 2

    def miss(log_ec: float) -> float:
        return modal_analysis(_model(10.0**log_ec, ed, base)).f_max_hz - TARGET_ELASTIC_HZ

    log_ec = so.brentq(miss, 8.0, 13.0, xtol=1e-12)
    ec = 10.0**log_ec
    m = _model(ec, ed, base)
    return {
        "connecting_youngs_modulus_pa": ec,
        "driving_youngs_modulus_pa": ed,
        "f_max_elastic_hz": modal_analysis(m).f_max_hz,
        "f_max_rigid_connecting_hz": modal_analysis(m, variant="rigid-connecting").f_max_hz,
        "f_max_kc_x10_hz": modal_analysis(m, kc_scale=10.0).f_max_hz,
        "f_max_kd_x10_hz": modal_analysis(m, kd_scale=10.0).f_max_hz,
    }


if __name__ == "__main__":
    print(json.dumps(calibrate(), indent=2))
