"""The panel-release mission's scene (MODEL.md section 7, ropearm.model.scenes) and the naive
schedule it must beat (ropearm.plan.mission): the scene within MODEL.md's bounds, its checks
naming the obstacle, and the naive schedule colliding with the panel on the elastic model
with contact."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import ropearm
from ropearm.model import ModelDescription, ModelError, preset
from ropearm.plan.mission import mission_scene, naive_schedule


def moved(desc: ModelDescription, name: str, **changes) -> ModelDescription:
    """``desc`` with obstacle ``name``'s fields changed."""
    obstacles = tuple(
        dataclasses.replace(o, **changes) if o.name == name else o for o in desc.obstacles
    )
    environment = dataclasses.replace(desc.environment, obstacles=obstacles)
    return dataclasses.replace(desc, environment=environment)


def test_the_scene_is_within_model_md_bounds():
    """Gap at most 4 link diameters, entrance at least 0.2 m off the straight arm's axis,
    latch at least 0.3 m inside; the latch's middle inside the gap."""
    desc = preset("panel-release")
    scene = mission_scene(desc)
    diameter = 2 * desc.contact_radii_m()[0]
    assert diameter < scene.gap_width_m <= 4 * diameter
    assert scene.entrance_offset_m >= 0.2
    assert scene.latch_depth_m >= 0.3
    assert scene.near_wall_x_m < scene.latch_x_m < scene.far_wall_x_m
    assert desc.to_dict()["environment"]["obstacles"][0]["frame"] == "world"


@pytest.mark.parametrize(
    ("name", "changes", "field", "words"),
    [
        ("panel", {"position_m": (0.32, 0.0, 3.2)}, "environment.obstacles[1]", "cannot enter"),
        ("panel", {"position_m": (0.12, 0.0, 3.2)}, "environment.obstacles[1]", "at most 4"),
        ("latch", {"position_m": (0.33, 0.0, 2.8)}, "environment.obstacles[2]", "inside the gap"),
        ("latch", {"shape": "sphere", "radius_m": 0.03}, "environment.obstacles[2]", "box"),
    ],
)  # fmt: skip
def test_a_scene_outside_the_bounds_is_refused_naming_the_obstacle(name, changes, field, words):
    desc = moved(preset("panel-release"), name, **changes)
    with pytest.raises(ModelError, match=words) as err:
        mission_scene(desc)
    assert err.value.field == field


def test_a_gap_too_close_to_the_axis_and_a_missing_latch_are_refused():
    desc = preset("panel-release")
    shifted = moved(desc, "panel", position_m=(0.02, 0.0, 3.2))
    shifted = moved(shifted, "satellite", position_m=(0.74, 0.0, 3.2))
    shifted = moved(shifted, "latch", position_m=(0.11, 0.0, 3.03))
    with pytest.raises(ModelError, match="off the straight arm's axis"):
        mission_scene(shifted)
    environment = dataclasses.replace(desc.environment, obstacles=desc.obstacles[:2])
    without = dataclasses.replace(desc, environment=environment)
    with pytest.raises(ModelError, match="'latch' is missing"):
        mission_scene(without)


@pytest.mark.slow
def test_the_naive_schedule_collides_with_the_panel():
    """The paper arm starts straight and clear (more than 0.2 m from everything); the naive
    schedule (drift towards the latch while ramping to the shape that puts the tip on it,
    5 s) runs into the panel (the least clearance below zero, against obstacle 1) and the
    panel stops it: the tip ends more than 0.1 m short of the latch's middle."""
    desc = preset("panel-release")
    scene = mission_scene(desc)
    model = ropearm.Model(desc)
    x0, schedule, _final = naive_schedule(model, scene, 5.0)
    assert float(model.outputs(x0)["min_clearance"]) > 0.2
    res = ropearm.simulate(model, x0, t_end=5.0, dt=3e-4, inputs=schedule, decimation=10)
    assert not res.diverged
    clearance = res.output("min_clearance")
    k = int(np.argmin(clearance))
    assert clearance[k] < 0.0
    assert int(res.output("closest_pair")[k][1]) == 1  # the panel
    assert res.output("max_contact_force").max() > 1.0
    tip = res.output("tip_position")[-1]
    assert abs(tip[0] - scene.latch_x_m) > 0.1
