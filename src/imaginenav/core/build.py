"""What a component's builder is given: the contract between ``imaginenav.compose`` and the
builders at the end of each component module (``build_x(options, ctx) -> component``).

A builder lives in its component's own module, so that a registry entry importing it fails with
the registry's install hint when an optional dependency of that module is missing. It may use only
what :class:`BuildContext` holds (never the run config), so components stay below the composition
package. Imports: ``core`` only.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, TypeVar

from imaginenav.core.body import TURN_ANGLE_DEG
from imaginenav.core.observations import CameraSpec

__all__ = ["BuildContext", "config_of", "keyword_options"]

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


def config_of(cls: type[T], options: Mapping[str, Any]) -> T:
    """Config dataclass ``cls`` from ``options``; unknown keys are a ``ValueError`` naming the known ones."""
    names = {f.name for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    unknown = sorted(set(options) - names)
    if unknown:
        raise ValueError(f"unknown option(s) {unknown} for {cls.__name__}; known: {sorted(names)}")
    return cls(**options)


def keyword_options(target: Any, options: Mapping[str, Any], *, given: tuple[str, ...] = ()) -> dict[str, Any]:
    """``options`` as keyword arguments of ``target`` (a class or function), checked first: a key
    it does not take, or one the builder sets itself (``given``), is a ``ValueError`` naming the
    keys it does take, raised before anything is built."""
    import inspect

    parameters = inspect.signature(target).parameters
    if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in parameters.values()):
        return dict(options)
    known = sorted(
        name
        for name, p in parameters.items()
        if name not in given and p.kind in (inspect.Parameter.POSITIONAL_OR_KEYWORD, inspect.Parameter.KEYWORD_ONLY)
    )
    unknown = sorted(set(options) - set(known))
    if unknown:
        who = getattr(target, "__name__", repr(target))
        raise ValueError(f"unknown option(s) {unknown} for {who}; known: {known}")
    return dict(options)
