"""The capabilities composition asks components, agents and envs about, one function each.

Each reads an attribute the component may or may not have. They are the one place these questions
are asked, so that they can become checks against the Protocols of :mod:`imaginenav.core.protocols`
(``WaypointProposer.uses_imagination``, ``ViewSynthesizer.has_semantics``,
``Planner.needs_semantics``, ``EnvBound``, ``RecordsHistory``) without touching their callers.
"""

from __future__ import annotations

import inspect
from collections.abc import Sequence
from typing import Any

__all__ = [
    "uses_imagination",
    "has_semantics",
    "needs_semantics",
    "bind_to_env",
    "history_of",
    "events_of",
    "checkpoint_path_of",
    "accepts_goal",
    "episodes_for_goal",
]


def uses_imagination(proposer: Any) -> bool:
    """Whether the agent imagines views at the proposer's poses (False: the 'w/o Imagination' ablation)."""
    return bool(getattr(proposer, "uses_imagination", True))


def has_semantics(synthesizer: Any) -> bool:
    """Whether the synthesizer's imagined views carry a semantic channel."""
    return bool(getattr(synthesizer, "has_semantics", False))


def needs_semantics(planner: Any) -> bool:
    """Whether the planner reads its options' semantic channel."""
    return bool(getattr(planner, "needs_semantics", False))


def bind_to_env(component: Any, env: Any) -> None:
    """``component.bind(env)`` where the component has one and there is an env."""
    if env is not None and callable(getattr(component, "bind", None)):
        component.bind(env)


def history_of(agent: Any) -> list[Any]:
    """The agent's planning cycles (``CycleRecord``), ``[]`` for an agent that keeps none."""
    return list(getattr(agent, "history", []))


def events_of(agent: Any) -> list[dict[str, Any]]:
    """The agent's event records, ``[]`` for an agent that keeps none."""
    return list(getattr(agent, "events", []))


def checkpoint_path_of(component: Any) -> Any:
    """The weights file a component loaded, or None."""
    return getattr(component, "checkpoint_path", None)


def accepts_goal(env: Any) -> bool:
    """Whether the env's ``reset`` takes ``goal=`` (an episode's goal changed to another category)."""
    return "goal" in inspect.signature(env.reset).parameters


def episodes_for_goal(env: Any, goal: str | None) -> Sequence[Any]:
    """The env's episodes whose house has ``goal`` (all of them for None, or where the env cannot say)."""
    if goal is not None and hasattr(env, "episodes_with_goal"):
        return list(env.episodes_with_goal(goal))
    return list(env.episodes)
