"""The error types shared across packages (one of each); messages are one line.

Every error raised for input a command cannot use (a flag, a config file, a component option, a
dataset, a checkpoint, a results file...) derives from :class:`InputError`: the command line
catches that one type for every command, prints its one line and exits 2 (``--debug``: the
traceback). Packages subclass these for their own cases (``DatasetFormatError``,
``UnknownTargetError``, ...), keeping the built-in base an older ``except`` clause catches
(``ValueError``, ``LookupError``...), so that a caller can catch one type for one concern.
``tests/core/test_errors.py`` checks that every ``*InputError``, ``*FormatError`` and
``*NotFoundError`` of the package derives from :class:`InputError`.
"""

from __future__ import annotations

__all__ = ["InputError", "OptionError", "UnknownOptionError", "DatasetError", "PlannerInputError"]


class InputError(Exception):
    """Input a command cannot use (a flag, a file, a component option, a resume...) whose one-line
    message names it and says what to do; the command line prints it and exits 2."""

    def __str__(self) -> str:  # a KeyError subclass would quote its message; we want the sentence
        return str(self.args[0]) if len(self.args) == 1 else super().__str__()


class OptionError(InputError, ValueError):
    """A flag, config key or component option with a name or value a command cannot use (unknown,
    out of range, malformed); the message names the flag or option and what it takes."""


class UnknownOptionError(OptionError):
    """Component options a component does not take; the message lists the unknown keys and the
    known ones."""

    def __init__(self, message: str, *, unknown: list[str] | None = None, known: list[str] | None = None) -> None:
        super().__init__(message)
        self.unknown = list(unknown or [])
        """The keys not taken."""
        self.known = list(known or [])
        """The keys the component takes."""


class DatasetError(InputError):
    """A dataset (episodes, demonstrations, training pairs) that is missing, damaged or
    inconsistent with what was asked; the message names the file."""


class PlannerInputError(InputError, ValueError):
    """Options given to a planner that it cannot choose among (none at all, malformed views)."""
