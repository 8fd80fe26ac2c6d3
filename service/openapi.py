"""The OpenAPI document: FastAPI's, plus the bearer scheme and the typed model description."""

from __future__ import annotations

from fastapi import FastAPI
from fastapi.openapi.utils import get_openapi

from .model_schema import openapi_components

#: request bodies whose ``model`` field is a full model description
MODEL_BODIES = ("SimulationJob", "ModalJob", "StabilityJob", "LinearizeJob")


def openapi_document(app: FastAPI) -> dict:
    """The OpenAPI document (built once), declaring the bearer scheme ``BearerAuth``
    enforces and the model description's schema."""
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
        model_ref, components = openapi_components()
        schemas = schema["components"]["schemas"]
        schemas.update(components)
        for name in MODEL_BODIES:
            if name in schemas:
                schemas[name]["properties"]["model"]["anyOf"] = [model_ref, {"type": "null"}]
        for path, ops in schema["paths"].items():
            if path != "/healthz":
                for op in ops.values():
                    op["security"] = [{"bearer": []}]
        app.openapi_schema = schema
    return app.openapi_schema
