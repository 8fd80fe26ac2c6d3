"""Model descriptions: typed, validated, immutable, JSON in and out; presets."""

from .description import (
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
from .errors import ModelError
from .presets import PRESETS, preset, rope_arm

__all__ = [
    "PRESETS",
    "ConnectingRope",
    "DrivingRope",
    "Group",
    "Link",
    "ModelDescription",
    "ModelError",
    "Mount",
    "Platform",
    "RopePoint",
    "Tip",
    "preset",
    "rope_arm",
]
