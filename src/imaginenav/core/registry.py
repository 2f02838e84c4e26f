"""A registry by name per kind of component, with lazy ``"module:Class"`` entries.

Entries are import paths, so a heavy optional backend is imported only when chosen. A name that is
not registered but looks like ``"package.module:Class"`` is imported as a user's own component.
An entry may name what its builder takes as options (an :class:`~imaginenav.core.build.OptionSchema`),
so that options are checked (:meth:`Registry.check_options`) before anything is built.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from imaginenav.core.build import OptionSchema, check_option_names, option_names
from imaginenav.core.errors import InputError

__all__ = ["Registry", "UnknownComponentError", "MissingDependencyError", "ObjectNotFoundError", "load_object"]


class UnknownComponentError(InputError, KeyError):
    """A component name that is neither registered nor an importable ``module:Class``."""

    def __str__(self) -> str:  # KeyError quotes its message; we want the sentence.
        return str(self.args[0])


class MissingDependencyError(InputError, ImportError):
    """A registered backend whose optional dependency is not installed (the message says what to
    install)."""


class ObjectNotFoundError(InputError, ImportError):
    """A ``"package.module:Attribute"`` whose module or attribute does not exist (a missing
    dependency *inside* an existing module stays a plain ``ImportError``)."""


def load_object(path: str) -> Any:
    """Import ``"package.module:Attribute"`` and return the attribute."""
    module_name, _, attr = path.partition(":")
    if not module_name or not attr:
        raise ValueError(f"expected 'module:Attribute', got {path!r}")
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        if exc.name is None or not (module_name == exc.name or module_name.startswith(exc.name + ".")):
            raise  # the module exists but imports something that is not installed
        raise ObjectNotFoundError(
            f"cannot import {path!r}: there is no module {exc.name!r} (check the name, and that its package is installed)"
        ) from exc
    try:
        return getattr(module, attr)
    except AttributeError as exc:
        raise ObjectNotFoundError(f"cannot import {path!r}: module {module_name!r} has no attribute {attr!r}") from exc


@dataclass(frozen=True)
class _Entry:
    target: str
    install_hint: str | None
    description: str
    options: OptionSchema | None


class Registry:
    """Names to lazily imported factories for one kind of component (planners, proposers, ...)."""

    def __init__(self, kind: str) -> None:
        self.kind = kind
        self._entries: dict[str, _Entry] = {}

    def register(
        self,
        name: str,
        target: str,
        *,
        install_hint: str | None = None,
        description: str = "",
        options: OptionSchema | None = None,
    ) -> None:
        """Register ``target`` (``"module:Class"``) under ``name``; ``options``: what it takes as options."""
        self._entries[name] = _Entry(target, install_hint, description, options)

    def option_schema(self, name: str) -> OptionSchema | None:
        """What registered ``name``'s builder takes as options (None: not declared)."""
        return self._entries[name].options

    def check_options(self, name: str, options: Mapping[str, Any], *, flag: str | None = None) -> None:
        """Refuse, listing the unknown keys and the known ones, options that component ``name``
        does not take, without building it (a user's ``module:Class`` is imported, to read its
        keywords, and refused when it cannot be). ``flag`` names where the options came from
        (``--planner-opt``)."""
        who = f"{self.kind} {name!r}" + (f" ({flag})" if flag else "")
        entry = self._entries.get(name)
        if entry is None:  # a user's module:Class is imported now, so that a wrong path fails here too
            check_option_names(options, option_names(self.resolve(name)), who)
        elif options and entry.options is not None:
            try:
                entry.options.check(options, who)
            except ImportError as exc:  # the options' module needs what the entry's builder needs
                hint = entry.install_hint or "the package it imports"
                raise MissingDependencyError(
                    f"{self.kind} {name!r} needs an optional dependency that is missing ({exc}); install {hint}"
                ) from exc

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
