"""JSON Schema of a model description, for the OpenAPI document.

The structure comes from the description's dataclasses (pydantic reads their type hints);
units are read off the field-name suffixes and the value ranges are listed in ``BOUNDS``.
``ModelDescription.from_dict`` stays the validator (its errors name the field); a test checks
that it enforces every bound documented here.
"""

from __future__ import annotations

import copy
from functools import cache
from typing import Any

from pydantic import TypeAdapter

from ropearm.model.description import ELASTICITY_LAWS, FORMAT, ModelDescription

UNITS = {  # longest suffix first
    "_kg_m2": "kg*m^2 (about the centre of mass, body frame)",
    "_m_s": "m/s",
    "_m2": "m^2",
    "_kg": "kg",
    "_pa": "Pa",
    "_rad": "rad",
    "_n": "N",
    "_s": "s",
    "_m": "m (body frame)",
    "_wxyz": "unit quaternion, scalar first",
}

# (definition, field) -> JSON Schema bounds that ModelDescription.from_dict enforces
BOUNDS: dict[tuple[str, str], dict[str, float]] = {
    ("Platform", "mass_kg"): {"exclusiveMinimum": 0.0},
    ("Link", "length_m"): {"exclusiveMinimum": 0.0},
    ("Link", "mass_kg"): {"exclusiveMinimum": 0.0},
    ("ConnectingRope", "area_m2"): {"exclusiveMinimum": 0.0},
    ("ConnectingRope", "youngs_modulus_pa"): {"minimum": 0.0},
    ("ConnectingRope", "joint_radius_m"): {"exclusiveMinimum": 0.0},
    ("ConnectingRope", "length_m"): {"exclusiveMinimum": 0.0},
    ("ConnectingRope", "damping_s"): {"minimum": 0.0},
    ("Tip", "mass_kg"): {"minimum": 0.0},
    ("RopePoint", "body"): {"minimum": 0},
    ("DrivingRope", "youngs_modulus_pa"): {"exclusiveMinimum": 0.0},
    ("DrivingRope", "area_m2"): {"exclusiveMinimum": 0.0},
    ("DrivingRope", "pretension_n"): {"minimum": 0.0},
    ("DrivingRope", "velocity_eps_m_s"): {"exclusiveMinimum": 0.0},
    ("ModelDescription", "angle_eps_rad"): {"exclusiveMinimum": 0.0, "maximum": 1e-3},
}

NOTES = {
    ("RopePoint", "body"): "0 = platform, k = link k; below the number of bodies",
    ("DrivingRope", "pretension_n"): "at most half the rope's axial stiffness E*A",
    ("DrivingRope", "friction"): "capstan coefficients of the interior points: one number "
    "for all, or len(points) - 2 numbers, each >= 0",
    ("DrivingRope", "points"): "contact points from the motor exit hole to the anchor (>= 2)",
    ("ConnectingRope", "youngs_modulus_pa"): "0 switches the connecting ropes off",
}


def _unit(name: str) -> str | None:
    return next((u for s, u in UNITS.items() if name.endswith(s)), None)


def _annotate(defn: str, props: dict[str, Any]) -> None:
    for name, prop in props.items():
        prop.pop("title", None)
        text = [t for t in (_unit(name), NOTES.get((defn, name))) if t]
        if text:
            prop["description"] = "; ".join(text)
        prop.update(BOUNDS.get((defn, name), {}))


@cache
def model_description_schema() -> dict[str, Any]:
    """The JSON Schema (draft 2020-12, as OpenAPI 3.1 uses it) of a model description,
    with its sub-objects under ``$defs``."""
    schema = TypeAdapter(ModelDescription).json_schema(ref_template="#/$defs/{model}")
    for defn, sub in schema["$defs"].items():
        _annotate(defn, sub["properties"])
    _annotate("ModelDescription", schema["properties"])
    friction = schema["$defs"]["DrivingRope"]["properties"]["friction"]
    friction["anyOf"] = [
        {"type": "number", "minimum": 0.0},
        {"type": "array", "items": {"type": "number", "minimum": 0.0}},
    ]
    friction.pop("type", None)
    friction.pop("items", None)
    friction["default"] = 0.0
    schema["$defs"]["DrivingRope"]["properties"]["law"]["enum"] = list(ELASTICITY_LAWS)
    schema["$defs"]["DrivingRope"]["required"].remove("friction")
    schema["$defs"]["DrivingRope"]["required"].remove("name")
    schema["properties"]["format"] = {"const": FORMAT, "description": "format tag"}
    schema["title"] = "ModelDescription"
    return schema


def openapi_components() -> tuple[dict[str, Any], dict[str, Any]]:
    """(the reference to use for a ``model`` property, the component schemas to add):
    the description's ``$defs`` become OpenAPI components."""
    schema = copy.deepcopy(model_description_schema())
    defs = schema.pop("$defs")
    text = _rewrite_refs({"ModelDescription": schema, **defs})
    return {"$ref": "#/components/schemas/ModelDescription"}, text


def _rewrite_refs(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {
            k: (v.replace("#/$defs/", "#/components/schemas/") if k == "$ref" else _rewrite_refs(v))
            for k, v in obj.items()
        }
    if isinstance(obj, list):
        return [_rewrite_refs(v) for v in obj]
    return obj
