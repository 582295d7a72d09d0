"""The project's exception hierarchy; the CLI maps each class to one line on stderr and an exit code."""

from __future__ import annotations

__all__ = [
    "SkelNavError",
    "InputError",
    "MapFormatError",
    "PlanningError",
    "NoPathError",
    "ModelError",
]


class SkelNavError(Exception):
    """Base of every error SkelNav raises on purpose."""


class InputError(SkelNavError, ValueError):
    """Bad user input: a point outside the map, a bad option value (CLI exit 2)."""


class MapFormatError(InputError):
    """A map file that is missing, unreadable or malformed (CLI exit 2)."""


class ModelError(InputError):
    """A model file that is missing or corrupt, or a map the model cannot take (CLI exit 2)."""


class PlanningError(SkelNavError):
    """The planner could not do its job."""


class NoPathError(PlanningError):
    """No path exists for this query; ``reason`` says why (CLI exit 3)."""

    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason
