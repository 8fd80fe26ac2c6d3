"""Control: sensor blocks, linear feedback laws as data (and, from ``lqr``, their design).

A feedback law is a part of the inputs JSON (``"feedback"``, see :mod:`.feedback`),
evaluated in the compiled loop with no Python per step. The run-time law and its sensors are
defined beside the simulator (:mod:`ropearm.sim.feedback`, :mod:`ropearm.sim.sensors`), which
never imports this package; their names are re-exported here.
"""

from __future__ import annotations

from ..sim.sensors import SENSORS, sensor_block, sensor_matrix
from .feedback import FeedbackLaw, drive_command, parse_feedback
from .lqr import LqrDesign, bandwidth_weights, energy_weights, example2_design, lqr

__all__ = [
    "SENSORS",
    "FeedbackLaw",
    "LqrDesign",
    "bandwidth_weights",
    "drive_command",
    "energy_weights",
    "example2_design",
    "lqr",
    "parse_feedback",
    "sensor_block",
    "sensor_matrix",
]
