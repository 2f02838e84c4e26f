"""A registry by name per kind of component, with lazy ``"module:Class"`` entries.

Entries are import paths, so a heavy optional backend is imported only when chosen. A name that is
not registered but looks like ``"package.module:Class"`` is imported as a user's own component.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

__all__ = ["Registry", "UnknownComponentError", "MissingDependencyError", "load_object"]


class UnknownComponentError(KeyError):
    """A component name that is neither registered nor an importable ``module:Class``."""

    def __str__(self) -> str:  # KeyError quotes its message; we want the sentence.
        return str(self.args[0])


class MissingDependencyError(ImportError):
    """A registered backend whose optional dependency is not installed."""


def load_object(path: str) -> Any:
    """Import ``"package.module:Attribute"`` and return the attribute."""
    module_name, _, attr = path.partition(":")
    if not module_name or not attr:
        raise ValueError(f"expected 'module:Attribute', got {path!r}")
    module = importlib.import_module(module_name)
    try:
        return getattr(module, attr)
    except AttributeError as exc:
        raise ImportError(f"module {module_name!r} has no attribute {attr!r}") from exc


@dataclass(frozen=True)
class _Entry:
    target: str
    install_hint: str | None
    description: str


class Registry:
    """Names to lazily imported factories for one kind of component (planners, proposers, ...)."""

    def __init__(self, kind: str) -> None:
        self.kind = kind
        self._entries: dict[str, _Entry] = {}

    def register(self, name: str, target: str, *, install_hint: str | None = None, description: str = "") -> None:
        """Register ``target`` (``"module:Class"``) under ``name``."""
        self._entries[name] = _Entry(target, install_hint, description)

    def names(self) -> list[str]:
        return sorted(self._entries)

    def describe(self) -> dict[str, str]:
        return {name: self._entries[name].description for name in self.names()}

    def __contains__(self, name: str) -> bool:
        return name in self._entries

    def check_name(self, name: str) -> None:
        """Refuse, naming the choices, a name that is neither registered nor shaped ``module:Class``
        (without importing anything: a check to run before any env or model is built)."""
        if name not in self._entries and ":" not in name:
            self.resolve(name)

    def resolve(self, name: str) -> Callable[..., Any]:
        """The factory for ``name``: a registered entry or a user's ``module:Class``."""
        entry = self._entries.get(name)
        if entry is None:
            if ":" in name:
                return load_object(name)
            raise UnknownComponentError(
                f"unknown {self.kind} {name!r}; choose one of: {', '.join(self.names())} "
                f"(or give your own as 'package.module:Class')"
            )
        try:
            return load_object(entry.target)
        except ImportError as exc:
            hint = entry.install_hint or "the package it imports"
            raise MissingDependencyError(
                f"{self.kind} {name!r} needs an optional dependency that is missing ({exc}); install {hint}"
            ) from exc

    def create(self, name: str, *args: Any, **kwargs: Any) -> Any:
        return self.resolve(name)(*args, **kwargs)
