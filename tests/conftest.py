"""Shared fixtures: compiled models (built once per session).

The suite compiles into a cache of its own, never the user's: a new temporary directory per
test session (shared by every test and subprocess of the session through
``ROPEARM_CACHE_DIR``), or ``ROPEARM_TEST_CACHE_DIR`` when that is set (to keep compiled
models across runs while developing).
"""

from __future__ import annotations

import os
import tempfile

if "ROPEARM_TEST_CACHE_DIR" in os.environ:
    os.environ["ROPEARM_CACHE_DIR"] = os.environ["ROPEARM_TEST_CACHE_DIR"]
else:
    os.environ["ROPEARM_CACHE_DIR"] = tempfile.mkdtemp(prefix="ropearm-test-cache-")

import numpy as np
import pytest

import ropearm
from ropearm.model import preset


@pytest.fixture(scope="session")
def small_model() -> ropearm.Model:
    return ropearm.Model(preset("small"))


@pytest.fixture(scope="session")
def small_capstan_model() -> ropearm.Model:
    """The small preset with friction on every hole (the capstan variant of the code)."""
    desc = preset("small").replace_values({"driving_ropes[*].friction": 0.15})
    return ropearm.Model(desc)


@pytest.fixture(scope="session")
def small_obstacles_model() -> ropearm.Model:
    """The small preset with a world-fixed wall beyond its tip and a platform-fixed sphere
    beside it (both clear of the straight arm)."""
    d = preset("small").to_dict()
    d["environment"] = {
        "obstacles": [
            {"name": "wall", "shape": "halfspace", "position_m": [0, 0, 1.0],
             "quaternion_wxyz": [0, 1, 0, 0]},
            {"name": "ball", "shape": "sphere", "frame": "platform",
             "position_m": [0.1, 0, 0.75], "radius_m": 0.05},
        ]
    }  # fmt: skip
    return ropearm.Model(ropearm.ModelDescription.from_dict(d))


@pytest.fixture(scope="session")
def paper_model() -> ropearm.Model:
    return ropearm.Model(preset("paper"))


def random_state(
    model: ropearm.Model, rng: np.random.Generator, angle: float = 0.4, speed: float = 1.0
) -> np.ndarray:
    """A random state: any platform pose, joint angles in [-angle, angle] rad."""
    top = model.topology
    quat = rng.normal(size=4)
    quat /= np.linalg.norm(quat)
    return np.concatenate(
        [
            rng.normal(size=3),
            quat,
            rng.uniform(-angle, angle, top.n_joints),
            speed * rng.normal(size=6),
            speed * rng.normal(size=top.n_joints),
        ]
    )
