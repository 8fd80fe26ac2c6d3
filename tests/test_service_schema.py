"""The model-description schema in the OpenAPI document says what the validator enforces."""

from __future__ import annotations

import copy

import jsonschema
import pytest
from ropearm.service.model_schema import BOUNDS, model_description_schema

from ropearm.model import ModelDescription, ModelError, preset
from ropearm.model.presets import PRESETS

# where one instance of each schema definition sits in a description (JSON paths)
LOCATION = {
    "ModelDescription": [],
    "Platform": ["platform"],
    "Link": ["groups", 0, "links", 0],
    "ConnectingRope": ["groups", 0, "connecting_rope"],
    "Tip": ["tip"],
    "RopePoint": ["driving_ropes", 0, "points", 0],
    "DrivingRope": ["driving_ropes", 0],
}


def _field_path(loc: list, name: str) -> str:
    out = ""
    for part in loc:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else part)
    return f"{out}.{name}" if out else name


def _with(d: dict, loc: list, name: str, value) -> dict:
    d = copy.deepcopy(d)
    target = d
    for part in loc:
        target = target[part]
    target[name] = value
    return d


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_every_preset_conforms_to_the_schema(name):
    jsonschema.Draft202012Validator(model_description_schema()).validate(preset(name).to_dict())


@pytest.mark.parametrize(("defn", "field"), sorted(BOUNDS))
def test_each_documented_bound_is_enforced_and_named(defn, field):
    base = preset("small").to_dict()
    loc = LOCATION[defn]
    bound = BOUNDS[(defn, field)]
    path = _field_path(loc, field)
    outside = []
    if "exclusiveMinimum" in bound:
        outside.append(bound["exclusiveMinimum"])
    if "minimum" in bound:
        lo = bound["minimum"]
        outside.append(lo - 1 if isinstance(lo, int) else lo - 1e-9 * max(1.0, abs(lo)))
    if "maximum" in bound:
        outside.append(bound["maximum"] * (1 + 1e-6))
    for value in outside:
        with pytest.raises(ModelError) as err:
            ModelDescription.from_dict(_with(base, loc, field, value))
        assert err.value.field == path, (value, err.value)
    # and the schema rejects the same values, so a client-side check agrees with the server
    validator = jsonschema.Draft202012Validator(model_description_schema())
    for value in outside:
        assert not validator.is_valid(_with(base, loc, field, value))
