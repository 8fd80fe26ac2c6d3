"""Model descriptions: JSON round trip, presets, and validation errors that name the field."""

from __future__ import annotations

import copy
import json

import pytest

from ropearm.model import ModelDescription, ModelError, preset


@pytest.fixture()
def small_dict() -> dict:
    return preset("small").to_dict()


def test_json_round_trip(tmp_path):
    for name in ("small", "paper"):
        desc = preset(name)
        path = tmp_path / f"{name}.json"
        desc.save(path)
        again = ModelDescription.load(path)
        assert again == desc
        assert again.to_dict() == json.loads(path.read_text())


def test_paper_preset_topology():
    desc = preset("paper")
    assert desc.n_links == 30 and len(desc.groups) == 5 and desc.n_ropes == 15
    assert desc.n_joints == 60
    # rope (g, j) threads both holes of every link of groups 0..g, from the base exit hole
    for rope in desc.driving_ropes:
        g = int(rope.name[5])
        assert len(rope.points) == 1 + 2 * 6 * (g + 1)
        assert rope.points[0].body == 0 and rope.points[-1].body == 6 * (g + 1)


def _mutate(d: dict, path: list, value) -> dict:
    d = copy.deepcopy(d)
    node = d
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    return d


BAD = [
    (["groups", 0, "links", 1, "mass_kg"], -0.1, "groups[0].links[1].mass_kg", "(0.0, inf)"),
    (["groups", 0, "links", 1, "mass_kg"], float("nan"), "groups[0].links[1].mass_kg", "finite"),
    (["platform", "mass_kg"], 0.0, "platform.mass_kg", "(0.0, inf)"),
    (
        ["groups", 1, "links", 0, "inertia_kg_m2"],
        [[1e-5, 1e-6, 0], [0, 1e-5, 0], [0, 0, 1e-5]],
        "groups[1].links[0].inertia_kg_m2",
        "symmetric",
    ),
    (
        ["groups", 1, "links", 0, "inertia_kg_m2"],
        [[1e-5, 0, 0], [0, -1e-5, 0], [0, 0, 1e-5]],
        "groups[1].links[0].inertia_kg_m2",
        "positive definite",
    ),
    (
        ["tip", "inertia_kg_m2"],
        [[1e-5, 0, 0], [0, 1e-5, 0], [0, 0, 3e-5]],
        "tip.inertia_kg_m2",
        "triangle inequality",
    ),
    (["driving_ropes", 2, "points", 3, "body"], 7, "driving_ropes[2].points[3].body", "[0, 6]"),
    (["driving_ropes", 0, "pretension_n"], -5.0, "driving_ropes[0].pretension_n", "[0.0,"),
    (["driving_ropes", 0, "law"], "linear", "driving_ropes[0].law", "['paper', 'hooke']"),
    (
        ["groups", 0, "connecting_rope", "joint_radius_m"],
        0.0,
        "groups[0].connecting_rope.joint_radius_m",
        "(0.0, inf)",
    ),
    (["mount", "quaternion_wxyz"], [0, 0, 0, 0], "mount.quaternion_wxyz", "norm > 0"),
]


@pytest.mark.parametrize("path,value,field,allowed", BAD)
def test_bad_values_name_the_field_and_range(small_dict, path, value, field, allowed):
    with pytest.raises(ModelError) as info:
        ModelDescription.from_dict(_mutate(small_dict, path, value))
    assert info.value.field == field
    assert allowed in str(info.value)


def test_zero_length_division(small_dict):
    d = copy.deepcopy(small_dict)
    pts = d["driving_ropes"][0]["points"]
    pts[2] = copy.deepcopy(pts[1])  # two holes at the same place in the same body
    with pytest.raises(ModelError) as info:
        ModelDescription.from_dict(d)
    assert info.value.field == "driving_ropes[0].points[2]"
    assert "zero length" in str(info.value)


def test_unknown_key(small_dict):
    d = _mutate(small_dict, ["groups", 0, "links", 0, "colour"], "red")
    with pytest.raises(ModelError) as info:
        ModelDescription.from_dict(d)
    assert info.value.field == "groups[0].links[0].colour"
    assert "unknown key" in str(info.value)
    with pytest.raises(ModelError, match=r"^gravity: unknown key"):
        ModelDescription.from_dict(_mutate(small_dict, ["gravity"], [0, 0, -9.81]))


def test_friction_list_length(small_dict):
    d = _mutate(small_dict, ["driving_ropes", 1, "friction"], [0.1, 0.2])
    with pytest.raises(ModelError, match=r"driving_ropes\[1\].friction: .* 5 numbers"):
        ModelDescription.from_dict(d)


def test_replace_values():
    desc = preset("small").replace_values(
        {"driving_ropes[*].youngs_modulus_pa": 1e9, "groups[1].links[2].mass_kg": 0.5}
    )
    assert all(r.youngs_modulus_pa == 1e9 for r in desc.driving_ropes)
    assert desc.groups[1].links[2].mass_kg == 0.5
    with pytest.raises(ModelError, match="no such field"):
        preset("small").replace_values({"groups[0].links[0].weight": 1.0})
    with pytest.raises(ModelError, match="index out of range"):
        preset("small").replace_values({"groups[5].links[0].mass_kg": 1.0})
    with pytest.raises(ModelError) as info:
        preset("small").replace_values({"groups[0].links[0].mass_kg": -1.0})
    assert info.value.field == "groups[0].links[0].mass_kg"


def test_unknown_preset():
    with pytest.raises(ValueError, match="known presets are"):
        preset("huge")
