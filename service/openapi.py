"""The OpenAPI document: FastAPI's, completed into the API's contract: the bearer scheme, the
typed model description, the problem-details error model on every route, the schemas
referenced by hand, and the request rules that the spec classes cannot say alone."""

from __future__ import annotations

from fastapi import FastAPI
from fastapi.openapi.utils import get_openapi

from ropearm.jobs import QUICK_PLAN

from .errors import codes
from .model_schema import openapi_components
from .problems import FieldProblem, Problem
from .schemas import REFERENCED

#: request bodies whose ``model`` field is a full model description
MODEL_BODIES = ("SimulationJob", "ModalJob", "StabilityJob", "LinearizeJob", "PlanJob")
#: answers every route can give: an Accept without JSON, a foreign Host, a server bug (and
#: a wrong token, but on the open paths)
EVERYWHERE = (406, 421, 500)
OPEN_PATHS = ("/healthz",)
#: the preset / model rule: at most one of them (neither: the paper preset)
PRESET_OR_MODEL = {
    "not": {
        "required": ["preset", "model"],
        "properties": {"preset": {"type": "string"}, "model": {"type": "object"}},
    }
}
#: a plan's goal: exactly one of a tip position and the bending of every group (the ranges
#: and the number of groups are checked at submission, 422 naming the field)
NUMBERS = {"type": "array", "items": {"type": "number"}}
PLAN_GOAL = {
    "oneOf": [
        {
            "type": "object",
            "required": ["tip_position_m"],
            "additionalProperties": False,
            "properties": {
                "tip_position_m": {
                    **NUMBERS,
                    "minItems": 3,
                    "maxItems": 3,
                    "description": "[x, y, z] of the tip in the platform frame (m)",
                }
            },
        },
        {
            "type": "object",
            "required": ["group_bending_rad"],
            "additionalProperties": False,
            "properties": {
                "group_bending_rad": {
                    "type": "array",
                    "minItems": 1,
                    "items": {**NUMBERS, "minItems": 2, "maxItems": 2},
                    "description": "[alpha, beta] total bending (rad) of every group",
                }
            },
        },
    ]
}
#: the example of a plan body, in place of its properties' examples (which together make a
#: plan of the paper preset that takes a minute or more, for clients and test tools that try
#: the examples): a short manoeuvre of the small preset, planned and replayed in seconds
PLAN_EXAMPLE = QUICK_PLAN
PRESET_DOC = (
    "a shipped preset by name (GET /v1/presets); when neither preset nor model is given, "
    "the 'paper' preset; giving both is refused (422)"
)


def _components(schema: dict, models) -> None:
    """Add pydantic ``models`` (and their sub-models) to the document's components."""
    schemas = schema.setdefault("components", {}).setdefault("schemas", {})
    for model in models:
        js = model.model_json_schema(
            ref_template="#/components/schemas/{model}", mode="serialization"
        )
        for name, sub in js.pop("$defs", {}).items():
            schemas.setdefault(name, sub)
        schemas[model.__name__] = js


def _errors_everywhere(schema: dict) -> None:
    for path, ops in schema["paths"].items():
        for op in ops.values():
            responses = op.setdefault("responses", {})
            extra = (*EVERYWHERE, *(() if path in OPEN_PATHS else (401,)))
            for status, entry in codes(*extra).items():
                responses.setdefault(str(status), entry)


def _problem_validation(schema: dict) -> None:
    """FastAPI's default 422 (``HTTPValidationError``) is a problem document here."""
    for ops in schema["paths"].values():
        for op in ops.values():
            entry = op.get("responses", {}).get("422", {})
            if "application/json" in entry.get("content", {}):
                op["responses"]["422"] = codes(422)[422]
    for name in ("HTTPValidationError", "ValidationError"):
        schema["components"]["schemas"].pop(name, None)


def _only_declared_content(schema: dict) -> None:
    """FastAPI adds ``application/json`` to every 200; a file download sends none."""
    for ops in schema["paths"].values():
        for op in ops.values():
            ok = op.get("responses", {}).get("200", {})
            content = ok.get("content", {})
            if "application/json" in content and not content["application/json"]:
                del content["application/json"]


def _request_rules(schemas: dict) -> None:
    for name in (*MODEL_BODIES, "SweepJob"):
        body = schemas.get(name)
        if body is None or "preset" not in body.get("properties", {}):
            continue
        body.update(PRESET_OR_MODEL)
        body["properties"]["preset"]["description"] = PRESET_DOC
    plan = schemas.get("PlanJob")
    if plan is not None and "goal" in plan.get("properties", {}):
        goal = plan["properties"]["goal"]
        goal.pop("additionalProperties", None)
        goal.pop("type", None)
        goal.update(PLAN_GOAL)
        for prop in plan["properties"].values():
            prop.pop("examples", None)
        plan["examples"] = [PLAN_EXAMPLE]


def openapi_document(app: FastAPI) -> dict:
    """The OpenAPI document (built once)."""
    if app.openapi_schema is None:
        schema = get_openapi(
            title=app.title, version=app.version, description=app.description, routes=app.routes
        )
        schema.setdefault("components", {})["securitySchemes"] = {
            "bearer": {
                "type": "http",
                "scheme": "bearer",
                "description": "required on every route but /healthz when the server has "
                "ROPEARM_API_TOKEN set",
            }
        }
        _components(schema, (Problem, FieldProblem, *REFERENCED))
        model_ref, components = openapi_components()
        schemas = schema["components"]["schemas"]
        schemas.update(components)
        for name in MODEL_BODIES:
            if name in schemas:
                schemas[name]["properties"]["model"]["anyOf"] = [model_ref, {"type": "null"}]
        preset = schema["paths"]["/v1/presets/{name}"]["get"]["responses"]["200"]
        preset["content"] = {"application/json": {"schema": model_ref}}
        _request_rules(schemas)
        _problem_validation(schema)
        _errors_everywhere(schema)
        _only_declared_content(schema)
        for path, ops in schema["paths"].items():
            if path not in OPEN_PATHS:
                for op in ops.values():
                    op["security"] = [{"bearer": []}]
        app.openapi_schema = schema
    return app.openapi_schema
