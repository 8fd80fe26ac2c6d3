"""ropearm: dynamics of rope-driven hyper-redundant space manipulators.

Quick start::

    import ropearm
    model = ropearm.Model.from_preset("paper")
    result = ropearm.simulate(model, t_end=1.0, dt=3e-4)   # Numerical Example 1
    print(result.conservation())
"""

from ._version import SOURCE_DATE, __version__
from .compiled import Model
from .linearize import StateSpace, linearize
from .model import ModelDescription, ModelError, preset
from .sim.result import SimulationResult
from .sim.signals import Constant, InputSchedule, Ramp, Sine, Table
from .sim.simulate import simulate
from .sim.state import example1_state, initial_state

__all__ = [
    "SOURCE_DATE",
    "Constant",
    "InputSchedule",
    "Model",
    "ModelDescription",
    "ModelError",
    "Ramp",
    "SimulationResult",
    "Sine",
    "StateSpace",
    "Table",
    "__version__",
    "example1_state",
    "initial_state",
    "linearize",
    "preset",
    "simulate",
]
