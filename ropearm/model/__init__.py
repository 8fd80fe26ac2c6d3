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
from .environment import ArmGeometry, ContactParameters, Environment, Obstacle
from .errors import ModelError
from .presets import PRESETS, preset, rope_arm

__all__ = [
    "PRESETS",
    "ArmGeometry",
    "ConnectingRope",
    "ContactParameters",
    "DrivingRope",
    "Environment",
    "Group",
    "Link",
    "ModelDescription",
    "ModelError",
    "Mount",
    "Obstacle",
    "Platform",
    "RopePoint",
    "Tip",
    "preset",
    "rope_arm",
]
