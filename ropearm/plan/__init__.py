"""Motion planning: reaction-minimising, vibration-free manoeuvres with CasADi and IPOPT.

``manoeuvre(model, goal, duration_s)`` plans on the rigid model (``planning_model``) by
direct collocation (``transcription``), starting from the naive path (``warm_start``); the
plan is a drive schedule (``trajectory``) that ``ropearm.simulate`` takes as it is, and
``replay`` verifies it on the elastic model beside the naive schedule. docs/planning.md.
"""

from .goals import Goal, parse_goal
from .planner import Plan, default_limits, manoeuvre
from .replay import Replay, replay
from .transcription import Limits, Weights

__all__ = [
    "Goal",
    "Limits",
    "Plan",
    "Replay",
    "Weights",
    "default_limits",
    "manoeuvre",
    "parse_goal",
    "replay",
]
