"""Linear feedback laws on the drive channels (the ``"feedback"`` key of the inputs).

The law itself (its JSON, checks and what the compiled loop evaluates) is
:mod:`ropearm.sim.feedback`, beside the simulator that evaluates it; its names are importable
from here too. This module adds :func:`drive_command`, the commanded drive of a result.
"""

from __future__ import annotations

import numpy as np

from ..sim.feedback import FeedbackLaw, check_law_shape, parse_feedback
from ..sim.signals import InputSchedule


def drive_command(model, result) -> np.ndarray:
    """The commanded drive (n_samples x n_ropes; m or N) of a simulation result: recorded by
    the loop (``result.drive_command``) when there, else recomputed from the states and the
    inputs of the result's metadata (exact for the continuous law and open loop)."""
    rec = getattr(result, "drive_command", None)
    if rec is not None:
        return rec
    inputs = result.metadata["settings"]["inputs"]
    key = "motor_tension" if model.variant == "rigid" else "l_drive"
    sched = InputSchedule.parse(inputs, model.topology.n_ropes, drive_key=key)
    table = sched.encode()
    n = model.topology.n_ropes
    uff = np.array([model.library.inputs(table, n, float(t))[:n] for t in result.times])
    if sched.feedback is None:
        return uff
    law = FeedbackLaw.build(model, sched.feedback)
    return law.command(result.states, uff)


__all__ = ["FeedbackLaw", "check_law_shape", "drive_command", "parse_feedback"]
