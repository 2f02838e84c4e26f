"""The error types shared across packages (one of each); messages are one line.

Packages subclass these for their own cases (``DatasetFormatError``, ``UnknownTargetError``, ...)
so that a caller can catch one type for one concern.
"""

from __future__ import annotations

__all__ = ["InputError", "DatasetError", "PlannerInputError"]


class InputError(Exception):
    """Input a command cannot use (a results file, a resume, a report's rows...) whose one-line
    message says what to do; the command line prints it and exits 2."""


class DatasetError(Exception):
    """A dataset (episodes, demonstrations, training pairs) that is missing, damaged or
    inconsistent with what was asked; the message names the file."""


class PlannerInputError(ValueError):
    """Options given to a planner that it cannot choose among (none at all, malformed views)."""
