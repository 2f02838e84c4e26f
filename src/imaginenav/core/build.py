"""What a component's builder is given: the contract between ``imaginenav.compose`` and the
builders at the end of each component module (``build_x(options, ctx) -> component``), and
what a builder takes as options (:class:`OptionSchema`), so that they are checked before anything
is built.

A builder lives in its component's own module, so that a registry entry importing it fails with
the registry's install hint when an optional dependency of that module is missing. It may use only
what :class:`BuildContext` holds (never the run config), so components stay below the composition
package. Imports: ``core`` only.
"""

from __future__ import annotations

import dataclasses
import inspect
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any, TypeVar

from imaginenav.core.body import TURN_ANGLE_DEG
from imaginenav.core.errors import UnknownOptionError
from imaginenav.core.observations import CameraSpec

__all__ = ["BuildContext", "OptionSchema", "config_of", "keyword_options", "option_names", "check_option_names"]

T = TypeVar("T")


@dataclass(frozen=True)
class BuildContext:
    """What builders may use: the env's camera spec and category table, the env itself, the seed;
    for an agent's builder also the components already built for it and its target."""

    camera_spec: CameraSpec
    """The env's cameras (intrinsics, camera height, depth range, rig headings)."""
    category_table: Mapping[str, int]
    """Goal category name -> id in ``obs['objectgoal']``."""
    seed: int
    """The run's seed (seeded components default to it)."""
    env: Any = None
    """The env the component will run in (an oracle binds to it); None when building without one."""
    turn_angle_deg: float = TURN_ANGLE_DEG
    """The env's turn step, degrees."""
    parts: Mapping[str, Any] = field(default_factory=dict)
    """Agents only: the components the run config names, by kind (``"proposer"``, ...)."""
    target_name: str | None = None
    """Agents only: the episode's goal category."""


def option_names(target: Any, *, given: Iterable[str] = ()) -> list[str] | None:
    """The option names ``target`` takes, less ``given`` (those its builder sets itself): a config
    dataclass's fields, or a class's or function's keyword parameters; None when it takes any
    (``**kwargs``) or when it has no signature to read."""
    given = set(given)
    if dataclasses.is_dataclass(target) and isinstance(target, type):
        return sorted(f.name for f in dataclasses.fields(target) if f.name not in given)
    try:
        parameters = inspect.signature(target).parameters
    except (TypeError, ValueError):  # no signature to read (some built-ins): it cannot be checked
        return None
    if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in parameters.values()):
        return None
    return sorted(
        name
        for name, p in parameters.items()
        if name not in given and p.kind in (inspect.Parameter.POSITIONAL_OR_KEYWORD, inspect.Parameter.KEYWORD_ONLY)
    )


def check_option_names(options: Mapping[str, Any], known: Iterable[str] | None, who: str) -> None:
    """Refuse, with an :class:`~imaginenav.core.errors.UnknownOptionError` listing the unknown keys
    and the known ones, options not among ``known`` (None: any are taken)."""
    if known is None:
        return
    known = sorted(set(known))
    unknown = sorted(set(options) - set(known))
    if unknown:
        raise UnknownOptionError(f"unknown option(s) {unknown} for {who}; known: {known}", unknown=unknown, known=known)


def config_of(cls: type[T], options: Mapping[str, Any]) -> T:
    """Config dataclass ``cls`` from ``options``; unknown keys are an
    :class:`~imaginenav.core.errors.UnknownOptionError` (a ``ValueError``) naming the known ones."""
    check_option_names(options, option_names(cls), cls.__name__)
    return cls(**options)


def keyword_options(target: Any, options: Mapping[str, Any], *, given: tuple[str, ...] = ()) -> dict[str, Any]:
    """``options`` as keyword arguments of ``target`` (a class or function), checked first: a key
    it does not take, or one the builder sets itself (``given``), is an
    :class:`~imaginenav.core.errors.UnknownOptionError` (a ``ValueError``) naming the keys it does
    take, raised before anything is built."""
    check_option_names(options, option_names(target, given=given), getattr(target, "__name__", repr(target)))
    return dict(options)


@dataclass(frozen=True)
class OptionSchema:
    """What a registered builder takes as options, named without importing anything, so that a
    run's options can be checked (:meth:`check`) before any env, model or job is built: the fields
    or keyword parameters of ``targets``, less ``given``, plus ``extra``."""

    targets: tuple[str, ...]
    """``"package.module:Name"`` of each config dataclass, class or function whose fields or
    keywords are options (imported only when checked)."""
    given: tuple[str, ...] = ()
    """Names the builder sets itself (the env's camera height, ...): not options."""
    extra: tuple[str, ...] = ()
    """Options the builder reads itself (``checkpoint``, ``device``)."""

    def names(self) -> list[str] | None:
        """The option names taken; None when a target takes any (``**kwargs``)."""
        from imaginenav.core.registry import load_object

        names = set(self.extra)
        for path in self.targets:
            taken = option_names(load_object(path), given=self.given)
            if taken is None:
                return None
            names.update(taken)
        return sorted(names)

    def check(self, options: Mapping[str, Any], who: str) -> None:
        """Refuse options not taken (:func:`check_option_names`)."""
        check_option_names(options, self.names(), who)
