"""The one error type of model validation: it names the offending field."""

from __future__ import annotations


class ModelError(ValueError):
    """A model description value is out of its allowed range.

    ``field`` is the JSON path of the offending value (for example
    ``groups[1].links[3].mass_kg``); the message states the allowed range and the value found.
    """

    def __init__(self, field: str, message: str) -> None:
        self.field = field
        self.reason = message
        super().__init__(f"{field}: {message}")
