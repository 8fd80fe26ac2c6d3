"""Shared fixtures: compiled models (built once per session, cached on disk across runs)."""

from __future__ import annotations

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
