"""Strict JSON request bodies: NaN, Infinity and numbers that overflow to infinity are not
JSON (RFC 8259), so they never reach a job.

Python's ``json`` module accepts them by default. :class:`StrictJSONRoute` (the route class of
every router) parses bodies with every non-finite number replaced by a marker string, so the
spec's validation refuses it *naming the field* (a number field says "Input should be a
valid number", the model description's checks say "must be a number") and no job is stored.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from typing import Any

from fastapi import Request
from fastapi.routing import APIRoute


def non_finite(text: str) -> str:
    """The marker that stands for a non-finite number in a parsed body."""
    return f"{text} (not a JSON number: numbers must be finite)"


def _parse_float(text: str) -> float | str:
    value = float(text)
    return value if math.isfinite(value) else non_finite(text)


def loads_strict(body: bytes | str) -> Any:
    """``json.loads`` with NaN, Infinity and overflowing numbers turned into markers."""
    return json.loads(body, parse_constant=non_finite, parse_float=_parse_float)


class StrictJSONRequest(Request):
    async def json(self) -> Any:
        if not hasattr(self, "_json"):
            self._json = loads_strict(await self.body())
        return self._json


class StrictJSONRoute(APIRoute):
    """An APIRoute whose request body is parsed by :func:`loads_strict`."""

    def get_route_handler(self) -> Callable:
        handler = super().get_route_handler()

        async def strict_handler(request: Request):
            return await handler(StrictJSONRequest(request.scope, request.receive))

        return strict_handler
