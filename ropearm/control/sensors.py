"""Sensor blocks for feedback laws: defined in :mod:`ropearm.sim.sensors` (the run-time law
lives beside the simulator that evaluates it), importable from here too."""

from __future__ import annotations

from ..sim.sensors import SENSORS, block_size, sensor_block, sensor_matrix

__all__ = ["SENSORS", "block_size", "sensor_block", "sensor_matrix"]
