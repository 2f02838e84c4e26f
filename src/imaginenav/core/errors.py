"""The error types shared across packages (one of each); messages are one line.

Packages subclass these for their own cases (``DatasetFormatError``, ``UnknownTargetError``, ...)
so that a caller can catch one type for one concern.
"""

from __future__ import annotations

__all__ = ["DatasetError", "PlannerInputError"]


class DatasetError(Exception):
    """A dataset (episodes, demonstrations, training pairs) that is missing, damaged or
    inconsistent with what was asked; the message names the file."""


class PlannerInputError(ValueError):
    """Options given to a planner that it cannot choose among (none at all, malformed views)."""
